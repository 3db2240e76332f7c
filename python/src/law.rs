//! A controller written in Python, as a law of the simulator: called at each control
//! instant on the measurement (never at the RK stages: the scenario is made sampled),
//! its failures kept and reported after the step with the time and the state.

use std::cell::{Cell, RefCell};
use std::sync::Arc;
use std::time::{Duration, Instant};

use numpy::PyArray1;
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::{PyFloat, PyInt, PyTuple};

use crate::watchdog::Shared;
use crate::{ControllerError, PendubotError};
use pendubot_core::control::{Controller, EnergySwingUp};
use pendubot_core::model::{State, Terms};

/// `callable(t, x_measured) -> tau1`, with `x_measured = [q1, dq1, q2, dq2]` (a NumPy
/// array, in the library's coordinates) and `tau1` the shoulder torque asked of the
/// motor, N m.
pub struct PyLaw<'py> {
    py: Python<'py>,
    callable: Bound<'py, PyAny>,
    /// The longest a call may take, and the watch on it.
    watch: Arc<Shared>,
    /// The first failure; the simulator's driver ends the run on it after the step.
    failure: RefCell<Option<PyErr>>,
    calls: Cell<u64>,
    /// The scenario's energy law, whose V (5.21) the trace reports for any law.
    energy: EnergySwingUp,
}

impl<'py> PyLaw<'py> {
    pub fn new(callable: &Bound<'py, PyAny>, watch: &Arc<Shared>, energy: EnergySwingUp) -> PyResult<Self> {
        check_callable(callable)?;
        Ok(Self {
            py: callable.py(),
            callable: callable.clone(),
            watch: Arc::clone(watch),
            failure: RefCell::new(None),
            calls: Cell::new(0),
            energy,
        })
    }

    /// Before a run: the controller's `reset()`, if it has one (a DFKI controller's
    /// `init()` through the adapter), so that each run starts it afresh.
    pub fn start(&self) -> PyResult<()> {
        if self.callable.hasattr("reset")? {
            self.callable.call_method0("reset")?;
        }
        Ok(())
    }

    /// The failure that ended the run, if one did (taken: the next run starts clean).
    pub fn take_failure(&self) -> Option<PyErr> {
        self.failure.borrow_mut().take()
    }

    pub fn failed(&self) -> bool {
        self.failure.borrow().is_some()
    }

    /// The calls made so far.
    pub fn calls(&self) -> u64 {
        self.calls.get()
    }

    fn call(&self, t: f64, x: &State) -> PyResult<f64> {
        // Ctrl+C, seen between calls too (a fast callable may never run a bytecode
        // that checks for it).
        self.py.check_signals()?;
        let measured = PyArray1::from_slice(self.py, &[x.q1, x.dq1, x.q2, x.dq2]);
        let start = Instant::now();
        self.watch.begin();
        let returned = self.callable.call1((t, measured));
        let stopped = self.watch.end(self.py);
        let took = start.elapsed();
        let limit = self.watch.limit;
        // Stopped by the watchdog, or back after the limit from outside Python.
        if stopped || took > limit {
            return Err(ControllerError::new_err(format!(
                "the controller ran for {:.3} s, more than call_timeout = {} s, {}",
                took.as_secs_f64(),
                limit.as_secs_f64(),
                at(t, x)
            )));
        }
        let returned = returned.map_err(|e| self.raised(e, t, x))?;
        torque_of(&returned).map_err(|what| {
            ControllerError::new_err(format!(
                "the controller returned {what} {}; return one finite number, the shoulder torque tau1 in N m",
                at(t, x)
            ))
        })
    }

    /// A Python exception from the callable: Ctrl+C as it is, anything else as a
    /// [`ControllerError`] saying when and where, caused by it.
    fn raised(&self, error: PyErr, t: f64, x: &State) -> PyErr {
        if error.is_instance_of::<PyKeyboardInterrupt>(self.py) {
            return error;
        }
        let kind = error
            .get_type(self.py)
            .name()
            .map_or_else(|_| "an exception".to_string(), |n| n.to_string());
        let text = error
            .value(self.py)
            .str()
            .map_or_else(|_| "?".to_string(), |s| s.to_string());
        let wrapped = ControllerError::new_err(format!("the controller raised {kind}: {text} {}", at(t, x)));
        wrapped.set_cause(self.py, Some(error));
        wrapped
    }
}

/// The controller can be called.
pub fn check_callable(callable: &Bound<'_, PyAny>) -> PyResult<()> {
    if callable.is_callable() {
        return Ok(());
    }
    Err(PendubotError::new_err(format!(
        "controller: {} is not callable; give a function (t, x) -> tau, or an object with __call__",
        callable.repr()?
    )))
}

/// `call_timeout` as a duration.
pub fn limit(call_timeout: f64) -> PyResult<Duration> {
    if call_timeout.is_finite() && call_timeout > 0.0 && call_timeout < 1e9 {
        return Ok(Duration::from_secs_f64(call_timeout));
    }
    Err(PendubotError::new_err(format!(
        "call_timeout = {call_timeout}: give a positive number of seconds"
    )))
}

/// When and on what the controller was called, for its error messages.
pub fn at(t: f64, x: &State) -> String {
    format!(
        "at t = {t:.6} s on the measured state (q1, dq1, q2, dq2) = ({:.6}, {:.6}, {:.6}, {:.6})",
        x.q1, x.dq1, x.q2, x.dq2
    )
}

/// The torque a call returned: one finite number (a float, an int, a NumPy scalar or
/// a 0-d array), or what it was instead.
fn torque_of(returned: &Bound<'_, PyAny>) -> Result<f64, String> {
    let value = if returned.is_instance_of::<PyFloat>() || returned.is_instance_of::<PyInt>() {
        returned.extract::<f64>().map_err(|e| e.to_string())?
    } else if let Ok(shape) = returned.getattr("shape") {
        match shape.cast::<PyTuple>() {
            Ok(dims) if dims.is_empty() => returned.extract::<f64>().map_err(|e| e.to_string())?,
            _ => {
                let shape = shape.repr().map_or_else(|_| "?".to_string(), |s| s.to_string());
                return Err(format!("an array of shape {shape}"));
            }
        }
    } else {
        match returned.extract::<f64>() {
            Ok(v) => v,
            Err(_) => {
                let kind = returned
                    .get_type()
                    .name()
                    .map_or_else(|_| "?".to_string(), |n| n.to_string());
                let repr = returned.repr().map_or_else(|_| "?".to_string(), |s| s.to_string());
                return Err(format!("a {kind} ({repr})"));
            }
        }
    };
    if value.is_finite() {
        Ok(value)
    } else {
        Err(format!("{value}"))
    }
}

impl Controller for PyLaw<'_> {
    fn torque(&self, t: f64, x: &State, _terms: &Terms) -> f64 {
        if self.failed() {
            return 0.0;
        }
        self.calls.set(self.calls.get() + 1);
        match self.call(t, x) {
            Ok(tau) => tau,
            Err(e) => {
                *self.failure.borrow_mut() = Some(e);
                0.0
            }
        }
    }

    fn lyapunov(&self, x: &State, terms: &Terms) -> f64 {
        self.energy.lyapunov(x, terms.energy)
    }
}
