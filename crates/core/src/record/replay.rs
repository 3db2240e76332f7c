//! Replay: from a record's measured states, our plant under the recorded torque, held
//! from each sample to the next, against what the robot did.

use thiserror::Error;

use super::{Record, TorqueSource};
use crate::control::Controller;
use crate::model::{Model, State, Terms, wrap_angle};
use crate::sim::{SimConfig, Simulation};

/// The recorded torque, held: the replay sets it at each sample.
struct Held(f64);

impl Controller for Held {
    fn torque(&self, _t: f64, _x: &State, _terms: &Terms) -> f64 {
        self.0
    }
}

/// How to replay.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayOptions {
    /// The longest horizon, s: each replay runs this long.
    pub horizon: f64,
    /// The horizons the errors are taken at, s (each at most `horizon`).
    pub horizons: Vec<f64>,
    /// Replay from every this-many-th sample.
    pub every: usize,
    /// The torque that drives the plant.
    pub torque: TorqueSource,
    /// The longest integration step, s: each interval between samples is cut into
    /// equal steps no longer than this.
    pub max_dt: f64,
    /// The angle error (rad) whose crossing [`ReplayReport::angle_horizon`] reports.
    pub angle_threshold: f64,
    /// Threads to share the replays (1: this one).
    pub threads: usize,
}

impl ReplayOptions {
    /// Horizons 0.05 s apart up to `horizon`, from every sample, the measured torque,
    /// steps of at most 1 ms, the crossing of 0.1 rad.
    pub fn new(horizon: f64) -> Self {
        let n = (horizon / 0.05).round().max(1.0) as usize;
        Self {
            horizon,
            horizons: (1..=n).map(|k| (k as f64 * 0.05).min(horizon)).collect(),
            every: 1,
            torque: TorqueSource::Measured,
            max_dt: 1e-3,
            angle_threshold: 0.1,
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        }
    }
}

/// The errors of every replay at one horizon.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HorizonError {
    /// The horizon, s.
    pub horizon: f64,
    /// How many replays reached it.
    pub count: usize,
    /// Root mean square error of `(q1, dq1, q2, dq2)` (angles wrapped), rad and rad/s.
    pub rms: [f64; 4],
    /// The largest error of each.
    pub worst: [f64; 4],
}

/// One point of the whole-run overlay: the record and the replay restarted at its
/// measured state every horizon.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OverlayPoint {
    /// Time, s.
    pub t: f64,
    /// The measured state.
    pub measured: State,
    /// The replayed state.
    pub simulated: State,
}

/// What a replay found.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayReport {
    /// The errors at each horizon.
    pub horizons: Vec<HorizonError>,
    /// The whole run, measured and replayed (restarted every `horizon`).
    pub overlay: Vec<OverlayPoint>,
    /// Replays started.
    pub starts: usize,
    /// Replays that diverged before their horizon (counted up to where they went).
    pub diverged: usize,
    /// The horizon at which the RMS error of the worse angle first passes the
    /// threshold, interpolated between horizons (None: not within the horizon).
    pub angle_horizon: Option<f64>,
}

/// Why a replay cannot run.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ReplayError {
    /// The horizon or the step is not positive and finite.
    #[error("the horizon and the step must be positive seconds (horizon {horizon}, step {max_dt})")]
    Options {
        /// The horizon, s.
        horizon: f64,
        /// The step, s.
        max_dt: f64,
    },
    /// The record is shorter than the horizon.
    #[error("{origin} lasts {duration:.3} s, shorter than the horizon of {horizon} s; give a shorter --horizon")]
    Short {
        /// The record.
        origin: String,
        /// Its length, s.
        duration: f64,
        /// The horizon, s.
        horizon: f64,
    },
}

/// The error of a replayed state against a measured one, angles wrapped.
fn error(sim: &State, meas: &State) -> [f64; 4] {
    [
        wrap_angle(sim.q1 - meas.q1),
        sim.dq1 - meas.dq1,
        wrap_angle(sim.q2 - meas.q2),
        sim.dq2 - meas.dq2,
    ]
}

/// Replays `model` from sample `start` of `record` until `t_start + horizon`, calling
/// `at` with each later sample's index and the replayed state there; false when the
/// plant diverged first.
fn replay_from(
    model: &Model,
    record: &Record,
    start: usize,
    horizon: f64,
    options: &ReplayOptions,
    mut at: impl FnMut(usize, &State),
) -> bool {
    let s = &record.samples;
    let config = SimConfig {
        dt: options.max_dt,
        hold_steps: Some(1),
        torque_limit: None,
    };
    let mut sim = Simulation::new(*model, Held(0.0), config, s[start].state);
    let end = s[start].t + horizon;
    for k in start..s.len() - 1 {
        if s[k].t >= end - 1e-9 {
            break;
        }
        let h = s[k + 1].t - s[k].t;
        // The fewest equal steps no longer than max_dt (a hair of slack: a step that
        // is max_dt in decimal is not cut in two by its rounding).
        let n = ((h / options.max_dt) * (1.0 - 1e-9)).ceil().max(1.0);
        sim.set_dt(h / n);
        sim.controller.0 = options.torque.of(&s[k]);
        for _ in 0..n as u64 {
            if sim.step().is_err() {
                return false;
            }
        }
        at(k + 1, &sim.state());
    }
    true
}

