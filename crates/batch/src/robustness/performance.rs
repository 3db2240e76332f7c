//! The performance score of a protocol (the DFKI platform's simulation performance
//! leaderboards): one nominal run from hanging, recorded at every step, and seven
//! measures of it (swing-up time, energy, peak torque, integrated torque, torque cost,
//! torque smoothness, velocity cost) combined by the board's formula.
//!
//! The record has one row per step: the time and state after the step and the torque
//! the motor held over it, as the platform's simulator writes its trajectory (its first
//! row is the state after the first step, with the kick that made it). Each sum runs over
//! every row but the last, each with the step to the next row, as the platform's
//! `leaderboard.py` sums them.

use serde::Deserialize;

use super::{Engine, RobustnessError};
use pendubot_core::model::State;

/// What a performance score measures of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Measure {
    /// The time from which the tip stays above the line until the end, s.
    SwingUpTime,
    /// `sum |dq1 tau|` between rows: the mechanical work in absolute value, J.
    Energy,
    /// The largest |torque|, N m.
    MaxTorque,
    /// `sum |tau| dt`, N m s.
    IntegratedTorque,
    /// `sum tau^2 dt`, N^2 m^2 s.
    TorqueCost,
    /// The standard deviation of the torque's change from row to row, N m.
    TorqueSmoothness,
    /// `sum (dq1^2 + dq2^2) dt`, rad^2/s.
    VelocityCost,
}

impl Measure {
    /// Every measure, in the platform's column order.
    pub const ALL: [Measure; 7] = [
        Measure::SwingUpTime,
        Measure::Energy,
        Measure::MaxTorque,
        Measure::IntegratedTorque,
        Measure::TorqueCost,
        Measure::TorqueSmoothness,
        Measure::VelocityCost,
    ];

    /// The key in `--json` and in the protocol file.
    pub fn name(self) -> &'static str {
        match self {
            Measure::SwingUpTime => "swing_up_time",
            Measure::Energy => "energy",
            Measure::MaxTorque => "max_torque",
            Measure::IntegratedTorque => "integrated_torque",
            Measure::TorqueCost => "torque_cost",
            Measure::TorqueSmoothness => "torque_smoothness",
            Measure::VelocityCost => "velocity_cost",
        }
    }

    /// The leaderboard's column, with its unit.
    pub fn title(self) -> &'static str {
        match self {
            Measure::SwingUpTime => "Swing-up time [s]",
            Measure::Energy => "Energy [J]",
            Measure::MaxTorque => "Max. torque [N m]",
            Measure::IntegratedTorque => "Integrated torque [N m s]",
            Measure::TorqueCost => "Torque cost [N² m² s]",
            Measure::TorqueSmoothness => "Torque smoothness [N m]",
            Measure::VelocityCost => "Velocity cost [rad²/s]",
        }
    }
}

/// How the measures make the score.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Formula {
    /// Version 1: `success (1 - sum w_i c_i / n_i)`.
    Linear,
    /// Version 2: `success (1 - 1/m sum tanh(pi w_i c_i / n_i))`, `m` the number of
    /// non-zero weights.
    Tanh,
}

/// One measure of the score: its weight and its normalizer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Term {
    pub measure: Measure,
    pub weight: f64,
    pub normalizer: f64,
}

/// A performance score's rule: the line the tip must stay above (a fraction of
/// `l1 + l2` above the shoulder), the formula and its terms.
#[derive(Debug, Clone, PartialEq)]
pub struct PerformanceRule {
    pub height: f64,
    pub formula: Formula,
    /// Every measure with a weight (zero ones included: the table shows the non-zero
    /// ones only, as the platform's does).
    pub terms: Vec<Term>,
}

/// A recorded run: per row the time, the state after a step and the torque the motor
/// held over that step.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    pub t: Vec<f64>,
    pub x: Vec<State>,
    pub tau: Vec<f64>,
}

