//! `simulate`: one run, its trace as NumPy arrays and its summary, the command line's
//! report with it when the scenario's own controller drives the arm.

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::law::{PyLaw, check_callable, limit};
use crate::run::{bar, interruptible, make_sampled};
use crate::watchdog::Watchdog;
use crate::{PendubotError, refused, scenario};
use pendubot_core::cancel::{Interrupted, Stop};
use pendubot_core::control::{Controller, Mode};
use pendubot_core::scenario::Key;
use pendubot_core::sim::{Sample, Simulation};
use pendubot_core::summary;

/// The most steps one run may take (the command line's bound: 2^40).
const MAX_STEPS: f64 = 1_099_511_627_776.0;
/// Steps between two looks at the stop token in native work.
const CHUNK: u64 = 20_000;

/// The trace, one entry per kept sample.
#[derive(Default)]
struct Trace {
    t: Vec<f64>,
    state: Vec<f64>,
    tau: Vec<f64>,
    tau_desired: Vec<f64>,
    energy_error: Vec<f64>,
    lyapunov: Vec<f64>,
    balance: Vec<bool>,
    measured: Vec<f64>,
    disturbance: Vec<f64>,
}

impl Trace {
    fn push(&mut self, s: &Sample) {
        self.t.push(s.t);
        let x = s.state;
        self.state.extend([x.q1, x.dq1, x.q2, x.dq2]);
        self.tau.push(s.tau);
        self.tau_desired.push(s.tau_desired);
        self.energy_error.push(s.energy_error);
        self.lyapunov.push(s.lyapunov);
        self.balance.push(s.mode == Mode::Balance);
        let m = s.measured.unwrap_or(x);
        self.measured.extend([m.q1, m.dq1, m.q2, m.dq2]);
        self.disturbance.extend(s.disturbance);
    }

    fn into_dict<'py>(self, py: Python<'py>, hardware: bool) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let n = self.t.len();
        d.set_item("t", PyArray1::from_vec(py, self.t))?;
        d.set_item("x", PyArray1::from_vec(py, self.state).reshape([n, 4])?)?;
        d.set_item("tau", PyArray1::from_vec(py, self.tau))?;
        d.set_item("tau_desired", PyArray1::from_vec(py, self.tau_desired))?;
        d.set_item("energy_error", PyArray1::from_vec(py, self.energy_error))?;
        d.set_item("lyapunov", PyArray1::from_vec(py, self.lyapunov))?;
        d.set_item("balance", PyArray1::from_vec(py, self.balance))?;
        if hardware {
            d.set_item("measured", PyArray1::from_vec(py, self.measured).reshape([n, 4])?)?;
            d.set_item("disturbance", PyArray1::from_vec(py, self.disturbance).reshape([n, 2])?)?;
        }
        Ok(d)
    }
}

/// The run's figures, as the report states them.
fn summary_dict<'py, C: Controller>(py: Python<'py>, sim: &Simulation<C>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let x = sim.state();
    d.set_item("time", sim.time())?;
    d.set_item("steps", sim.steps())?;
    d.set_item("final_state", vec![x.q1, x.dq1, x.q2, x.dq2])?;
    d.set_item("diverged", sim.diverged().map(|e| e.to_string()))?;
    d.set_item("switched_at", sim.switched().map(|(t, _)| t))?;
    d.set_item("reswings", sim.reswings())?;
    d.set_item("work", sim.work())?;
    d.set_item("dissipation", sim.dissipation())?;
    d.set_item("disturbance_work", sim.disturbance_work())?;
    d.set_item("friction_loss", sim.friction_loss())?;
    d.set_item("peak_tau", sim.peak_tau())?;
    d.set_item("min_denominator", sim.min_denominator())?;
    Ok(d)
}

