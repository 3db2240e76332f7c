//! Identification: the plant's parameters by least squares on its dynamics, which are
//! linear in them. With `D ddq = (tau1, tau2) - C dq - g - friction` (5.4; tau2 is the
//! elbow's torque where a robot has one there, 0 on a pendubot), a row per
//! joint and sample, whose columns are what multiplies each parameter:
//!
//! ```text
//! shoulder: theta1 ddq1 + theta2 (ddq1 + ddq2)
//!         + theta3 (cos q2 (2 ddq1 + ddq2) - sin q2 dq2 (2 dq1 + dq2))
//!         + theta4 g cos q1 + theta5 g cos(q1 + q2)
//!         + Ir ((gr^2 + 1) ddq1 - gr ddq2) + b1 dq1 + cf1 atan(k dq1)   = tau1
//! elbow:    theta2 (ddq1 + ddq2) + theta3 (cos q2 ddq1 + sin q2 dq1^2)
//!         + theta5 g cos(q1 + q2) + Ir (gr^2 ddq2 - gr ddq1)
//!         + b2 dq2 + cf2 atan(k dq2)                                     = tau2
//! ```
//!
//! for known g, gear ratio gr and Coulomb steepness k, from the measured angles and
//! speeds and the torque. Each column is made of the raw signals and then filtered,
//! the accelerations as the filtered derivative of the speeds, all by one zero-phase
//! filter ([`super::smooth`]): the equations, linear in the parameters, hold between
//! the filtered columns as they do between the raw ones, no signal lags another, and
//! a nonlinear term (the Coulomb friction's arctangent near a zero speed) is filtered
//! as the torque is, not taken of a filtered speed.

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use thiserror::Error;

use super::smooth::Smoother;
use super::{Record, TorqueSource};
use crate::model::{Model, Params};
use crate::scenario::Key;

/// The parameters the dynamics are linear in, as the scenario names them, in the
/// order of the regressor's columns.
pub const IDENTIFIABLE: [Key; 10] = [
    Key::PlantTheta1,
    Key::PlantTheta2,
    Key::PlantTheta3,
    Key::PlantTheta4,
    Key::PlantTheta5,
    Key::PlantRotorInertia,
    Key::FrictionShoulder,
    Key::FrictionElbow,
    Key::FrictionCoulombShoulder,
    Key::FrictionCoulombElbow,
];

/// How to identify.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentifyOptions {
    /// The parameters to estimate (the others keep the base plant's values).
    pub keys: Vec<Key>,
    /// The zero-phase filter every column and the torques go through.
    pub smoother: Smoother,
    /// The torque the robot applied.
    pub torque: TorqueSource,
    /// The largest condition number of the regressor (columns scaled to unit length)
    /// at which every parameter counts as excited.
    pub condition_limit: f64,
    /// Where the speeds come from.
    pub speeds: Speeds,
}

/// Where the identification takes the speeds from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Speeds {
    /// The measured speeds.
    #[default]
    Measured,
    /// The filtered derivative of the measured angles, where the angles are finer
    /// than the speeds (the DFKI robot's speeds come in steps of 0.15 rad/s, its
    /// angles of 0.0002 rad); differentiated twice, the noise grows, so this wants a
    /// wider window.
    Angles,
}

impl Speeds {
    /// The words the command line takes.
    pub const NAMES: [&'static str; 2] = ["measured", "angles"];

    /// The source named `word` (see [`Self::NAMES`]).
    pub fn from_name(word: &str) -> Option<Self> {
        match word {
            "angles" => Some(Self::Angles),
            "measured" => Some(Self::Measured),
            _ => None,
        }
    }
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        Self {
            keys: IDENTIFIABLE.to_vec(),
            smoother: Smoother::Quadratic { half_width: 0.003 },
            torque: TorqueSource::Measured,
            condition_limit: 1e3,
            speeds: Speeds::Measured,
        }
    }
}

/// One estimated parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Its key.
    pub key: Key,
    /// The estimate.
    pub value: f64,
    /// Its standard error (heteroscedasticity and autocorrelation consistent).
    pub std_error: f64,
    /// The base plant's value.
    pub base: f64,
}

/// What an identification found.
#[derive(Debug, Clone, PartialEq)]
pub struct Identified {
    /// The estimates, in the order of the keys.
    pub estimates: Vec<Estimate>,
    /// The identified plant: the base with the estimates.
    pub model: Model,
    /// The RMS residual torque of the shoulder's and the elbow's rows, N m.
    pub residual: [f64; 2],
    /// The RMS measured shoulder torque, N m (the scale of the residual).
    pub torque_rms: f64,
    /// The condition number of the scaled regressor.
    pub condition: f64,
    /// The samples used.
    pub samples: usize,
}

