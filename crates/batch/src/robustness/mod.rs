//! Robustness scores on a published protocol (the DFKI underactuated lab's pendubot
//! benchmark): a protocol file names the nominal plant, the horizon, the success test
//! and the criteria; every run's setup is built from the user's scenario with the
//! protocol's nominal keys and the run's perturbation, the runs go in parallel on the
//! core simulator, and each criterion's score follows its rule.

use thiserror::Error;

use pendubot_core::model::State;
use pendubot_core::scenario::ScenarioError;

mod engine;
mod lanes;

pub mod leaderboard;
pub mod performance;
mod protocol;
mod score;
mod serial;
mod tune;

pub use engine::{Engine, RunRecord, RunSpec};
pub use protocol::{
    Criterion, CriterionError, MAX_RUNS, MAX_STEPS, PROTOCOL_KEYS, Perturbation, Physical, Protocol, PulseDraw, Score,
    ScoreRule, Success, SuccessKind, Sweep, Target, protocol_names, sweepable_keys,
};
pub use score::{why_overall_zero, why_zero};
pub use tune::{Objective, Search, Trial, TuneKey, TuneKeyError, Tuned, population, tune};

#[derive(Debug, Error)]
pub enum RobustnessError {
    #[error("unknown protocol '{name}': not a built-in one ({}) and no such file", protocol_names().join(", "))]
    Unknown { name: String },
    #[error("unknown leaderboard '{name}': the boards are {}", leaderboard::board_names().join(", "))]
    Board { name: String },
    #[error("tune: {0}")]
    Tune(String),
    #[error("cannot read protocol file {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("malformed protocol {origin}{}: {message}", line.map(|l| format!(", line {l}")).unwrap_or_default())]
    Malformed {
        origin: String,
        line: Option<usize>,
        message: String,
    },
    /// A criterion of a protocol file that cannot be run as written.
    #[error("malformed protocol {origin}{}: criterion {}: {error}", line.map(|l| format!(", line {l}")).unwrap_or_default(), criterion.escape_debug())]
    Criterion {
        /// The protocol file (or built-in protocol).
        origin: String,
        /// The line of the criterion, or of its sweep.
        line: Option<usize>,
        /// The criterion's name.
        criterion: String,
        /// What is wrong with it.
        error: Box<CriterionError>,
    },
    /// The user's scenario with the protocol's nominal keys is not a valid one.
    #[error("the scenario under protocol {protocol}: {error}")]
    Nominal {
        protocol: String,
        error: Box<ScenarioError>,
    },
    /// A run's perturbed scenario is not a valid one.
    #[error("protocol {protocol}, criterion {criterion}, {sweep} level {level} (value {value}): {error}")]
    Run {
        protocol: String,
        criterion: String,
        sweep: String,
        level: u32,
        value: f64,
        error: Box<ScenarioError>,
    },
    /// The engine's stop token asked the runs to stop (Ctrl+C, or a newer computation
    /// superseding them).
    #[error("{0}")]
    Interrupted(#[source] pendubot_core::cancel::Interrupted),
    /// The GPU batch could not run the protocol's runs.
    #[error(transparent)]
    Gpu(#[from] crate::BatchError),
}

/// The success test applied to a run's states as they come: the first time a state is
/// inside the box, and whether the last one is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Judge {
    success: Success,
    /// The first time a state was within the tolerances.
    pub first_inside: Option<f64>,
    last_inside: bool,
}

impl Judge {
    pub fn new(success: Success) -> Self {
        Self {
            success,
            first_inside: None,
            last_inside: false,
        }
    }

    /// Whether `x` is within the tolerances of the top (angles wrapped).
    pub(crate) fn inside(&self, x: &State) -> bool {
        // error_from_top is (q1, dq1, q2, dq2); the tolerances are (q1, q2, dq1, dq2).
        let [e_q1, e_dq1, e_q2, e_dq2] = x.error_from_top();
        let [t_q1, t_q2, t_dq1, t_dq2] = self.success.tolerance;
        e_q1.abs() <= t_q1 && e_q2.abs() <= t_q2 && e_dq1.abs() <= t_dq1 && e_dq2.abs() <= t_dq2
    }

    /// Takes the state at time `t`; true when the verdict is known already (a state
    /// inside under `any`), so the run may stop.
    pub fn observe(&mut self, t: f64, x: &State) -> bool {
        let inside = self.inside(x);
        self.observe_inside(t, inside)
    }