impl Trajectory {
    pub fn len(&self) -> usize {
        self.t.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    fn push(&mut self, t: f64, x: State, tau: f64) {
        self.t.push(t);
        self.x.push(x);
        self.tau.push(tau);
    }
}

/// A run's measures and its score.
#[derive(Debug, Clone, PartialEq)]
pub struct Performance {
    /// The tip stays above the line from some row before the second-to-last on.
    pub success: bool,
    /// Each measure of the rule's terms, in their order (the swing-up time infinite
    /// when the run ended early).
    pub values: Vec<(Measure, f64)>,
    pub score: f64,
}

impl Performance {
    /// The value of `measure`.
    pub fn value(&self, measure: Measure) -> Option<f64> {
        self.values.iter().find(|(m, _)| *m == measure).map(|(_, v)| *v)
    }
}

/// The tip's height above the shoulder (q1 from the horizontal, q2 relative).
pub fn tip_height(x: &State, l1: f64, l2: f64) -> f64 {
    l1 * x.q1.sin() + l2 * (x.q1 + x.q2).sin()
}

/// The time from which the tip stays above `line` (m above the shoulder) to the end:
/// the earliest row of the unbroken run of rows above it that ends at the second-to-last
/// row (the last row is not looked at, nor the first), else the last row's time; and
/// infinite if the record stops short of 99 % of `horizon`. The platform's rule.
pub fn swing_up_time(trajectory: &Trajectory, l1: f64, l2: f64, line: f64, horizon: f64) -> f64 {
    let n = trajectory.len();
    let Some(&last) = trajectory.t.last() else {
        return f64::INFINITY;
    };
    if last < 0.99 * horizon {
        return f64::INFINITY;
    }
    let mut index = n - 1;
    for i in (1..n.saturating_sub(1)).rev() {
        if tip_height(&trajectory.x[i], l1, l2) > line {
            index = i;
        } else {
            break;
        }
    }
    trajectory.t[index]
}

/// The rows but the last, each with the step to the next row.
fn steps(trajectory: &Trajectory) -> impl Iterator<Item = (usize, f64)> + '_ {
    trajectory.t.windows(2).enumerate().map(|(i, w)| (i, w[1] - w[0]))
}

/// `sum |(q1[i+1] - q1[i]) tau[i]|` (the elbow has no motor: its term is zero).
pub fn energy(trajectory: &Trajectory) -> f64 {
    trajectory
        .x
        .windows(2)
        .zip(&trajectory.tau)
        .map(|(w, tau)| ((w[1].q1 - w[0].q1) * tau).abs())
        .sum()
}

pub fn max_torque(trajectory: &Trajectory) -> f64 {
    trajectory.tau.iter().fold(0.0, |m, t| m.max(t.abs()))
}

pub fn integrated_torque(trajectory: &Trajectory) -> f64 {
    steps(trajectory).map(|(i, dt)| trajectory.tau[i].abs() * dt).sum()
}

pub fn torque_cost(trajectory: &Trajectory) -> f64 {
    steps(trajectory)
        .map(|(i, dt)| trajectory.tau[i] * trajectory.tau[i] * dt)
        .sum()
}

/// The standard deviation (over all changes, not one less) of `tau[i+1] - tau[i]`.
pub fn torque_smoothness(trajectory: &Trajectory) -> f64 {
    let changes: Vec<f64> = trajectory.tau.windows(2).map(|w| w[1] - w[0]).collect();
    if changes.is_empty() {
        return 0.0;
    }
    let n = changes.len() as f64;
    let mean = changes.iter().sum::<f64>() / n;
    (changes.iter().map(|c| (c - mean) * (c - mean)).sum::<f64>() / n).sqrt()
}

pub fn velocity_cost(trajectory: &Trajectory) -> f64 {
    steps(trajectory)
        .map(|(i, dt)| {
            let x = &trajectory.x[i];
            (x.dq1 * x.dq1 + x.dq2 * x.dq2) * dt
        })
        .sum()
}

