//! A reference trajectory read from a CSV file in the DFKI double pendulum platform's
//! layout, and its interpolation between samples.
//!
//! The file's columns are `time,pos1,pos2,vel1,vel2,tau1,tau2`, optionally followed by
//! the feedback gains `K11..K14,K21..K24,k1,k2`; its angles are the platform's, `pos1`
//! from hanging straight down (`q1 = pos1 - pi/2` here, [`from_platform`]), `pos2` as
//! our `q2`, and its state order `(pos1, pos2, vel1, vel2)`.

use std::f64::consts::FRAC_PI_2;

use nalgebra::DMatrix;
use thiserror::Error;

use crate::model::State;

/// The columns a trajectory file starts with, in this order.
pub const COLUMNS: [&str; 7] = ["time", "pos1", "pos2", "vel1", "vel2", "tau1", "tau2"];
/// The optional gain columns after them.
pub const GAIN_COLUMNS: [&str; 10] = ["K11", "K12", "K13", "K14", "K21", "K22", "K23", "K24", "k1", "k2"];

/// What is wrong with a trajectory file, with its row (the file's line, the header
/// being row 1).
#[derive(Debug, Clone, PartialEq, Error)]
#[error("row {row}: {what}")]
pub struct TrajectoryError {
    /// The row (line of the file, from 1).
    pub row: usize,
    /// What is wrong and how to fix it.
    pub what: String,
}

fn at(row: usize, what: impl Into<String>) -> TrajectoryError {
    TrajectoryError { row, what: what.into() }
}

/// The state of the platform's `(pos1, pos2, vel1, vel2)`, `pos1` from hanging, in ours
/// (`q1` from the horizontal): `q1 = pos1 - pi/2`, the rest as they are.
pub fn from_platform(pos1: f64, pos2: f64, vel1: f64, vel2: f64) -> State {
    State::new(pos1 - FRAC_PI_2, vel1, pos2, vel2)
}

/// A gain row on the platform's state `(pos1, pos2, vel1, vel2)` in our order
/// `(q1, dq1, q2, dq2)` (an angle's error is the same in both coordinates).
pub fn gain_from_platform(k: [f64; 4]) -> [f64; 4] {
    [k[0], k[2], k[1], k[3]]
}

/// The file's own feedback at one sample: `tau1 = tau_ref - K e + k`, `K` the file's
/// `K11..K14` negated (the platform applies them as `tau_ref + K_file e`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FileGain {
    /// `K` on `e = x - x_ref` in our order `(q1, dq1, q2, dq2)`.
    pub k: [f64; 4],
    /// The feedforward offset `k`.
    pub offset: f64,
}

/// A pendubot trajectory: samples of time, state (ours) and shoulder torque, with the
/// file's gains where it has them.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Sample times, s: from 0, strictly increasing.
    pub t: Vec<f64>,
    /// The reference states, in our coordinates.
    pub x: Vec<State>,
    /// The reference shoulder torques, N m.
    pub tau: Vec<f64>,
    /// The file's gains at each sample, where it has the gain columns.
    pub gains: Option<Vec<FileGain>>,
}

