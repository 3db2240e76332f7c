//! The reference batch: the core simulator in f64, one run per cell, across all cores.

use rayon::prelude::*;

use super::{BALANCE_TOLERANCE, BatchError, Map, MapSpec, Outcome, cell_setups};
use crate::control::{Controller, Mode};
use crate::scenario::{Scenario, Setup};
use crate::sim::Simulation;

/// The outcome of a simulation as it stands.
pub fn outcome_of(sim: &Simulation) -> Outcome {
    let diverged = sim.diverged().is_some();
    let balanced = !diverged
        && sim.controller.mode() == Mode::Balance
        && sim.state().error_from_top().iter().all(|e| e.abs() < BALANCE_TOLERANCE);
    Outcome {
        switch_time: sim.switched().map(|(t, _)| t),
        balanced,
        diverged,
        peak_tau: sim.peak_tau(),
        min_margin: sim.min_margin(),
    }
}

/// Runs one cell's setup to `duration` with the core's [`Simulation::step`].
pub fn simulate_cell(setup: &Setup, duration: f64) -> Outcome {
    let mut sim = setup.simulation();
    for _ in 0..sim.steps_until(duration) {
        if sim.step().is_err() {
            break;
        }
    }
    outcome_of(&sim)
}

/// The map on the CPU, f64, every cell in parallel (rayon).
pub fn run_cpu(scenario: &Scenario, spec: &MapSpec) -> Result<Map, BatchError> {
    let setups = cell_setups(scenario, spec)?;
    let cells = setups
        .par_iter()
        .with_min_len(1)
        .map(|s| simulate_cell(s, spec.duration))
        .collect();
    Ok(Map {
        spec: spec.clone(),
        cells,
    })
}
