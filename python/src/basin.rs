//! `basin`: a start map or a gain map over two swept keys, as NumPy arrays (row `iy`
//! at the y value, column `ix` at the x value) with the command line's counts.

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::law::{PyLaw, check_callable, limit};
use crate::run::{bar, interruptible, make_sampled};
use crate::watchdog::Watchdog;
use crate::{PendubotError, refused, scenario};
use pendubot_batch::{
    Axis, BALANCE_TOLERANCE, BatchError, CellSetups, Counts, CpuLanes, MapSpec, Outcome, OutcomeClass,
    run_cpu_cells_with,
};
use pendubot_core::cancel::Stop;
use pendubot_core::control::Mode;
use pendubot_core::scenario::{Key, Setup};

/// The classes, in the order of their codes in `class`.
const CLASSES: [OutcomeClass; 4] = [
    OutcomeClass::Balanced,
    OutcomeClass::Lost,
    OutcomeClass::Never,
    OutcomeClass::Diverged,
];

/// Cells whose setups are built at a time under a Python controller.
const PY_CELLS: usize = 256;

/// `N` (N x N) or `WxH`, as `--grid` takes it.
fn grid(value: &Bound<'_, PyAny>) -> PyResult<(usize, usize)> {
    let bad = |text: String| PendubotError::new_err(BatchError::GridSyntax(text).to_string());
    if let Ok(n) = value.extract::<usize>() {
        return Ok((n, n));
    }
    let text: String = value.extract().map_err(|_| bad(value.to_string()))?;
    let parse = |s: &str| s.trim().parse::<usize>().map_err(|_| bad(text.clone()));
    match text.split_once(['x', 'X']) {
        Some((w, h)) => Ok((parse(w)?, parse(h)?)),
        None => {
            let n = parse(&text)?;
            Ok((n, n))
        }
    }
}

/// One cell under a Python controller, which has no modes of its own: caught when the
/// scenario's switching rule first admits the true state, balanced when the final
/// state is within the map's tolerance of the top, diverged in `swing` before the
/// catch and in `balance` after it.
fn python_cell(setup: &Setup, law: PyLaw<'_>, duration: f64) -> PyResult<(Outcome, u64)> {
    law.start()?;
    let rule = setup.supervisor.rule;
    let mut sim = setup.simulation_with(law);
    let mut switch_time = rule.admits(&sim.state()).then_some(0.0);
    let mut diverged = false;
    for _ in 0..sim.steps_until(duration) {
        let stepped = sim.step();
        if let Some(e) = sim.controller.take_failure() {
            return Err(e);
        }
        if stepped.is_err() {
            diverged = true;
            break;
        }
        if switch_time.is_none() && rule.admits(&sim.state()) {
            switch_time = Some(sim.time());
        }
    }
    let balanced = !diverged && sim.state().error_from_top().iter().all(|e| e.abs() < BALANCE_TOLERANCE);
    let mode = if switch_time.is_some() {
        Mode::Balance
    } else {
        Mode::Swing
    };
    let outcome = Outcome {
        switch_time,
        balanced: balanced && switch_time.is_some(),
        diverged_in: diverged.then_some(mode),
        peak_tau: sim.peak_tau(),
        min_denominator: sim.min_denominator(),
    };
    Ok((outcome, sim.controller.calls()))
}