/// Why an identification cannot be made.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum IdentifyError {
    /// A key the dynamics are not linear in.
    #[error(
        "{name} is not a parameter the dynamics are linear in; identify estimates {}",
        IDENTIFIABLE.map(Key::name).join(", ")
    )]
    Key {
        /// The key.
        name: String,
    },
    /// No keys.
    #[error("no parameter to estimate: give at least one of {}", IDENTIFIABLE.map(Key::name).join(", "))]
    NoKeys,
    /// Too few samples.
    #[error("{samples} samples lie inside the filter's window, fewer than the {needed} needed")]
    Short {
        /// The samples.
        samples: usize,
        /// The fewest.
        needed: usize,
    },
    /// A parameter the records do not excite.
    #[error(
        "the records do not excite {key}: the regressor's condition number is {condition:.3e} (limit {limit:.0e}); leave {key} out of --keys (it keeps the scenario's value) or give a record that moves it"
    )]
    NotExcited {
        /// The parameter.
        key: &'static str,
        /// The condition number with it.
        condition: f64,
        /// The limit.
        limit: f64,
    },
    /// The estimates make no plant.
    #[error("the estimated parameters make no valid plant ({0}); the records may not fit this model")]
    Invalid(String),
}

/// The raw signals the columns are made of, at one sample (see [`columns`]).
fn signals(w: &super::RecordSample, g: f64, k: f64) -> [f64; 12] {
    let x = w.state;
    let (s2, c2) = x.q2.sin_cos();
    [
        x.dq1,
        x.dq2,
        c2 * x.dq1,
        c2 * x.dq2,
        s2 * x.dq1 * x.dq2,
        s2 * x.dq2 * x.dq2,
        -s2 * x.dq2 * (2.0 * x.dq1 + x.dq2),
        s2 * x.dq1 * x.dq1,
        g * x.q1.cos(),
        g * (x.q1 + x.q2).cos(),
        (k * x.dq1).atan(),
        (k * x.dq2).atan(),
    ]
}

/// The columns of the shoulder's and the elbow's rows at one filtered sample. Each is
/// the filtered signal it is made of: an acceleration as the slope of its speed, and
/// `cos q2 ddq` as `d/dt (cos q2 dq) + sin q2 dq2 dq` (so that every column is one
/// linear filter of the raw signals, the same filter as the torque's).
fn columns(f: &super::smooth::Filtered<12>, gr: f64) -> [[f64; 10]; 2] {
    let (v, d) = (&f.value, &f.slope);
    let [a1, a2] = [d[0], d[1]];
    let c2a1 = d[2] + v[4];
    let c2a2 = d[3] + v[5];
    [
        [
            a1,
            a1 + a2,
            2.0 * c2a1 + c2a2 + v[6],
            v[8],
            v[9],
            (gr * gr + 1.0) * a1 - gr * a2,
            v[0],
            0.0,
            v[10],
            0.0,
        ],
        [
            0.0,
            a1 + a2,
            c2a1 + v[7],
            0.0,
            v[9],
            gr * gr * a2 - gr * a1,
            0.0,
            v[1],
            0.0,
            v[11],
        ],
    ]
}

/// `record` with each speed replaced by the filtered derivative of its angle, taken
/// at the filter's output nearest after each sample (the samples the filter leaves
/// out at the ends are left out).
fn with_speeds_of_angles(record: &Record, smoother: Smoother) -> Record {
    let slopes = smoother.apply(record, TorqueSource::Measured, |w| [w.state.q1, w.state.q2]);
    let mut samples: Vec<super::RecordSample> = Vec::with_capacity(slopes.len());
    let mut next = slopes.iter().peekable();
    for s in &record.samples {
        while next.next_if(|f| f.t < s.t).is_some() {}
        if let Some(f) = next.peek() {
            let mut s = *s;
            s.state.dq1 = f.slope[0];
            s.state.dq2 = f.slope[1];
            samples.push(s);
        }
    }
    // Before the filter's first output the sample has no speed of its own.
    let start = slopes.first().map_or(f64::INFINITY, |f| f.t);
    let end = slopes.last().map_or(f64::NEG_INFINITY, |f| f.t);
    samples.retain(|s| s.t >= start - 1e-9 && s.t <= end);
    Record {
        origin: record.origin.clone(),
        format: record.format,
        samples,
    }
}

