//! The time limit on one call of a Python controller. A thread watches the call in
//! progress; once it has run past the limit, the thread raises `TimeoutError` in the
//! interpreter's thread (`PyThreadState_SetAsyncExc`), which a callable running Python
//! code sees at its next bytecode, so that a call stuck in a loop ends with an error
//! naming the time and state instead of hanging. A call blocked outside Python (a
//! sleep, a read) ends when it returns; Ctrl+C stops it at once.

use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use pyo3::prelude::*;

/// The call being watched.
#[derive(Default)]
struct Watched {
    /// When the call in progress began (None: no call in progress).
    began: Option<Instant>,
    /// The number of the call in progress, or of the last one.
    call: u64,
    /// The last call the limit was enforced on.
    fired: u64,
    /// The watching thread is to end.
    quit: bool,
}

pub struct Shared {
    watched: Mutex<Watched>,
    wake: Condvar,
    pub limit: Duration,
    /// `threading.get_ident()` of the interpreter's thread that calls the controller.
    thread: std::os::raw::c_long,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Watched> {
        // Nothing panics while holding the lock; a poisoned one is still consistent.
        self.watched.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// A call begins.
    pub fn begin(&self) {
        let mut w = self.lock();
        w.call += 1;
        w.began = Some(Instant::now());
        drop(w);
        self.wake.notify_one();
    }

    /// The call has returned (with the interpreter held): whether the limit was
    /// enforced on it. A `TimeoutError` raised but not yet seen is withdrawn, so that
    /// it never lands in later code.
    pub fn end(&self, _py: Python<'_>) -> bool {
        let mut w = self.lock();
        w.began = None;
        let fired = w.fired == w.call;
        drop(w);
        if fired {
            // SAFETY: the interpreter is held; a null exception clears a pending one.
            unsafe {
                pyo3::ffi::PyThreadState_SetAsyncExc(self.thread, std::ptr::null_mut());
            }
        }
        fired
    }
}

/// The watching thread, for the length of one `simulate`, `robustness` or `basin`.
pub struct Watchdog<'py> {
    py: Python<'py>,
    pub shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl<'py> Watchdog<'py> {
    pub fn start(py: Python<'py>, limit: Duration) -> PyResult<Self> {
        let ident: u64 = py.import("threading")?.call_method0("get_ident")?.extract()?;
        let shared = Arc::new(Shared {
            watched: Mutex::new(Watched::default()),
            wake: Condvar::new(),
            limit,
            // The C API takes the identifier as a `long`: the same bits.
            thread: ident as std::os::raw::c_long,
        });
        let watching = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("controller watchdog".to_string())
            .spawn(move || watch(&watching))
            .map_err(|e| {
                pyo3::exceptions::PyRuntimeError::new_err(format!("cannot start the controller's watchdog: {e}"))
            })?;
        Ok(Self {
            py,
            shared,
            thread: Some(thread),
        })
    }
}

impl Drop for Watchdog<'_> {
    fn drop(&mut self) {
        self.shared.lock().quit = true;
        self.shared.wake.notify_one();
        if let Some(thread) = self.thread.take() {
            // The thread may be waiting for the interpreter: free it while joining.
            self.py.detach(|| thread.join()).ok();
        }
    }
}

fn watch(shared: &Shared) {
    let mut w = shared.lock();
    loop {
        if w.quit {
            return;
        }
        let due = match w.began {
            Some(began) if w.fired != w.call => Some(began + shared.limit),
            _ => None,
        };
        let Some(due) = due else {
            w = shared.wake.wait(w).unwrap_or_else(|p| p.into_inner());
            continue;
        };
        let now = Instant::now();
        if now < due {
            w = shared
                .wake
                .wait_timeout(w, due - now)
                .map_or_else(|p| p.into_inner().0, |(g, _)| g);
            continue;
        }
        let call = w.call;
        w.fired = call;
        drop(w);
        // The interpreter comes free when the callable runs Python code (its switch
        // interval) or blocks; the call may have ended meanwhile.
        Python::attach(|_py| {
            let w = shared.lock();
            if w.began.is_some() && w.call == call {
                // SAFETY: the interpreter is held; the exception type is a static object.
                unsafe {
                    pyo3::ffi::PyThreadState_SetAsyncExc(shared.thread, pyo3::ffi::PyExc_TimeoutError);
                }
            }
        });
        w = shared.lock();
    }
}
