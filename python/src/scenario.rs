//! A scenario from Python: a preset name, a TOML file, or a dict of keys (on top of
//! `book-sim`), with more keys from `set=`, as the command line's `--scenario` and
//! `--set` give them.

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyString};

use crate::{PendubotError, refused};
use pendubot_core::scenario::{DEFAULT_PRESET, PRESETS, Scenario};

/// The names of the built-in scenarios.
#[pyfunction]
pub fn presets() -> Vec<&'static str> {
    PRESETS.iter().map(|(name, _)| *name).collect()
}

/// A key's value as `--set KEY=VALUE` writes it.
fn value_text(key: &str, value: &Bound<'_, PyAny>) -> PyResult<String> {
    if value.is_instance_of::<PyBool>() {
        return Ok(value.extract::<bool>()?.to_string());
    }
    if value.is_instance_of::<PyInt>() {
        return Ok(value.str()?.to_string());
    }
    if value.is_instance_of::<PyFloat>() {
        // Rust's shortest text of an f64 reads back as the same number.
        return Ok(value.extract::<f64>()?.to_string());
    }
    if let Ok(text) = value.cast::<PyString>() {
        return Ok(text.to_string());
    }
    Err(PendubotError::new_err(format!(
        "set {key}: the value {} is a {}; give a number, a bool or a string",
        value.repr()?,
        value.get_type().name()?
    )))
}

/// Applies each `key: value` of a dict, as `--set key=value` would.
fn apply(scenario: &mut Scenario, keys: &Bound<'_, PyDict>) -> PyResult<()> {
    for (key, value) in keys.iter() {
        let key = key
            .cast::<PyString>()
            .map_err(|_| PendubotError::new_err("a scenario's keys are strings, such as \"gains.ke\""))?
            .to_string();
        let assignment = format!("{key}={}", value_text(&key, &value)?);
        scenario.set(&assignment).map_err(|e| refused(&e))?;
    }
    Ok(())
}

/// The scenario `scenario` (None: the default preset) with `set` applied, each value
/// checked against its key's range; the whole is validated by the caller's `setup()`.
pub fn load(scenario: Option<&Bound<'_, PyAny>>, set: Option<&Bound<'_, PyDict>>) -> PyResult<Scenario> {
    let mut loaded = match scenario {
        None => Scenario::preset(DEFAULT_PRESET).map_err(|e| refused(&e))?,
        Some(s) => {
            if let Ok(dict) = s.cast::<PyDict>() {
                let mut base = Scenario::preset(DEFAULT_PRESET).map_err(|e| refused(&e))?;
                apply(&mut base, dict)?;
                base
            } else if let Ok(path) = s.extract::<std::path::PathBuf>() {
                Scenario::load(&path.to_string_lossy()).map_err(|e| refused(&e))?
            } else {
                return Err(PendubotError::new_err(format!(
                    "scenario: {} is a {}; give a preset name, a TOML file or a dict of keys",
                    s.repr()?,
                    s.get_type().name()?
                )));
            }
        }
    };
    if let Some(set) = set {
        apply(&mut loaded, set)?;
    }
    Ok(loaded)
}
