//! The reference batch: the core simulator in f64, one run per cell, across all cores.

use rayon::prelude::*;

use super::simd::{CellRun, CpuLanes, simulate_cells_with};
use super::{BatchError, CellSetups, Map, MapSpec, Outcome, Sink, collect};
use pendubot_core::cancel::{Interrupted, Stop};
use pendubot_core::scenario::{Scenario, Setup};
use pendubot_core::sim::Simulation;

/// The outcome of a simulation as it stands.
pub fn outcome_of(sim: &Simulation) -> Outcome {
    CellRun::of(sim).outcome()
}

/// Runs one cell's setup to `duration` with the core's [`Simulation::step`].
pub fn simulate_cell(setup: &Setup, duration: f64) -> Outcome {
    let mut sims = [setup.simulation()];
    run_in_turn(&mut sims, duration);
    outcome_of(&sims[0])
}

/// Steps each simulation to `duration` (or its divergence), a step of each in turn:
/// one run's RK stages form a single chain of dependent operations, and the core
/// overlaps two independent chains better (the same steps, so the same outcomes).
pub(super) fn run_in_turn(sims: &mut [Simulation], duration: f64) {
    let mut left: Vec<u64> = sims.iter().map(|s| s.steps_until(duration)).collect();
    loop {
        let mut stepping = false;
        for (sim, left) in sims.iter_mut().zip(&mut left) {
            if *left > 0 {
                *left = if sim.step().is_err() { 0 } else { *left - 1 };
                stepping = true;
            }
        }
        if !stepping {
            break;
        }
    }
}

/// Cells per batch at most: their setups are built, run and handed on together (a
/// batch's setups take about 10 MB, and a batch is long enough that the threads' tails
/// do not matter).
const CPU_BATCH: usize = 1 << 14;

/// The map on the CPU, f64, every cell in parallel (rayon); a stop of the process
/// ([`Stop::process`]) ends it.
pub fn run_cpu(scenario: &Scenario, spec: &MapSpec) -> Result<Map, BatchError> {
    run_cpu_polling(scenario, spec, Stop::process())
}

/// [`run_cpu`], ended by `stop` instead (a background job's token): within one group of
/// cells' time, with [`BatchError::Interrupted`].
pub fn run_cpu_polling(scenario: &Scenario, spec: &MapSpec, stop: &Stop) -> Result<Map, BatchError> {
    collect(spec, |sink| {
        run_cpu_cells_with(CpuLanes::best(), scenario, spec, 0..spec.cells(), sink, &|_| {}, stop)
    })
}

/// The map on the CPU, batch by batch: each batch's outcomes go to `sink` as the batch
/// finishes, and nothing of the map is kept here.
pub fn run_cpu_streaming(scenario: &Scenario, spec: &MapSpec, sink: Sink) -> Result<(), BatchError> {
    run_cpu_cells(scenario, spec, 0..spec.cells(), sink)
}

/// The cells `cells` of the map (row-major indices) on the CPU, batch by batch, as
/// [`run_cpu_streaming`] runs them all: a shard of a map computes exactly what the
/// whole map computes for those cells. The cells run in the widest vector lanes the
/// CPU has ([`CpuLanes::best`]; the same outcomes bit for bit as the scalar step).
pub(crate) fn run_cpu_cells(
    scenario: &Scenario,
    spec: &MapSpec,
    cells: std::ops::Range<usize>,
    sink: Sink,
) -> Result<(), BatchError> {
    run_cpu_cells_with(CpuLanes::best(), scenario, spec, cells, sink, &|_| {}, Stop::process())
}

/// The cells `cells` of the map (row-major indices) on the CPU, as
/// [`run_cpu_streaming`] runs them all, stepped as `lanes` says (a kind the CPU lacks runs
/// scalar), and `done` told of every few cells as they finish (from any thread), long
/// before their batch is handed to `sink`: a progress bar moves with it. A stop of
/// `stop` (Ctrl+C on the process's token, or a job's own) skips the groups of cells not
/// yet started, so the run ends within one group's time.
pub fn run_cpu_cells_with(
    lanes: CpuLanes,
    scenario: &Scenario,
    spec: &MapSpec,
    cells: std::ops::Range<usize>,
    sink: Sink,
    done: &(dyn Fn(usize) + Sync),
    stop: &Stop,
) -> Result<(), BatchError> {
    let mut setups = CellSetups::new(scenario, spec)?;
    let n = cells.end.min(spec.cells());
    let run_group = |group: &[Setup]| -> Result<Vec<Outcome>, Interrupted> {
        stop.check()?;
        let outcomes: Vec<Outcome> = simulate_cells_with(lanes, group, spec.duration)
            .iter()
            .map(CellRun::outcome)
            .collect();
        done(group.len());
        Ok(outcomes)
    };
    // Smaller batches (about a second's work each) cost up to 50% more CPU time on a
    // 64x64 x 60 s map, measured: keep them large (`done` tells the progress).
    let per_batch = CPU_BATCH;
    for first in (cells.start..n).step_by(per_batch) {
        let batch = setups.setups(first..(first + per_batch).min(n))?;
        let groups: Vec<Vec<Outcome>> = batch
            .par_chunks(lanes.width())
            .with_min_len(1)
            .map(run_group)
            .collect::<Result<_, _>>()
            .map_err(BatchError::Interrupted)?;
        let outcomes: Vec<Outcome> = groups.into_iter().flatten().collect();
        sink(first, &outcomes)?;
    }
    Ok(())
}
