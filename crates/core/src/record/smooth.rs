//! The zero-phase derivative filter of the identification: a local quadratic fitted by
//! least squares to the samples within a centred time window (Savitzky and Golay's
//! filter, on the record's own irregular clock).
//!
//! Why this filter: the window is symmetric about each sample, so the filter has no
//! phase lag (a lag would shift the acceleration against the torque and bias every
//! inertia); it fits in time, so the platform's irregular steps need no resampling; the
//! fitted slope is the derivative, so smoothing and differentiating are one step; and
//! a quadratic keeps the acceleration's peaks that a moving average of the same width
//! flattens.

use super::{Record, TorqueSource};
use crate::model::State;

/// A record's samples smoothed: the states, the accelerations and the torque.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Smoothed {
    /// Time, s.
    pub t: f64,
    /// The smoothed angles, and the smoothed measured speeds.
    pub state: State,
    /// The accelerations: the slopes of the fitted speeds, rad/s^2.
    pub ddq: [f64; 2],
    /// The smoothed shoulder torque, N m.
    pub tau: f64,
}

/// `record` smoothed by a quadratic over `t - half_width ..= t + half_width` at every
/// sample whose window lies wholly inside the run (the first and last `half_width`
/// seconds are left out); `torque` picks the torque.
pub fn smooth(record: &Record, half_width: f64, torque: TorqueSource) -> Vec<Smoothed> {
    filter(record, half_width, torque, |w| {
        [w.state.q1, w.state.q2, w.state.dq1, w.state.dq2]
    })
    .into_iter()
    .map(|f| Smoothed {
        t: f.t,
        state: State::new(f.value[0], f.value[2], f.value[1], f.value[3]),
        ddq: [f.slope[2], f.slope[3]],
        tau: f.tau,
    })
    .collect()
}

/// Channels of a record through the filter: at one sample, each channel's fitted
/// value and slope, and the torque's fitted value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Filtered<const N: usize> {
    /// Time, s.
    pub t: f64,
    /// The fitted value of each channel.
    pub value: [f64; N],
    /// The fitted slope of each channel, per second.
    pub slope: [f64; N],
    /// The fitted torque, N m.
    pub tau: f64,
}

/// The `N` channels `channels` makes of each sample, and the torque, through the filter
/// (see [`smooth`]): one linear filter for every signal, so that the dynamics, linear
/// in their parameters, hold between the filtered signals as between the raw ones.
pub fn filter<const N: usize>(
    record: &Record,
    half_width: f64,
    torque: TorqueSource,
    channels: impl Fn(&super::RecordSample) -> [f64; N],
) -> Vec<Filtered<N>> {
    let s = &record.samples;
    let (Some(first), Some(last)) = (s.first(), s.last()) else {
        return Vec::new();
    };
    let raw: Vec<[f64; N]> = s.iter().map(&channels).collect();
    let mut out = Vec::new();
    let (mut lo, mut hi) = (0usize, 0usize);
    for (i, c) in s.iter().enumerate() {
        if c.t - half_width < first.t || c.t + half_width > last.t {
            continue;
        }
        while s[lo].t < c.t - half_width {
            lo += 1;
        }
        hi = hi.max(i);
        while hi + 1 < s.len() && s[hi + 1].t <= c.t + half_width {
            hi += 1;
        }
        // The torque is held from each sample to the next: its value belongs to the
        // middle of that interval, half a step later than the sample (fitted at the
        // sample's own time it would lag the acceleration by half a step).
        let held_at = |j: usize| match s.get(j + 1) {
            Some(next) => 0.5 * (s[j].t + next.t),
            None => s[j].t,
        };
        // Normal equations of p(u) = a + b u + c u^2, u = (t_j - t_i) / half_width
        // (scaled so that the 3x3 system is well conditioned); the torque's own.
        let inverse_of = |times: &mut dyn Iterator<Item = f64>| {
            let mut m = [0.0f64; 5];
            for t in times {
                let u = (t - c.t) / half_width;
                let mut p = 1.0;
                for mk in &mut m {
                    *mk += p;
                    p *= u;
                }
            }
            nalgebra::Matrix3::new(m[0], m[1], m[2], m[1], m[2], m[3], m[2], m[3], m[4]).try_inverse()
        };
        let (Some(inverse), Some(inverse_tau)) = (
            inverse_of(&mut s[lo..=hi].iter().map(|w| w.t)),
            inverse_of(&mut (lo..=hi).map(held_at)),
        ) else {
            continue;
        };
        // The fitted value at u = 0 is row 0 of the inverse times the moments of the
        // data, the slope row 1 (over half_width for d/dt).
        let mut moments = [[0.0f64; 3]; N];
        let mut tau = [0.0f64; 3];
        for j in lo..=hi {
            let u = (s[j].t - c.t) / half_width;
            for (m, x) in moments.iter_mut().zip(raw[j]) {
                m[0] += x;
                m[1] += x * u;
                m[2] += x * u * u;
            }
            let u = (held_at(j) - c.t) / half_width;
            let x = torque.of(&s[j]);
            tau[0] += x;
            tau[1] += x * u;
            tau[2] += x * u * u;
        }
        let fit = |inv: &nalgebra::Matrix3<f64>, r: &[f64; 3], row: usize| {
            inv[(row, 0)] * r[0] + inv[(row, 1)] * r[1] + inv[(row, 2)] * r[2]
        };
        out.push(Filtered {
            t: c.t,
            value: moments.map(|m| fit(&inverse, &m, 0)),
            slope: moments.map(|m| fit(&inverse, &m, 1) / half_width),
            tau: fit(&inverse_tau, &tau, 0),
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::{Format, RecordSample};
    use super::*;

    #[test]
    fn a_quadratic_is_fitted_exactly_on_an_irregular_clock() {
        // q = 1 + 2 t - 3 t^2 and dq = 2 - 6 t (so ddq = -6), sampled unevenly; the
        // torque held from each sample to the next is the middle's t^2.
        let times: Vec<f64> = (0..200)
            .map(|k| 0.0025 * k as f64 + 0.0007 * ((k * 7) % 5) as f64)
            .collect();
        let samples = times
            .iter()
            .enumerate()
            .map(|(k, &t)| {
                let middle = times.get(k + 1).map_or(t, |next| 0.5 * (t + next));
                RecordSample {
                    t,
                    state: State::new(1.0 + 2.0 * t - 3.0 * t * t, 2.0 - 6.0 * t, 0.5 * t * t, t),
                    tau_measured: middle * middle,
                    tau_commanded: 0.0,
                }
            })
            .collect();
        let r = Record {
            origin: String::new(),
            format: Format::Platform,
            samples,
        };
        let out = smooth(&r, 0.02, TorqueSource::Measured);
        assert!(out.len() > 150);
        for s in &out {
            let t = s.t;
            assert!((s.state.q1 - (1.0 + 2.0 * t - 3.0 * t * t)).abs() < 1e-12);
            assert!((s.state.q2 - 0.5 * t * t).abs() < 1e-12);
            assert!((s.ddq[0] + 6.0).abs() < 1e-9, "{}", s.ddq[0]);
            assert!((s.ddq[1] - 1.0).abs() < 1e-9);
            assert!((s.tau - t * t).abs() < 1e-12);
            assert!(s.t - 0.02 >= r.samples[0].t);
        }
    }
}