/// A map of outcomes over two keys; see the package's documentation.
#[pyfunction]
#[pyo3(signature = (scenario=None, *, x, y, set=None, grid=None, duration=None, controller=None, progress=None, call_timeout=1.0))]
#[expect(clippy::too_many_arguments, reason = "Python's keyword arguments")]
pub fn basin<'py>(
    py: Python<'py>,
    scenario: Option<&Bound<'py, PyAny>>,
    x: &str,
    y: &str,
    set: Option<&Bound<'py, PyDict>>,
    grid: Option<&Bound<'py, PyAny>>,
    duration: Option<f64>,
    controller: Option<&Bound<'py, PyAny>>,
    progress: Option<bool>,
    call_timeout: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let mut scenario = scenario::load(scenario, set)?;
    let x_axis = Axis::parse(x).map_err(|e| PendubotError::new_err(format!("x: {}", crate::message(&e))))?;
    let y_axis = Axis::parse(y).map_err(|e| PendubotError::new_err(format!("y: {}", crate::message(&e))))?;
    let (width, height) = match grid {
        Some(g) => self::grid(g)?,
        None => (64, 64),
    };
    let duration = match duration {
        Some(d) if !(d.is_finite() && d > 0.0) => {
            return Err(PendubotError::new_err(format!(
                "duration {d}: must be a positive number of seconds"
            )));
        }
        Some(d) => {
            scenario
                .set_number(Key::SimDuration, d)
                .map_err(|e| PendubotError::new_err(format!("duration {d}: {e}")))?;
            d
        }
        None => scenario.sim.duration,
    };
    let spec = MapSpec {
        x: x_axis,
        y: y_axis,
        width,
        height,
        duration,
    };
    spec.validate().map_err(|e| refused(&e))?;
    if let Some(c) = controller {
        check_callable(c)?;
        limit(call_timeout)?;
        make_sampled(&mut scenario)?;
    }
    let mut setups = CellSetups::new(&scenario, &spec).map_err(|e| refused(&e))?;
    let cells = spec.cells();
    let steps = cells as f64 * (duration / scenario.sim.dt).round();
    let bar = bar(progress, "basin", cells as u64, steps, controller.is_some());
    let mut outcomes: Vec<Outcome> = Vec::with_capacity(cells);
    let mut calls = 0u64;
    match controller {
        Some(callable) => {
            let watchdog = Watchdog::start(py, limit(call_timeout)?)?;
            for first in (0..cells).step_by(PY_CELLS) {
                let batch = setups
                    .setups(first..(first + PY_CELLS).min(cells))
                    .map_err(|e| refused(&e))?;
                for setup in &batch {
                    let (outcome, n) = python_cell(
                        setup,
                        PyLaw::new(callable, &watchdog.shared, setup.supervisor.energy)?,
                        duration,
                    )
                    .inspect_err(|_| bar.abandon())?;
                    outcomes.push(outcome);
                    calls += n;
                    bar.inc(1);
                }
            }
        }
        None => {
            drop(setups);
            let stop = Stop::new();
            let scenario = &scenario;
            let spec = &spec;
            let out = &mut outcomes;
            let bar = &bar;
            interruptible(py, &stop, || {
                run_cpu_cells_with(
                    CpuLanes::best(),
                    scenario,
                    spec,
                    0..cells,
                    &mut |_, batch| {
                        out.extend_from_slice(batch);
                        Ok(())
                    },
                    &|n| bar.inc(n as u64),
                    &stop,
                )
            })?
            .map_err(|e| refused(&e))?;
        }
    }
    bar.finish_and_clear();
    let d = PyDict::new(py);
    let shape = [height, width];
    d.set_item("x_key", spec.x.key.name())?;
    d.set_item("y_key", spec.y.key.name())?;
    let xs: Vec<f64> = (0..width).map(|i| spec.x.value(i, width)).collect();
    let ys: Vec<f64> = (0..height).map(|i| spec.y.value(i, height)).collect();
    d.set_item("x", PyArray1::from_vec(py, xs))?;
    d.set_item("y", PyArray1::from_vec(py, ys))?;
    let grid_of = |f: fn(&Outcome) -> f64| PyArray1::from_vec(py, outcomes.iter().map(f).collect()).reshape(shape);
    d.set_item("switch_time", grid_of(|o| o.switch_time.unwrap_or(f64::NAN))?)?;
    d.set_item("peak_tau", grid_of(|o| o.peak_tau)?)?;
    d.set_item("min_denominator", grid_of(|o| o.min_denominator)?)?;
    d.set_item(
        "balanced",
        PyArray1::from_vec(py, outcomes.iter().map(|o| o.balanced).collect()).reshape(shape)?,
    )?;
    let code = |o: &Outcome| CLASSES.iter().position(|c| *c == o.class()).unwrap_or(0) as u8;
    d.set_item(
        "class",
        PyArray1::from_vec(py, outcomes.iter().map(code).collect()).reshape(shape)?,
    )?;
    d.set_item("classes", CLASSES.map(OutcomeClass::as_str).to_vec())?;
    let c = Counts::of(outcomes.iter().map(Outcome::class));
    let counts = PyDict::new(py);
    counts.set_item("balanced", c.balanced)?;
    counts.set_item("lost", c.lost)?;
    counts.set_item("never", c.never)?;
    counts.set_item("diverged", c.diverged)?;
    d.set_item("counts", counts)?;
    if controller.is_some() {
        d.set_item("controller_calls", calls)?;
    }
    Ok(d)
}
