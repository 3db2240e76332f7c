//! Pendubot Lab's Python module: `simulate`, `robustness` and `basin` on a scenario,
//! returning NumPy arrays and plain dicts, with an optional controller written in
//! Python (`controller=callable(t, x_measured) -> tau`) called at the control instants
//! inside the simulated plant, sensors and motor.

mod basin;
mod law;
mod robustness;
mod run;
mod scenario;
mod simulate;
mod watchdog;

use pyo3::prelude::*;

pyo3::create_exception!(
    _pendubot_lab,
    PendubotError,
    pyo3::exceptions::PyValueError,
    "Bad input: a scenario, key, protocol or option the library refuses, with the command line's message."
);
pyo3::create_exception!(
    _pendubot_lab,
    ControllerError,
    pyo3::exceptions::PyRuntimeError,
    "A Python controller raised, returned something other than one finite number, or took too long; the message names the time and the measured state."
);

/// The message of an error and its causes, each once, as the command line prints it.
pub(crate) fn message(error: &dyn std::error::Error) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut cause = Some(error);
    while let Some(e) = cause {
        let text = e.to_string();
        if !parts.iter().any(|p| p.contains(&text)) {
            parts.push(text);
        }
        cause = e.source();
    }
    parts.join(": ")
}

/// A library error as the Python exception for bad input.
pub(crate) fn refused(error: &dyn std::error::Error) -> PyErr {
    PendubotError::new_err(message(error))
}

#[pymodule]
fn _pendubot_lab(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("PendubotError", m.py().get_type::<PendubotError>())?;
    m.add("ControllerError", m.py().get_type::<ControllerError>())?;
    m.add_function(wrap_pyfunction!(simulate::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(robustness::robustness, m)?)?;
    m.add_function(wrap_pyfunction!(basin::basin, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::presets, m)?)?;
    Ok(())
}