/// Replays `model` against `record` (see [`ReplayOptions`]).
pub fn replay(model: &Model, record: &Record, options: &ReplayOptions) -> Result<ReplayReport, ReplayError> {
    let bad = |v: f64| !(v.is_finite() && v > 0.0);
    if bad(options.horizon) || bad(options.max_dt) {
        return Err(ReplayError::Options {
            horizon: options.horizon,
            max_dt: options.max_dt,
        });
    }
    let s = &record.samples;
    let t_end = s.last().map_or(0.0, |l| l.t);
    if record.duration() < options.horizon {
        return Err(ReplayError::Short {
            origin: record.origin.clone(),
            duration: record.duration(),
            horizon: options.horizon,
        });
    }
    let starts: Vec<usize> = (0..s.len())
        .step_by(options.every.max(1))
        .filter(|&i| s[i].t + options.horizon <= t_end + 1e-9)
        .collect();
    let nh = options.horizons.len();
    // Each start's errors at each horizon (None: not reached), reduced in start order
    // afterwards, so that the figures do not depend on the number of threads.
    let one = |i: usize| -> (Vec<Option<[f64; 4]>>, bool) {
        let mut errors = vec![None; nh];
        let mut next = 0;
        let t0 = s[i].t;
        let ok = replay_from(model, record, i, options.horizon, options, |k, x| {
            while next < nh && s[k].t - t0 >= options.horizons[next] - 1e-9 {
                errors[next] = Some(error(x, &s[k].state));
                next += 1;
            }
        });
        (errors, ok)
    };
    let threads = options.threads.clamp(1, starts.len().max(1));
    let chunk = starts.len().div_ceil(threads).max(1);
    let results: Vec<(Vec<Option<[f64; 4]>>, bool)> = if threads == 1 {
        starts.iter().map(|&i| one(i)).collect()
    } else {
        std::thread::scope(|scope| {
            let handles: Vec<_> = starts
                .chunks(chunk)
                .map(|part| scope.spawn(move || part.iter().map(|&i| one(i)).collect::<Vec<_>>()))
                .collect();
            handles
                .into_iter()
                .flat_map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
                .collect()
        })
    };
    let mut horizons: Vec<HorizonError> = options
        .horizons
        .iter()
        .map(|&horizon| HorizonError {
            horizon,
            count: 0,
            rms: [0.0; 4],
            worst: [0.0; 4],
        })
        .collect();
    let mut diverged = 0;
    for (errors, ok) in &results {
        diverged += usize::from(!ok);
        for (h, e) in horizons.iter_mut().zip(errors) {
            if let Some(e) = e {
                h.count += 1;
                for ((rms, worst), e) in h.rms.iter_mut().zip(&mut h.worst).zip(e) {
                    *rms += e * e;
                    *worst = worst.max(e.abs());
                }
            }
        }
    }
    for h in &mut horizons {
        let n = h.count.max(1) as f64;
        h.rms = h.rms.map(|sum| (sum / n).sqrt());
    }
    let angle = |h: &HorizonError| h.rms[0].max(h.rms[2]);
    let mut angle_horizon = None;
    let mut before = (0.0, 0.0);
    for h in &horizons {
        let a = angle(h);
        if a > options.angle_threshold {
            let (h0, a0) = before;
            angle_horizon = Some(h0 + (h.horizon - h0) * (options.angle_threshold - a0) / (a - a0));
            break;
        }
        before = (h.horizon, a);
    }
    // The overlay: restarted at the measured state every horizon.
    let mut overlay = vec![OverlayPoint {
        t: s[0].t,
        measured: s[0].state,
        simulated: s[0].state,
    }];
    let mut start = 0;
    while start + 1 < s.len() {
        let mut last = start;
        replay_from(model, record, start, options.horizon, options, |k, x| {
            overlay.push(OverlayPoint {
                t: s[k].t,
                measured: s[k].state,
                simulated: *x,
            });
            last = k;
        });
        // A replay that diverged at once restarts at the next sample.
        start = if last == start { start + 1 } else { last };
    }
    Ok(ReplayReport {
        horizons,
        overlay,
        starts: starts.len(),
        diverged,
        angle_horizon,
    })
}