impl PerformanceRule {
    /// The measures and score of `trajectory` on a plant with links `l1`, `l2`, over
    /// `horizon` seconds.
    pub fn evaluate(&self, trajectory: &Trajectory, l1: f64, l2: f64, horizon: f64) -> Performance {
        let time = swing_up_time(trajectory, l1, l2, self.height * (l1 + l2), horizon);
        let success = trajectory.t.last().is_some_and(|&last| time < last);
        let values: Vec<(Measure, f64)> = self
            .terms
            .iter()
            .map(|term| {
                let v = match term.measure {
                    Measure::SwingUpTime => time,
                    Measure::Energy => energy(trajectory),
                    Measure::MaxTorque => max_torque(trajectory),
                    Measure::IntegratedTorque => integrated_torque(trajectory),
                    Measure::TorqueCost => torque_cost(trajectory),
                    Measure::TorqueSmoothness => torque_smoothness(trajectory),
                    Measure::VelocityCost => velocity_cost(trajectory),
                };
                (term.measure, v)
            })
            .collect();
        let score = if success { self.combine(&values) } else { 0.0 };
        Performance { success, values, score }
    }

    /// The formula on a successful run's measures (in the order of the terms).
    pub fn combine(&self, values: &[(Measure, f64)]) -> f64 {
        let ratios = self
            .terms
            .iter()
            .zip(values)
            .map(|(term, (_, v))| (term.weight, term.weight * v / term.normalizer));
        match self.formula {
            Formula::Linear => 1.0 - ratios.map(|(_, r)| r).sum::<f64>(),
            Formula::Tanh => {
                let weighted = self.terms.iter().filter(|t| t.weight != 0.0).count().max(1) as f64;
                1.0 - ratios
                    .filter(|(w, _)| *w != 0.0)
                    .map(|(_, r)| (std::f64::consts::PI * r).tanh())
                    .sum::<f64>()
                    / weighted
            }
        }
    }

    /// The terms with a non-zero weight: the board's columns.
    pub fn weighted(&self) -> impl Iterator<Item = &Term> {
        self.terms.iter().filter(|t| t.weight != 0.0)
    }
}

/// The protocol's nominal run (no perturbation, the protocol's seed), recorded at every
/// step to the horizon or until it diverges.
pub fn nominal_run(engine: &Engine) -> Result<Trajectory, RobustnessError> {
    let protocol = engine.protocol();
    let setup = engine.nominal().setup().map_err(|error| RobustnessError::Nominal {
        protocol: protocol.name.clone(),
        error: Box::new(error),
    })?;
    let mut sim = setup.simulation();
    let steps = protocol.steps();
    let mut trajectory = Trajectory::default();
    trajectory.t.reserve(steps as usize);
    trajectory.x.reserve(steps as usize);
    trajectory.tau.reserve(steps as usize);
    for _ in 0..steps {
        if sim.step().is_err() {
            break;
        }
        // After the step: its end state, and the torque held over it.
        let sample = sim.sample();
        trajectory.push(sample.t, sample.state, sample.tau);
    }
    Ok(trajectory)
}

/// The performance of the protocol's nominal run by `rule`; the plant's link lengths
/// (params.l1, params.l2) place the line.
pub fn performance(engine: &Engine, rule: &PerformanceRule) -> Result<Performance, RobustnessError> {
    let (l1, l2) = link_lengths(engine)?;
    let trajectory = nominal_run(engine)?;
    Ok(rule.evaluate(&trajectory, l1, l2, engine.protocol().horizon))
}