/// Simulates a scenario; see the package's documentation.
#[pyfunction]
#[pyo3(signature = (scenario=None, *, set=None, duration=None, dt=None, controller=None, every=1, progress=None, call_timeout=1.0))]
#[expect(clippy::too_many_arguments, reason = "Python's keyword arguments")]
pub fn simulate<'py>(
    py: Python<'py>,
    scenario: Option<&Bound<'py, PyAny>>,
    set: Option<&Bound<'py, PyDict>>,
    duration: Option<f64>,
    dt: Option<f64>,
    controller: Option<&Bound<'py, PyAny>>,
    every: u64,
    progress: Option<bool>,
    call_timeout: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let mut scenario = scenario::load(scenario, set)?;
    if let Some(d) = duration {
        scenario
            .set_number(Key::SimDuration, d)
            .map_err(|m| PendubotError::new_err(format!("duration {d}: {m}")))?;
    }
    if let Some(dt) = dt {
        scenario
            .set_number(Key::SimDt, dt)
            .map_err(|m| PendubotError::new_err(format!("dt {dt}: {m}")))?;
    }
    if every == 0 {
        return Err(PendubotError::new_err("every = 0: keep a sample every 1 or more steps"));
    }
    if let Some(c) = controller {
        // The check of the callable before the scenario's: a wrong controller is named.
        check_callable(c)?;
        limit(call_timeout)?;
        make_sampled(&mut scenario)?;
    }
    let setup = scenario.setup().map_err(|e| refused(&e))?;
    let steps = (setup.duration / setup.config.dt).round();
    if steps > MAX_STEPS {
        return Err(PendubotError::new_err(format!(
            "{steps:.3e} steps (sim.duration {} s at sim.dt {} s) is more than the {MAX_STEPS:.3e} a run may take; give a shorter duration or a larger dt",
            setup.duration, setup.config.dt
        )));
    }
    let hardware = !setup.hardware.is_ideal();
    let out = match controller {
        Some(callable) => {
            let watchdog = Watchdog::start(py, limit(call_timeout)?)?;
            let law = PyLaw::new(callable, &watchdog.shared, setup.supervisor.energy)?;
            law.start()?;
            let mut sim = setup.simulation_with(law);
            let mut trace = Trace::default();
            trace.push(&sim.sample());
            let total = sim.steps_until(setup.duration);
            let bar = bar(progress, "simulate", total, total as f64, true);
            for _ in 0..total {
                let stepped = sim.step();
                if let Some(e) = sim.controller.take_failure() {
                    bar.abandon();
                    return Err(e);
                }
                if stepped.is_err() {
                    break;
                }
                if sim.steps().is_multiple_of(every) {
                    trace.push(&sim.sample());
                }
                if sim.steps().is_multiple_of(1024) {
                    bar.set_position(sim.steps());
                }
            }
            bar.finish_and_clear();
            let d = trace.into_dict(py, hardware)?;
            let s = summary_dict(py, &sim)?;
            s.set_item("controller_calls", sim.controller.calls())?;
            d.set_item("summary", s)?;
            d
        }
        None => {
            let stop = Stop::new();
            let mut sim = setup.simulation();
            let total = sim.steps_until(setup.duration);
            let bar = bar(progress, "simulate", total, total as f64, false);
            let (sim, trace, ended) = interruptible(py, &stop, || {
                let mut trace = Trace::default();
                trace.push(&sim.sample());
                let ended = run_native(&mut sim, total, every, &stop, &bar, &mut trace);
                (sim, trace, ended)
            })?;
            bar.finish_and_clear();
            ended.map_err(|e| pyo3::exceptions::PyKeyboardInterrupt::new_err(e.to_string()))?;
            let d = trace.into_dict(py, hardware)?;
            let s = summary_dict(py, &sim)?;
            d.set_item("summary", s)?;
            d.set_item("report", summary::report(&scenario, &setup, &sim))?;
            d
        }
    };
    Ok(out)
}

/// The scenario's own controller for `total` steps, a sample kept every `every`, the
/// stop token looked at between chunks; a divergence ends the trace where it happened.
fn run_native(
    sim: &mut Simulation,
    total: u64,
    every: u64,
    stop: &Stop,
    bar: &indicatif::ProgressBar,
    trace: &mut Trace,
) -> Result<(), Interrupted> {
    let mut left = total;
    while left > 0 {
        stop.check()?;
        let n = left.min(CHUNK);
        for _ in 0..n {
            if sim.step().is_err() {
                return Ok(());
            }
            if sim.steps().is_multiple_of(every) {
                trace.push(&sim.sample());
            }
        }
        left -= n;
        bar.inc(n);
    }
    Ok(())
}
