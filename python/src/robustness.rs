//! `robustness`: a controller scored on a protocol (dfki-v1, dfki-v2 or a file): the
//! scores as the command line's `--json` writes them, and one entry per run as its
//! `--csv` has them.

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::law::{PyLaw, check_callable, limit};
use crate::run::{bar, interruptible};
use crate::watchdog::Watchdog;
use crate::{refused, scenario};
use pendubot_batch::robustness::{Engine, Protocol, RobustnessError, RunRecord, Scores, scores};
use pendubot_core::cancel::Stop;

/// A run of a Python controller ends on the library's error or the controller's.
enum Failed {
    Library(RobustnessError),
    Python(PyErr),
}

impl From<RobustnessError> for Failed {
    fn from(e: RobustnessError) -> Self {
        Failed::Library(e)
    }
}

impl From<PyErr> for Failed {
    fn from(e: PyErr) -> Self {
        Failed::Python(e)
    }
}

/// `{"model": .., ..., "overall": ..}`: the command line's `--json`.
fn scores_dict<'py>(py: Python<'py>, scores: &Scores) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for c in &scores.criteria {
        d.set_item(&c.name, c.score)?;
    }
    d.set_item("overall", scores.overall)?;
    Ok(d)
}

/// The runs as columns: the command line's `--csv` (`swing_up_time` NaN where never).
fn runs_dict<'py>(py: Python<'py>, protocol: &Protocol, records: &[RunRecord]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let criterion: Vec<&str> = records
        .iter()
        .map(|r| protocol.criteria[r.spec.criterion].name.as_str())
        .collect();
    let parameter: Vec<&str> = records
        .iter()
        .map(|r| {
            protocol.criteria[r.spec.criterion]
                .sweeps()
                .get(r.spec.sweep)
                .map_or("pulses", |s| s.label.as_str())
        })
        .collect();
    d.set_item("criterion", criterion)?;
    d.set_item("parameter", parameter)?;
    let column = |f: fn(&RunRecord) -> f64| PyArray1::from_vec(py, records.iter().map(f).collect());
    d.set_item(
        "level",
        PyArray1::from_vec(py, records.iter().map(|r| r.spec.level).collect()),
    )?;
    d.set_item("value", column(|r| r.spec.value))?;
    d.set_item(
        "repetition",
        PyArray1::from_vec(py, records.iter().map(|r| r.spec.repetition).collect()),
    )?;
    d.set_item(
        "success",
        PyArray1::from_vec(py, records.iter().map(|r| r.success).collect()),
    )?;
    d.set_item("swing_up_time", column(|r| r.swing_up_time.unwrap_or(f64::NAN)))?;
    d.set_item("peak_torque", column(|r| r.peak_torque))?;
    Ok(d)
}

/// Scores a controller on a protocol; see the package's documentation.
#[pyfunction]
#[pyo3(signature = (scenario=None, *, set=None, protocol="dfki-v1", seed=0, controller=None, progress=None, call_timeout=1.0))]
#[expect(clippy::too_many_arguments, reason = "Python's keyword arguments")]
pub fn robustness<'py>(
    py: Python<'py>,
    scenario: Option<&Bound<'py, PyAny>>,
    set: Option<&Bound<'py, PyDict>>,
    protocol: &str,
    seed: u32,
    controller: Option<&Bound<'py, PyAny>>,
    progress: Option<bool>,
    call_timeout: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let scenario = scenario::load(scenario, set)?;
    if let Some(c) = controller {
        check_callable(c)?;
        limit(call_timeout)?;
    }
    scenario.setup().map_err(|e| refused(&e))?;
    let protocol = Protocol::load(protocol).map_err(|e| refused(&e))?;
    let stop = Stop::new();
    let engine = Engine::new(protocol, &scenario, seed)
        .map_err(|e| refused(&e))?
        .stopped_by(stop.clone());
    let protocol = engine.protocol();
    let runs = protocol.runs();
    let steps = runs as f64 * protocol.steps() as f64;
    let bar = bar(progress, "robustness", runs as u64, steps, controller.is_some());
    let mut calls = 0u64;
    let records = match controller {
        Some(callable) => {
            let watchdog = Watchdog::start(py, limit(call_timeout)?)?;
            let last = std::cell::Cell::new(0u64);
            let ran = engine.run_serial_with::<PyLaw<'py>, Failed>(
                &engine.specs(),
                &mut |_, setup| {
                    let law = PyLaw::new(callable, &watchdog.shared, setup.supervisor.energy)?;
                    law.start()?;
                    Ok(law)
                },
                &mut |sim| {
                    last.set(sim.controller.calls());
                    match sim.controller.take_failure() {
                        Some(e) => Err(Failed::Python(e)),
                        None => Ok(()),
                    }
                },
                &mut |_| {
                    calls += last.get();
                    bar.inc(1);
                    Ok(())
                },
            );
            match ran {
                Ok(records) => records,
                Err(Failed::Python(e)) => {
                    bar.abandon();
                    return Err(e);
                }
                Err(Failed::Library(e)) => {
                    bar.abandon();
                    return Err(refused(&e));
                }
            }
        }
        None => interruptible(py, &stop, || {
            engine.run_cpu(&mut |batch| {
                bar.inc(batch.len() as u64);
                Ok(())
            })
        })?
        .map_err(|e| refused(&e))?,
    };
    bar.finish_and_clear();
    let d = PyDict::new(py);
    d.set_item("protocol", &protocol.name)?;
    d.set_item("seed", seed)?;
    d.set_item("scores", scores_dict(py, &scores(protocol, &records))?)?;
    d.set_item("runs", runs_dict(py, protocol, &records)?)?;
    if controller.is_some() {
        d.set_item("controller_calls", calls)?;
    }
    Ok(d)
}
