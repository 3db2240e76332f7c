//! Background jobs: long computations for the UI (a map's refinements, a protocol's
//! passes) on a named thread of their own, with their own stop token.
//!
//! A job delivers its results one by one on a channel, and its error, typed, at the
//! end; the UI takes in what has arrived between frames and never waits. Dropping a
//! [`Job`], or replacing it with a newer one, cancels its token: the computation polls
//! that token ([`pendubot_core::cancel::Stop`]) and ends within one piece of its work,
//! and whatever it still sends goes nowhere.

use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};

use pendubot_core::cancel::Stop;
use thiserror::Error;

/// A job's thread could not be started.
#[derive(Debug, Error)]
#[error("cannot start the {name} thread: {source}")]
pub(crate) struct SpawnError {
    pub(crate) name: &'static str,
    #[source]
    pub(crate) source: std::io::Error,
}

/// What a job's thread sends.
enum Message<T, E> {
    Result(T),
    Failed(E),
}

/// Where a job's thread hands its results.
pub(crate) struct Outbox<T, E> {
    sender: Sender<Message<T, E>>,
}

impl<T, E> Outbox<T, E> {
    /// Hands on one result; false when nobody waits for the job any more (it was
    /// dropped), so the work may end.
    pub(crate) fn send(&self, result: T) -> bool {
        self.sender.send(Message::Result(result)).is_ok()
    }
}

/// What a job has delivered since it was last polled.
pub(crate) struct Delivered<T, E> {
    /// The results, in the order sent.
    pub(crate) results: Vec<T>,
    /// How the job stands after them.
    pub(crate) state: JobState<E>,
}

/// Whether a job is still working.
#[derive(Debug)]
pub(crate) enum JobState<E> {
    Running,
    /// The work returned: every result is in.
    Finished,
    /// The work failed after the results delivered.
    Failed(E),
}

/// A computation on a background thread: its results of type `T` arrive in order, its
/// error `E` at the end. Dropping it cancels it.
pub(crate) struct Job<T, E> {
    received: Receiver<Message<T, E>>,
    stop: Stop,
}

impl<T: Send + 'static, E: Send + 'static> Job<T, E> {
    /// Starts `work` on a thread named `pendubot-NAME`, with a fresh stop token (stopped
    /// when the job is dropped, or when the process is asked to stop). The work sends
    /// its results through the outbox and returns; an error it returns is delivered
    /// after them.
    pub(crate) fn spawn(
        name: &'static str,
        work: impl FnOnce(&Stop, &Outbox<T, E>) -> Result<(), E> + Send + 'static,
    ) -> Result<Job<T, E>, SpawnError> {
        let (sender, received) = channel();
        let stop = Stop::new();
        let token = stop.clone();
        std::thread::Builder::new()
            .name(format!("pendubot-{name}"))
            .spawn(move || {
                let outbox = Outbox { sender };
                if let Err(e) = work(&token, &outbox)
                    && outbox.sender.send(Message::Failed(e)).is_err()
                {
                    // The job was dropped, and its stop is why the work failed.
                    log::debug!("the {name} job ended with nobody waiting for it");
                }
            })
            .map_err(|source| SpawnError { name, source })?;
        Ok(Job { received, stop })
    }
}

impl<T, E> Job<T, E> {
    /// Takes what has arrived, without waiting.
    pub(crate) fn poll(&self) -> Delivered<T, E> {
        let mut results = Vec::new();
        loop {
            match self.received.try_recv() {
                Ok(Message::Result(r)) => results.push(r),
                Ok(Message::Failed(e)) => {
                    return Delivered {
                        results,
                        state: JobState::Failed(e),
                    };
                }
                Err(TryRecvError::Empty) => {
                    return Delivered {
                        results,
                        state: JobState::Running,
                    };
                }
                Err(TryRecvError::Disconnected) => {
                    return Delivered {
                        results,
                        state: JobState::Finished,
                    };
                }
            }
        }
    }

    /// The job's stop token.
    #[cfg(test)]
    pub(crate) fn stop(&self) -> &Stop {
        &self.stop
    }
}

impl<T, E> Drop for Job<T, E> {
    fn drop(&mut self) {
        self.stop.cancel();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pendubot_core::cancel::Interrupted;
    use std::time::{Duration, Instant};

    /// Polls `job` until it is no longer running, gathering its results.
    fn wait<T, E>(job: &Job<T, E>) -> (Vec<T>, JobState<E>) {
        let start = Instant::now();
        let mut all = Vec::new();
        loop {
            let delivered = job.poll();
            all.extend(delivered.results);
            match delivered.state {
                JobState::Running if start.elapsed() < Duration::from_secs(10) => {
                    std::thread::sleep(Duration::from_millis(5));
                }
                state => return (all, state),
            }
        }
    }

    #[test]
    fn results_arrive_in_order_and_then_the_end() {
        let job = Job::spawn("test", |_, out: &Outbox<u32, String>| {
            for i in 0..5 {
                out.send(i);
            }
            Ok(())
        })
        .expect("spawn");
        let (results, state) = wait(&job);
        assert_eq!(results, [0, 1, 2, 3, 4]);
        assert!(matches!(state, JobState::Finished), "{state:?}");
    }

    #[test]
    fn an_error_comes_typed_after_the_results() {
        let job = Job::spawn("test", |_, out: &Outbox<u32, Interrupted>| {
            out.send(7);
            Err(Interrupted::Signal(15))
        })
        .expect("spawn");
        let (results, state) = wait(&job);
        assert_eq!(results, [7]);
        assert!(matches!(state, JobState::Failed(Interrupted::Signal(15))), "{state:?}");
    }

    #[test]
    fn dropping_a_job_stops_its_work() {
        let (seen, saw) = channel();
        let job = Job::spawn("test", move |stop, _: &Outbox<(), Interrupted>| {
            let start = Instant::now();
            while start.elapsed() < Duration::from_secs(10) {
                if let Err(e) = stop.check() {
                    seen.send(e).expect("the test waits for it");
                    return Err(e);
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            Ok(())
        })
        .expect("spawn");
        let stop = job.stop().clone();
        assert!(!stop.is_stopped());
        drop(job);
        assert!(stop.is_stopped());
        let why = saw
            .recv_timeout(Duration::from_secs(10))
            .expect("the work saw the stop");
        assert_eq!(why, Interrupted::Cancelled);
    }
}