/// `model`'s value of each identifiable parameter, in the order of [`IDENTIFIABLE`].
pub fn identifiable_values(model: &Model) -> [f64; 10] {
    let t = model.params.theta;
    [
        t[0],
        t[1],
        t[2],
        t[3],
        t[4],
        model.rotor.inertia,
        model.friction[0],
        model.friction[1],
        model.coulomb[0],
        model.coulomb[1],
    ]
}

/// Estimates `options.keys` of the plant from `records`; `base` gives g, the gear
/// ratio, the Coulomb steepness and every parameter not estimated.
pub fn identify(records: &[Record], base: &Model, options: &IdentifyOptions) -> Result<Identified, IdentifyError> {
    if options.keys.is_empty() {
        return Err(IdentifyError::NoKeys);
    }
    let mut free = Vec::new();
    for key in &options.keys {
        match IDENTIFIABLE.iter().position(|k| k == key) {
            Some(i) if !free.contains(&i) => free.push(i),
            Some(_) => {}
            None => {
                return Err(IdentifyError::Key {
                    name: key.name().to_string(),
                });
            }
        }
    }
    let p = free.len();
    let fixed = identifiable_values(base);
    let (g, gr, k) = (base.params.g, base.rotor.gear_ratio, base.coulomb_steepness);
    // Rows: two per sample, the records one after another; `segments` marks where
    // each record's samples begin, for the residuals' autocorrelation.
    let mut a: Vec<[f64; 10]> = Vec::new();
    let mut y: Vec<f64> = Vec::new();
    let mut segments = vec![0usize];
    let mut tau_sq = 0.0;
    let mut lag = 1usize;
    for r in records {
        let derived;
        let r = match options.speeds {
            Speeds::Measured => r,
            Speeds::Angles => {
                derived = with_speeds_of_angles(r, options.smoother);
                &derived
            }
        };
        let filtered = options.smoother.apply(r, options.torque, |w| signals(w, g, k));
        for s in &filtered {
            let rows = columns(s, gr);
            for (j, row) in rows.iter().enumerate() {
                let rhs = if j == 0 { s.tau } else { s.tau_elbow };
                // The parameters not estimated go to the right-hand side.
                let known: f64 = (0..10).filter(|i| !free.contains(i)).map(|i| row[i] * fixed[i]).sum();
                a.push(*row);
                y.push(rhs - known);
            }
            tau_sq += s.tau * s.tau;
        }
        segments.push(a.len() / 2);
        // The filter correlates the residuals over its window: the lags the standard
        // errors take in (Newey and West's weights) span twice its samples.
        lag = lag.max((2.0 * options.smoother.correlation_span() * r.rate()).ceil() as usize);
    }
    let n = a.len() / 2;
    if n < 4 * p.max(1) {
        return Err(IdentifyError::Short {
            samples: n,
            needed: 4 * p,
        });
    }
    let m = a.len();
    let mut design = DMatrix::<f64>::zeros(m, p);
    for (r, row) in a.iter().enumerate() {
        for (c, &i) in free.iter().enumerate() {
            design[(r, c)] = row[i];
        }
    }
    // Columns scaled to unit length: the condition number then speaks of excitation,
    // not of units.
    let scale: Vec<f64> = (0..p)
        .map(|c| design.column(c).norm())
        .map(|s| if s > 0.0 { s } else { 1.0 })
        .collect();
    for (c, s) in scale.iter().enumerate() {
        design.column_mut(c).scale_mut(1.0 / s);
    }
    let normal = design.transpose() * &design;
    let eigen = SymmetricEigen::new(normal.clone());
    let (mut lo, mut hi) = (0, 0);
    for i in 0..p {
        if eigen.eigenvalues[i] < eigen.eigenvalues[lo] {
            lo = i;
        }
        if eigen.eigenvalues[i] > eigen.eigenvalues[hi] {
            hi = i;
        }
    }
    let condition = (eigen.eigenvalues[hi] / eigen.eigenvalues[lo].max(0.0)).sqrt();
    if condition.is_nan() || condition > options.condition_limit {
        // The parameter the weakest direction is most made of.
        let v = eigen.eigenvectors.column(lo);
        let worst = (0..p).max_by(|&i, &j| v[i].abs().total_cmp(&v[j].abs())).unwrap_or(0);
        return Err(IdentifyError::NotExcited {
            key: IDENTIFIABLE[free[worst]].name(),
            condition,
            limit: options.condition_limit,
        });
    }
    let inverse = {
        let mut d = DMatrix::<f64>::zeros(p, p);
        for i in 0..p {
            d[(i, i)] = 1.0 / eigen.eigenvalues[i];
        }
        &eigen.eigenvectors * d * eigen.eigenvectors.transpose()
    };
    let yv = DVector::from_vec(y);
    let beta = &inverse * (design.transpose() * &yv);
    let residual = &yv - &design * &beta;
    // Heteroscedasticity and autocorrelation consistent covariance (Newey and West):
    // the scores of a sample are both its rows' columns times their residuals.
    let score = |t: usize| -> DVector<f64> {
        let mut s = DVector::zeros(p);
        for r in [2 * t, 2 * t + 1] {
            s += design.row(r).transpose() * residual[r];
        }
        s
    };
    let scores: Vec<DVector<f64>> = (0..n).map(score).collect();
    let mut meat = DMatrix::<f64>::zeros(p, p);
    for w in segments.windows(2) {
        let (from, to) = (w[0], w[1]);
        for t in from..to {
            meat += &scores[t] * scores[t].transpose();
            for l in 1..=lag.min(to - t - 1) {
                let weight = 1.0 - l as f64 / (lag + 1) as f64;
                let cross = &scores[t] * scores[t + l].transpose();
                meat += (&cross + cross.transpose()) * weight;
            }
        }
    }
    let covariance = &inverse * meat * &inverse;
    let mut estimate = fixed;
    let mut estimates = Vec::with_capacity(p);
    for (c, &i) in free.iter().enumerate() {
        estimate[i] = beta[c] / scale[c];
        estimates.push(Estimate {
            key: IDENTIFIABLE[i],
            value: estimate[i],
            std_error: covariance[(c, c)].max(0.0).sqrt() / scale[c],
            base: fixed[i],
        });
    }
    let mut model = *base;
    model.params = Params::new([estimate[0], estimate[1], estimate[2], estimate[3], estimate[4]], g)
        .map_err(|e| IdentifyError::Invalid(e.to_string()))?;
    model.rotor.inertia = estimate[5];
    model.friction = [estimate[6], estimate[7]];
    model.coulomb = [estimate[8], estimate[9]];
    let rms = |j: usize| (residual.iter().skip(j).step_by(2).map(|e| e * e).sum::<f64>() / n as f64).sqrt();
    // The residual was of the scaled problem's right-hand side: the same torques.
    Ok(Identified {
        estimates,
        model,
        residual: [rms(0), rms(1)],
        torque_rms: (tau_sq / n as f64).sqrt(),
        condition,
        samples: n,
    })
}

