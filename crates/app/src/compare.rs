//! A second simulation run beside the main one (`--compare`, the app's Compare menu):
//! the worker steps both in lockstep, so that every sample of one has a sample of the
//! other at the same time, and each run is exactly what it would be alone.

use std::panic::AssertUnwindSafe;

use super::worker::{Stopped, panic_message};
use pendubot_core::scenario::{Scenario, ScenarioError, Setup};
use pendubot_core::sim::{Pulse, Sample, Simulation};

/// The second run: its scenario, and the samples it made since the last batch.
pub(crate) struct Companion {
    pub(crate) scenario: Scenario,
    setup: Setup,
    pub(crate) sim: Simulation,
    pub(crate) pending: Vec<Sample>,
    pub(crate) stopped: Option<Stopped>,
}

/// Why a scenario cannot run beside another.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    #[error(
        "the compared scenario steps at sim.dt = {compare} s and the main one at {main} s; both must share one clock (give both the same sim.dt)"
    )]
    Clock { main: f64, compare: f64 },
    #[error("the compared scenario: {0}")]
    Scenario(#[from] ScenarioError),
}

/// Checks that `compare` can run in lockstep with a run at `main_dt`, and sets it up.
pub fn check_pair(main_dt: f64, compare: &Scenario) -> Result<Setup, CompareError> {
    let setup = compare.setup()?;
    if compare.sim.dt.to_bits() != main_dt.to_bits() {
        return Err(CompareError::Clock {
            main: main_dt,
            compare: compare.sim.dt,
        });
    }
    Ok(setup)
}

impl Companion {
    pub(crate) fn new(scenario: Scenario, setup: Setup) -> Self {
        let sim = setup.simulation();
        let first = sim.sample();
        Self {
            scenario,
            setup,
            sim,
            pending: vec![first],
            stopped: None,
        }
    }

    /// From its initial state again, with the scenario's own pulses only.
    pub(crate) fn reset(&mut self) {
        self.sim = self.setup.simulation();
        self.stopped = None;
        self.pending.clear();
        self.pending.push(self.sim.sample());
    }

    /// The main run's kick, given to this one at the same moment.
    pub(crate) fn add_pulse(&mut self, pulse: Pulse) {
        self.sim.add_pulse(pulse);
    }

    /// The `n` steps the main run just took; a divergence or a panic stops this run
    /// only (the main one goes on).
    pub(crate) fn advance(&mut self, n: u64) {
        if self.stopped.is_none() {
            self.stopped = run_steps(&mut self.sim, &mut self.pending, n);
        }
    }
}

/// Runs `n` steps of `sim`, keeping every sample; returns why it stopped early, if it did.
pub(crate) fn run_steps(sim: &mut Simulation, pending: &mut Vec<Sample>, n: u64) -> Option<Stopped> {
    let result = std::panic::catch_unwind(AssertUnwindSafe(|| {
        for _ in 0..n {
            sim.step()?;
            pending.push(sim.sample());
        }
        Ok::<(), pendubot_core::sim::Divergence>(())
    }));
    match result {
        Ok(Ok(())) => None,
        Ok(Err(divergence)) => Some(Stopped::Diverged(divergence)),
        Err(p) => Some(Stopped::Crashed {
            message: panic_message(p.as_ref()),
        }),
    }
}
