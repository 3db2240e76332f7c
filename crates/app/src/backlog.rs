//! What the worker keeps for a consumer that has stopped reading (a minimized
//! window): the newest samples raw, the older ones folded into per-block extremes,
//! so that the backlog stays bounded and no extreme of any trace is lost.

use pendubot_core::control::Mode;
use pendubot_core::sim::Sample;

/// The extremes of every plotted quantity over some steps, as the traces keep them
/// (`f32`, see `sim::Trace`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Extremes {
    pub(crate) energy_error: [f32; 2],
    pub(crate) lyapunov: [f32; 2],
    pub(crate) tau: [f32; 2],
    pub(crate) q1: [f32; 2],
    pub(crate) q2: [f32; 2],
    pub(crate) dq1: [f32; 2],
    pub(crate) dq2: [f32; 2],
}

impl Extremes {
    pub(crate) fn of(s: &Sample) -> Extremes {
        let one = |v: f64| [v as f32, v as f32];
        Extremes {
            energy_error: one(s.energy_error),
            lyapunov: one(s.lyapunov),
            tau: one(s.tau),
            q1: one(s.state.q1),
            q2: one(s.state.q2),
            dq1: one(s.state.dq1),
            dq2: one(s.state.dq2),
        }
    }

    fn merge(&mut self, o: &Extremes) {
        let m = |a: &mut [f32; 2], b: [f32; 2]| {
            a[0] = a[0].min(b[0]);
            a[1] = a[1].max(b[1]);
        };
        m(&mut self.energy_error, o.energy_error);
        m(&mut self.lyapunov, o.lyapunov);
        m(&mut self.tau, o.tau);
        m(&mut self.q1, o.q1);
        m(&mut self.q2, o.q2);
        m(&mut self.dq1, o.dq1);
        m(&mut self.dq2, o.dq2);
    }
}

/// Steps the consumer did not read in time, kept only as extremes over blocks of
/// steps: a held batch stays bounded however long the UI stays away (minimized),
/// and no extreme of any trace is lost.
#[derive(Debug, Clone, PartialEq)]
pub struct Gap {
    /// Time of the first step summarised.
    pub(crate) t0: f64,
    /// Steps per block (a power of two); only the last block may hold fewer.
    pub(crate) stride: u64,
    /// Each block's extremes and its number of steps, oldest first.
    pub(crate) blocks: Vec<(Extremes, u64)>,
    /// The supervisor's mode at the first step, then at each step where it changed:
    /// (time, mode), oldest first, so that the switches shown are at the run's own
    /// times (at most the newest [`GAP_BLOCKS`] changes).
    pub(crate) modes: Vec<(f64, Mode)>,
}

/// Blocks a [`Gap`] holds at most; past that, pairs merge and the stride doubles.
pub(crate) const GAP_BLOCKS: usize = 4096;
/// Raw samples a held batch keeps at the least (about 33 s at 1 kHz, for the phase
/// plot and the trail); it holds up to twice this before folding into its gap.
pub const HELD_RAW: usize = 1 << 15;

impl Gap {
    pub(crate) fn new(t0: f64) -> Gap {
        Gap {
            t0,
            stride: 1,
            blocks: Vec::new(),
            modes: Vec::new(),
        }
    }

    /// The steps it stands for.
    pub fn steps(&self) -> u64 {
        self.blocks.iter().map(|b| b.1).sum()
    }

    pub(crate) fn push(&mut self, s: &Sample) {
        if self.modes.last().is_none_or(|&(_, m)| m != s.mode) {
            self.modes.push((s.t, s.mode));
            if self.modes.len() > GAP_BLOCKS {
                self.modes.drain(..GAP_BLOCKS / 2);
            }
        }
        let e = Extremes::of(s);
        match self.blocks.last_mut() {
            Some((x, n)) if *n < self.stride => {
                x.merge(&e);
                *n += 1;
            }
            _ => self.blocks.push((e, 1)),
        }
        if self.blocks.len() > GAP_BLOCKS {
            let merged = self
                .blocks
                .chunks(2)
                .map(|pair| {
                    let (mut x, mut n) = pair[0];
                    if let Some((y, m)) = pair.get(1) {
                        x.merge(y);
                        n += m;
                    }
                    (x, n)
                })
                .collect();
            self.blocks = merged;
            self.stride *= 2;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pendubot_core::control::Mode;
    use pendubot_core::model::State;

    fn sample(i: u64) -> Sample {
        let v = (i as f64 * 0.001).sin() + if i == 77_777 { 9.0 } else { 0.0 };
        Sample {
            t: i as f64 * 1e-3,
            state: State {
                q1: v,
                dq1: 0.0,
                q2: -v,
                dq2: 0.0,
            },
            tau: v,
            energy_error: v,
            lyapunov: v,
            mode: Mode::Swing,
            measured: None,
            tau_desired: v,
            disturbance: [0.0; 2],
        }
    }

    #[test]
    fn a_gap_stays_bounded_and_keeps_every_extreme() {
        let mut gap = Gap::new(0.0);
        let n = 1_000_003u64;
        for i in 0..n {
            gap.push(&sample(i));
            assert!(gap.blocks.len() <= GAP_BLOCKS);
        }
        assert_eq!(gap.steps(), n, "every step counted");
        assert!(gap.stride.is_power_of_two() && gap.stride >= n / GAP_BLOCKS as u64);
        // All blocks but the last are full.
        let (last, full) = gap.blocks.split_last().expect("blocks");
        assert!(full.iter().all(|b| b.1 == gap.stride) && last.1 <= gap.stride);
        let hi = gap.blocks.iter().map(|b| b.0.q1[1]).fold(f32::MIN, f32::max);
        let lo = gap.blocks.iter().map(|b| b.0.q2[0]).fold(f32::MAX, f32::min);
        let spike = sample(77_777).state.q1 as f32;
        assert_eq!((hi, lo), (spike, -spike), "the spike is in its block, both signs");
    }
}