/// The nominal plant's link lengths, which a performance score's line needs.
pub fn link_lengths(engine: &Engine) -> Result<(f64, f64), RobustnessError> {
    let p = &engine.nominal().params;
    match (p.l1, p.l2) {
        (Some(l1), Some(l2)) => Ok((l1, l2)),
        _ => Err(RobustnessError::Malformed {
            origin: engine.protocol().name.clone(),
            line: None,
            message:
                "a performance score needs the plant's link lengths: give \"params.l1\" and \"params.l2\" in [nominal]"
                    .to_string(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    /// Four rows 0.5 s apart: hanging, then up for the last three, with torques
    /// 2, -1, 3, 0 and velocities chosen by hand.
    fn four_rows() -> Trajectory {
        let mut t = Trajectory::default();
        t.push(0.5, State::new(-FRAC_PI_2, 1.0, 0.0, 2.0), 2.0);
        t.push(1.0, State::new(FRAC_PI_2 - 0.1, 0.0, 0.0, 0.0), -1.0);
        t.push(1.5, State::new(FRAC_PI_2, 3.0, 0.0, 0.0), 3.0);
        t.push(2.0, State::new(FRAC_PI_2 + 0.2, 0.0, 0.0, 0.0), 0.0);
        t
    }

    #[test]
    fn each_measure_is_the_sum_worked_by_hand() {
        let t = four_rows();
        // |dq1 tau| over rows 0-1, 1-2, 2-3: |(pi - 0.1) 2| + |0.1 (-1)| + |0.2 3|.
        assert!((energy(&t) - ((PI - 0.1) * 2.0 + 0.1 + 0.6)).abs() < 1e-12);
        assert_eq!(max_torque(&t), 3.0);
        // (|2| + |-1| + |3|) 0.5; the last row's torque is not summed.
        assert!((integrated_torque(&t) - 3.0).abs() < 1e-12);
        assert!((torque_cost(&t) - (4.0 + 1.0 + 9.0) * 0.5).abs() < 1e-12);
        // Changes -3, 4, -3: mean -2/3, squares 49/9, 196/9, 49/9 over 3.
        let sd = ((49.0 + 196.0 + 49.0) / 27.0_f64).sqrt();
        assert!((torque_smoothness(&t) - sd).abs() < 1e-12);
        // (1 + 4) 0.5 + 0 + 9 * 0.5: dq2 = 2 in the first row (State::new is q1, dq1, q2, dq2).
        assert!((velocity_cost(&t) - (5.0 * 0.5 + 0.0 + 9.0 * 0.5)).abs() < 1e-12);
    }

    #[test]
    fn the_swing_up_time_skips_the_last_row_and_needs_the_horizon() {
        let t = four_rows();
        // Rows 1 and 2 are up (the loop looks at rows 2 and 1): from 1.0 s.
        assert_eq!(swing_up_time(&t, 0.3, 0.2, 0.45, 2.0), 1.0);
        // A record ending before 99 % of the horizon never swings up.
        assert_eq!(swing_up_time(&t, 0.3, 0.2, 0.45, 2.1), f64::INFINITY);
        // The last row down does not matter; the second-to-last down is the last row's time.
        let mut down = t.clone();
        down.x[3] = State::new(-FRAC_PI_2, 0.0, 0.0, 0.0);
        assert_eq!(swing_up_time(&down, 0.3, 0.2, 0.45, 2.0), 1.0);
        down.x[2] = State::new(-FRAC_PI_2, 0.0, 0.0, 0.0);
        assert_eq!(swing_up_time(&down, 0.3, 0.2, 0.45, 2.0), 2.0);
    }

    fn rule(formula: Formula, weights: [f64; 7], normalizers: [f64; 7]) -> PerformanceRule {
        PerformanceRule {
            height: 0.9,
            formula,
            terms: Measure::ALL
                .iter()
                .zip(weights.iter().zip(normalizers))
                .map(|(&measure, (&weight, normalizer))| Term {
                    measure,
                    weight,
                    normalizer,
                })
                .collect(),
        }
    }

    #[test]
    fn the_two_formulas_by_hand() {
        let t = four_rows();
        let linear = rule(
            Formula::Linear,
            [0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5],
            [10.0, 1.0, 1.0, 1.0, 1.0, 1.0, 70.0],
        );
        let p = linear.evaluate(&t, 0.3, 0.2, 2.0);
        assert!(p.success);
        // 1 - (0.5 * 1.0 / 10 + 0.5 * 7.0 / 70) = 0.9.
        assert!((p.score - 0.9).abs() < 1e-12, "{p:?}");
        let tanh = rule(
            Formula::Tanh,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
            [4.0, 1.0, 1.0, 1.0, 1.0, 1.0, 28.0],
        );
        let p = tanh.evaluate(&t, 0.3, 0.2, 2.0);
        // 1 - (tanh(pi / 4) + tanh(pi / 4)) / 2.
        assert!((p.score - (1.0 - (PI / 4.0).tanh())).abs() < 1e-12, "{p:?}");
        // No success, no score.
        let p = tanh.evaluate(&t, 0.3, 0.2, 2.1);
        assert!(!p.success);
        assert_eq!(p.score, 0.0);
    }
}