/// `base` with its simulated plant replaced by `model`: `[plant]` in theta form (the
/// drawing lengths kept, the rotor, no scale) and `[friction]`; the controller's model
/// `[params]` and everything else stay. [`crate::scenario::Scenario::model`] of the
/// result is `model`.
pub fn scenario_with_plant(base: &crate::scenario::Scenario, model: &Model) -> crate::scenario::Scenario {
    use crate::scenario::{FrictionSection, PlantSection};
    let mut s = base.clone();
    let [t1, t2, t3, t4, t5] = model.params.theta;
    s.plant = PlantSection {
        theta1: Some(t1),
        theta2: Some(t2),
        theta3: Some(t3),
        theta4: Some(t4),
        theta5: Some(t5),
        g: Some(model.params.g),
        l1: Some(model.lengths[0]),
        l2: Some(model.lengths[1]),
        rotor_inertia: model.rotor.inertia,
        gear_ratio: model.rotor.gear_ratio,
        seed: base.plant.seed,
        ..PlantSection::default()
    };
    s.friction = FrictionSection {
        shoulder: model.friction[0],
        elbow: model.friction[1],
        coulomb_shoulder: model.coulomb[0],
        coulomb_elbow: model.coulomb[1],
        coulomb_steepness: model.coulomb_steepness,
    };
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    #[test]
    fn the_written_plant_reads_back_as_the_identified_one() {
        let base = Scenario::preset("dfki-pendubot-friction").unwrap();
        let mut model = base.model().unwrap();
        model.params.theta[0] *= 1.01;
        model.rotor.inertia = 1.5e-4;
        model.friction = [0.003, 0.002];
        model.coulomb = [0.08, 0.07];
        let written = scenario_with_plant(&base, &model);
        let text = written.to_toml().unwrap();
        let back = Scenario::from_toml(&text, "plant.toml").unwrap();
        assert_eq!(back.model().unwrap(), model);
        // The controller's model is the base's still.
        assert_eq!(back.control_model().unwrap(), base.control_model().unwrap());
    }
}