impl Trajectory {
    /// Reads a trajectory from the text of a CSV file in the platform's layout. A
    /// malformed row, fewer than two samples, a time that does not start at 0 or does
    /// not increase, or a torque on the elbow (another robot's layout: the pendubot's
    /// elbow has no motor) is an error naming the row.
    pub fn from_csv(text: &str) -> Result<Trajectory, TrajectoryError> {
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim()));
        let (header_row, header) = lines.by_ref().find(|(_, l)| !l.is_empty()).ok_or_else(|| {
            at(
                1,
                "the file is empty; it needs the header time,pos1,pos2,vel1,vel2,tau1,tau2",
            )
        })?;
        let names: Vec<&str> = header.split(',').map(str::trim).collect();
        let with_gains = names.len() == COLUMNS.len() + GAIN_COLUMNS.len();
        let expected: Vec<&str> = COLUMNS
            .iter()
            .chain(GAIN_COLUMNS.iter().take(if with_gains { 10 } else { 0 }))
            .copied()
            .collect();
        if names != expected {
            return Err(at(
                header_row,
                format!(
                    "the header is '{}'; expected 'time,pos1,pos2,vel1,vel2,tau1,tau2', optionally followed by ',K11,K12,K13,K14,K21,K22,K23,K24,k1,k2'",
                    names.join(",")
                ),
            ));
        }
        let mut traj = Trajectory {
            t: Vec::new(),
            x: Vec::new(),
            tau: Vec::new(),
            gains: with_gains.then(Vec::new),
        };
        let mut last_row = header_row;
        for (row, line) in lines {
            if line.is_empty() {
                continue;
            }
            last_row = row;
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if fields.len() != expected.len() {
                return Err(at(
                    row,
                    format!("{} fields, but the header has {}", fields.len(), expected.len()),
                ));
            }
            let mut v = [0.0; 17];
            for (i, (field, name)) in fields.iter().zip(&expected).enumerate() {
                let value: f64 = field
                    .parse()
                    .map_err(|_| at(row, format!("{name} = '{field}' is not a number")))?;
                if !value.is_finite() {
                    return Err(at(row, format!("{name} = {field} is not a finite number")));
                }
                v[i] = value;
            }
            let t = v[0];
            match traj.t.last() {
                None if t != 0.0 => {
                    return Err(at(
                        row,
                        format!("the first time is {t} s; a trajectory starts at time 0"),
                    ));
                }
                Some(&prev) if t <= prev => {
                    return Err(at(
                        row,
                        format!("time {t} s does not come after the previous row's {prev} s; times must increase"),
                    ));
                }
                _ => {}
            }
            let elbow = if with_gains {
                [v[6], v[11], v[12], v[13], v[14], v[16]]
            } else {
                [v[6], 0.0, 0.0, 0.0, 0.0, 0.0]
            };
            if elbow.iter().any(|e| *e != 0.0) {
                return Err(at(
                    row,
                    "a torque or gain on the elbow (tau2, K21..K24, k2 not 0): this trajectory is for a robot with a motor at the elbow (an acrobot or a double pendulum), and the pendubot's elbow is passive",
                ));
            }
            traj.t.push(t);
            traj.x.push(from_platform(v[1], v[2], v[3], v[4]));
            traj.tau.push(v[5]);
            if let Some(g) = &mut traj.gains {
                // The platform applies them as tau_ref + K (x - x_ref) (its trajectory
                // controller): in `tau_ref - K e` that is -K.
                g.push(FileGain {
                    k: gain_from_platform([v[7], v[8], v[9], v[10]]).map(|k| -k),
                    offset: v[15],
                });
            }
        }
        if traj.t.len() < 2 {
            return Err(at(
                last_row,
                format!("the file has {} sample(s); a trajectory needs at least 2", traj.t.len()),
            ));
        }
        Ok(traj)
    }

    /// The number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether it has no samples (never, for a trajectory read from a file).
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The last sample's time, s.
    pub fn end(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }
}

/// Samples of several channels over time, interpolated: by cubic polynomials fitted by
/// least squares to consecutive sections of the samples (the platform's
/// `InterpolateVector`/`InterpolateMatrix`: the samples split into `sections` runs as
/// even as can be, the first ones one sample longer, each cubic valid up to its last
/// sample's time), or with `sections = 0`, linearly between the samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Piecewise {
    /// The last time of each section (with linear interpolation, every sample's time).
    ends: Vec<f64>,
    /// The time each section's polynomial is written about.
    origins: Vec<f64>,
    /// Per section, per channel: `c0 + c1 s + c2 s^2 + c3 s^3` with `s = t - origin`
    /// (linear: the sample's value and the slope to the next).
    coeffs: Vec<Vec<[f64; 4]>>,
}

/// Why the samples cannot be interpolated.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PiecewiseError {
    /// Fewer than four samples for some section's cubic.
    #[error("{sections} cubic sections need at least {} samples (4 each); the trajectory has {samples}", 4 * .sections)]
    TooFewSamples {
        /// The sections asked for.
        sections: usize,
        /// The samples there are.
        samples: usize,
    },
    /// A section's least-squares problem has no solution.
    #[error("the cubic fit of section {0} failed")]
    Fit(usize),
}

