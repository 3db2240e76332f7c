//! What every function shares: the sampled control a Python law needs, the progress
//! bar, and native work run off the interpreter's thread while Ctrl+C is watched.

use std::time::Duration;

use pyo3::prelude::*;

use crate::refused;
use pendubot_core::cancel::Stop;
use pendubot_core::scenario::{Key, Scenario};

/// Steps of native work at and above which a bar shows (the command line's).
const LARGE_STEPS: f64 = 5e7;
/// Calls of a Python controller at and above which a bar shows.
const LARGE_CALLS: f64 = 2e5;

/// A Python law runs at control instants only: a scenario with continuous feedback
/// (`sim.control_period = 0`) is sampled every step instead.
pub fn make_sampled(scenario: &mut Scenario) -> PyResult<()> {
    if scenario.sim.control_period == 0.0 {
        scenario
            .set_number(Key::SimControlPeriod, scenario.sim.dt)
            .map_err(|e| refused(&e))?;
    }
    Ok(())
}

/// A bar of `total` units on stderr, where the work is long (`show` None) or asked
/// for (`show` Some(true)); hidden otherwise.
pub fn bar(show: Option<bool>, what: &str, total: u64, steps: f64, python: bool) -> indicatif::ProgressBar {
    let long = if python {
        steps >= LARGE_CALLS
    } else {
        steps >= LARGE_STEPS
    };
    if !show.unwrap_or(long) {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::with_draw_target(Some(total), indicatif::ProgressDrawTarget::stderr());
    let template = format!("{what} {{bar:40}} {{pos}}/{{len}}, {{per_sec}}, eta {{eta}}");
    bar.set_style(
        indicatif::ProgressStyle::with_template(&template).unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

/// Runs `work` on another thread, the interpreter free meanwhile; Ctrl+C (a signal
/// Python's handler saw) stops `stop`, which the work polls, and is raised once the
/// work has ended.
pub fn interruptible<T: Send>(py: Python<'_>, stop: &Stop, work: impl FnOnce() -> T + Send) -> PyResult<T> {
    std::thread::scope(|scope| {
        let waiting = std::thread::current();
        let handle = scope.spawn(move || {
            let out = work();
            waiting.unpark();
            out
        });
        let mut interrupt = None;
        while !handle.is_finished() {
            py.detach(|| std::thread::park_timeout(Duration::from_millis(20)));
            if interrupt.is_none()
                && let Err(e) = py.check_signals()
            {
                stop.cancel();
                interrupt = Some(e);
            }
        }
        let out = py.detach(|| handle.join());
        match (interrupt, out) {
            (Some(e), _) => Err(e),
            (None, Ok(out)) => Ok(out),
            (None, Err(_)) => Err(pyo3::exceptions::PyRuntimeError::new_err(
                "the computation stopped on an internal error",
            )),
        }
    })
}