    /// [`Self::observe`], given whether the state at `t` is within the tolerances.
    pub(crate) fn observe_inside(&mut self, t: f64, inside: bool) -> bool {
        self.last_inside = inside;
        if self.last_inside && self.first_inside.is_none() {
            self.first_inside = Some(t);
        }
        self.last_inside && self.success.kind == SuccessKind::Any
    }

    /// The verdict once the run has ended (`diverged`: it stopped early, not at the
    /// horizon, so it has no final state).
    pub fn success(&self, diverged: bool) -> bool {
        match self.success.kind {
            SuccessKind::Any => self.first_inside.is_some(),
            SuccessKind::Final => !diverged && self.last_inside,
        }
    }
}

/// One criterion's score.
#[derive(Debug, Clone, PartialEq)]
pub struct CriterionScore {
    pub name: String,
    pub title: String,
    /// In [0, 1].
    pub score: f64,
    /// What passed (runs or levels, by the rule) and out of how many.
    pub passed: usize,
    pub of: usize,
}

/// A protocol's scores: each criterion's, and the mean of them.
#[derive(Debug, Clone, PartialEq)]
pub struct Scores {
    pub criteria: Vec<CriterionScore>,
    pub overall: f64,
}

/// The successes at each level of each sweep of criterion `c` (for pulses, one level):
/// `[sweep][level] = (value, successes, runs)`.
pub fn level_counts(protocol: &Protocol, c: usize, records: &[RunRecord]) -> Vec<Vec<(f64, usize, usize)>> {
    let criterion = &protocol.criteria[c];
    let mut counts: Vec<Vec<(f64, usize, usize)>> = match &criterion.perturbation {
        Perturbation::Sweeps(sweeps) => sweeps
            .iter()
            .map(|s| (0..s.levels).map(|i| (s.value(i), 0, 0)).collect())
            .collect(),
        Perturbation::Pulses(_) => vec![vec![(0.0, 0, 0)]],
    };
    for r in records.iter().filter(|r| r.spec.criterion == c) {
        if let Some(cell) = counts
            .get_mut(r.spec.sweep)
            .and_then(|levels| levels.get_mut(r.spec.level as usize))
        {
            cell.1 += usize::from(r.success);
            cell.2 += 1;
        }
    }
    counts
}

/// The scores of a protocol's runs, by each criterion's rule: successes over runs, or
/// levels where more than half of the repetitions succeed over levels.
pub fn scores(protocol: &Protocol, records: &[RunRecord]) -> Scores {
    let mut criteria = Vec::with_capacity(protocol.criteria.len());
    for (c, criterion) in protocol.criteria.iter().enumerate() {
        let counts = level_counts(protocol, c, records);
        let cells = counts.iter().flatten();
        let (passed, of) = match criterion.score {
            ScoreRule::Successes => cells.fold((0, 0), |(p, n), &(_, s, r)| (p + s, n + r)),
            ScoreRule::Majority => cells.fold((0, 0), |(p, n), &(_, s, r)| (p + usize::from(2 * s > r), n + 1)),
        };
        criteria.push(CriterionScore {
            name: criterion.name.clone(),
            title: criterion.title.clone(),
            score: if of == 0 { 0.0 } else { passed as f64 / of as f64 },
            passed,
            of,
        });
    }
    let overall = if criteria.is_empty() {
        0.0
    } else {
        criteria.iter().map(|c| c.score).sum::<f64>() / criteria.len() as f64
    };
    Scores { criteria, overall }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::FRAC_PI_2;

    use super::*;

    fn judge(kind: SuccessKind) -> Judge {
        Judge::new(Success {
            kind,
            tolerance: [0.1, 0.1, 0.5, 0.5],
        })
    }

    #[test]
    fn the_tolerances_are_in_the_protocols_order_and_angles_wrap() {
        let j = judge(SuccessKind::Any);
        // dq1 = 0.3 is within its 0.5, q2 = 0.3 is not within its 0.1.
        assert!(j.inside(&State::new(FRAC_PI_2, 0.3, 0.0, 0.0)));
        assert!(!j.inside(&State::new(FRAC_PI_2, 0.0, 0.3, 0.0)));
        // A full turn of each link is the top again.
        assert!(j.inside(&State::new(
            FRAC_PI_2 + 2.0 * std::f64::consts::PI,
            0.0,
            -4.0 * std::f64::consts::PI,
            0.0
        )));
    }
}