impl Piecewise {
    /// Interpolates `channels[c][i]`, the value of channel `c` at time `t[i]`.
    pub fn new(t: &[f64], channels: &[Vec<f64>], sections: usize) -> Result<Piecewise, PiecewiseError> {
        let n = t.len();
        if sections == 0 {
            let mut coeffs = Vec::with_capacity(n);
            for i in 0..n {
                let next = (i + 1).min(n - 1);
                let h = t[next] - t[i];
                coeffs.push(
                    channels
                        .iter()
                        .map(|c| {
                            let slope = if h > 0.0 { (c[next] - c[i]) / h } else { 0.0 };
                            [c[i], slope, 0.0, 0.0]
                        })
                        .collect(),
                );
            }
            // Sample i's line holds from its time to the next's: each is valid up to
            // the following sample.
            let ends = (0..n).map(|i| t[(i + 1).min(n - 1)]).collect();
            return Ok(Piecewise {
                ends,
                origins: t.to_vec(),
                coeffs,
            });
        }
        if n < 4 * sections {
            return Err(PiecewiseError::TooFewSamples { sections, samples: n });
        }
        let (base, longer) = (n / sections, n % sections);
        let mut start = 0;
        let mut out = Piecewise {
            ends: Vec::with_capacity(sections),
            origins: Vec::with_capacity(sections),
            coeffs: Vec::with_capacity(sections),
        };
        for s in 0..sections {
            let len = base + usize::from(s < longer);
            let range = start..start + len;
            let origin = t[start];
            let v = DMatrix::from_fn(len, 4, |i, j| (t[start + i] - origin).powi(j as i32));
            let y = DMatrix::from_fn(len, channels.len(), |i, c| channels[c][start + i]);
            let c = v
                .svd(true, true)
                .solve(&y, 1e-300)
                .map_err(|_| PiecewiseError::Fit(s))?;
            out.coeffs.push(
                (0..channels.len())
                    .map(|ch| [c[(0, ch)], c[(1, ch)], c[(2, ch)], c[(3, ch)]])
                    .collect(),
            );
            out.origins.push(origin);
            out.ends.push(t[range.end - 1]);
            start = range.end;
        }
        Ok(out)
    }

    /// Every channel's value at time `t`: the first section that lasts until `t` (the
    /// last one beyond its end).
    pub fn at(&self, t: f64, out: &mut [f64]) {
        let i = self.ends.partition_point(|e| *e < t).min(self.ends.len() - 1);
        let s = t - self.origins[i];
        for (o, c) in out.iter_mut().zip(&self.coeffs[i]) {
            *o = c[3].mul_add(s, c[2]).mul_add(s, c[1]).mul_add(s, c[0]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str = "time,pos1,pos2,vel1,vel2,tau1,tau2\n";

    #[test]
    fn the_platform_hanging_state_is_ours_and_its_gains_are_reordered() {
        assert_eq!(from_platform(0.0, 0.0, 0.0, 0.0), State::HANGING);
        let top = from_platform(std::f64::consts::PI, 0.0, 0.0, 0.0);
        assert!(top.error_from_top().iter().all(|e| e.abs() < 1e-15));
        assert_eq!(
            from_platform(1.0, 2.0, 3.0, 4.0),
            State::new(1.0 - FRAC_PI_2, 3.0, 2.0, 4.0)
        );
        assert_eq!(gain_from_platform([1.0, 2.0, 3.0, 4.0]), [1.0, 3.0, 2.0, 4.0]);
    }

    #[test]
    fn a_file_with_gains_is_read_in_our_coordinates() {
        let text = "time,pos1,pos2,vel1,vel2,tau1,tau2,K11,K12,K13,K14,K21,K22,K23,K24,k1,k2\n\
                    0, 0, 0, 0, 0, 1.5, 0, 1, 2, 3, 4, 0, 0, 0, 0, 0.5, 0\n\
                    0.01, 0.1, 0.2, 0.3, 0.4, 1.0, 0, 1, 2, 3, 4, 0, 0, 0, 0, 0, 0\n";
        let t = Trajectory::from_csv(text).expect("valid");
        assert_eq!(t.t, vec![0.0, 0.01]);
        assert_eq!(t.x[1], State::new(0.1 - FRAC_PI_2, 0.3, 0.2, 0.4));
        assert_eq!(t.tau, vec![1.5, 1.0]);
        let g = t.gains.expect("gains");
        assert_eq!(g[0].k, [-1.0, -3.0, -2.0, -4.0]);
        assert_eq!(g[0].offset, 0.5);
    }

    #[test]
    fn bad_files_name_the_row_and_what_is_wrong() {
        let cases = [
            (
                "",
                1,
                "the file is empty; it needs the header time,pos1,pos2,vel1,vel2,tau1,tau2",
            ),
            (
                "time,pos1,vel1\n0,0,0\n",
                1,
                "the header is 'time,pos1,vel1'; expected 'time,pos1,pos2,vel1,vel2,tau1,tau2', optionally followed by ',K11,K12,K13,K14,K21,K22,K23,K24,k1,k2'",
            ),
            ("0,0,0,0,0,0,0\n0.1,0,0,0,0,x,0\n", 3, "tau1 = 'x' is not a number"),
            ("0,0,0,0,0,0\n", 2, "6 fields, but the header has 7"),
            (
                "0,0,0,0,0,0,0\n",
                2,
                "the file has 1 sample(s); a trajectory needs at least 2",
            ),
            (
                "0.5,0,0,0,0,0,0\n1,0,0,0,0,0,0\n",
                2,
                "the first time is 0.5 s; a trajectory starts at time 0",
            ),
            (
                "0,0,0,0,0,0,0\n0.2,0,0,0,0,0,0\n0.1,0,0,0,0,0,0\n",
                4,
                "time 0.1 s does not come after the previous row's 0.2 s; times must increase",
            ),
            (
                "0,0,0,0,0,0,0\n0.1,0,0,0,0,inf,0\n",
                3,
                "tau1 = inf is not a finite number",
            ),
        ];
        for (body, row, what) in cases {
            let text = if body.is_empty() {
                String::new()
            } else if body.starts_with("time") {
                body.to_string()
            } else {
                format!("{HEADER}{body}")
            };
            let err = Trajectory::from_csv(&text).expect_err(body);
            assert_eq!(err, at(row, what), "{body}");
        }
        let acrobot = format!("{HEADER}0,0,0,0,0,0,0.3\n0.1,0,0,0,0,0,0\n");
        let err = Trajectory::from_csv(&acrobot).expect_err("elbow torque");
        assert_eq!(err.row, 2);
        assert!(
            err.what
                .starts_with("a torque or gain on the elbow (tau2, K21..K24, k2 not 0)")
        );
    }

    #[test]
    fn a_cubic_is_fitted_exactly_and_sections_split_as_the_platform_splits_them() {
        let t: Vec<f64> = (0..43).map(|i| f64::from(i) * 0.01).collect();
        let cubic = |t: f64| 1.0 - 2.0 * t + 0.5 * t * t + 3.0 * t * t * t;
        let p = Piecewise::new(&t, &[t.iter().map(|t| cubic(*t)).collect()], 4).expect("fit");
        // 43 = 4 * 10 + 3: three sections of 11 samples, then one of 10.
        assert_eq!(p.ends.len(), 4);
        assert!((p.ends[0] - 0.10).abs() < 1e-12 && (p.ends[2] - 0.32).abs() < 1e-12);
        let mut v = [0.0];
        for x in [0.0, 0.037, 0.105, 0.2, 0.42, 0.5] {
            p.at(x, &mut v);
            assert!((v[0] - cubic(x)).abs() < 1e-9, "{x}: {} vs {}", v[0], cubic(x));
        }
        assert!(matches!(
            Piecewise::new(&t, std::slice::from_ref(&t), 11),
            Err(PiecewiseError::TooFewSamples {
                sections: 11,
                samples: 43
            })
        ));
        let lin = Piecewise::new(&t, &[t.iter().map(|t| 2.0 * t).collect()], 0).expect("linear");
        lin.at(0.015, &mut v);
        assert!((v[0] - 0.03).abs() < 1e-12);
    }
}
