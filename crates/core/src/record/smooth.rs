//! The zero-phase filters of the identification, each giving every channel's value
//! and slope (its derivative), and the torques' values, through one linear filter:
//!
//! - [`Smoother::Quadratic`]: a local quadratic fitted by least squares to the samples
//!   within a centred time window (Savitzky and Golay's filter, on the record's own
//!   irregular clock). The window is symmetric about each sample, so the filter has no
//!   phase lag (a lag would shift the acceleration against the torque and bias every
//!   inertia); it fits in time, so an irregular clock needs no resampling; the fitted
//!   slope is the derivative, so smoothing and differentiating are one step; and a
//!   quadratic keeps the acceleration's peaks that a moving average of the same width
//!   flattens. Its stop band is poor, though: what lies above its pass band leaks
//!   through its side lobes.
//! - [`Smoother::Butterworth`]: a fourth-order Butterworth low-pass run forward and
//!   backward (zero phase, eighth order in magnitude), on the record's clock resampled
//!   to its mean rate, the slope by central differences of the filtered channel. Its
//!   stop band falls by 80 dB a decade: a robot whose torque chatters faster than its
//!   arm follows as a rigid body (the DFKI pendubot's balancer switches at 12 to
//!   15 Hz, where the arm shows a mode of its own) is fitted on the slow motion alone.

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

/// Which zero-phase filter the identification uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Smoother {
    /// A local quadratic over a centred window.
    Quadratic {
        /// The window's half-width, s.
        half_width: f64,
    },
    /// A fourth-order Butterworth low-pass, forward and backward.
    Butterworth {
        /// Its cut-off, Hz.
        cutoff: f64,
    },
}

impl Smoother {
    /// The span over which the filter correlates neighbouring outputs, s: the
    /// residuals' autocorrelation the standard errors take in.
    pub fn correlation_span(self) -> f64 {
        match self {
            Self::Quadratic { half_width } => 2.0 * half_width,
            Self::Butterworth { cutoff } => 1.0 / cutoff,
        }
    }

    /// The filter in words, for reports.
    pub fn describe(self) -> String {
        match self {
            Self::Quadratic { half_width } => format!("local quadratic over +-{half_width} s"),
            Self::Butterworth { cutoff } => format!("Butterworth low-pass at {cutoff} Hz, forward and backward"),
        }
    }

    /// `channels` of `record`, and its torques, through this filter.
    pub fn apply<const N: usize>(
        self,
        record: &Record,
        torque: TorqueSource,
        channels: impl Fn(&super::RecordSample) -> [f64; N],
    ) -> Vec<Filtered<N>> {
        match self {
            Self::Quadratic { half_width } => filter(record, half_width, torque, channels),
            Self::Butterworth { cutoff } => lowpass(record, cutoff, torque, channels),
        }
    }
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
    /// The fitted elbow torque ([`super::RecordSample::tau_elbow`]), N m.
    pub tau_elbow: f64,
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
        let mut tau = [[0.0f64; 3]; 2];
        for j in lo..=hi {
            let u = (s[j].t - c.t) / half_width;
            for (m, x) in moments.iter_mut().zip(raw[j]) {
                m[0] += x;
                m[1] += x * u;
                m[2] += x * u * u;
            }
            let u = (held_at(j) - c.t) / half_width;
            for (m, x) in tau.iter_mut().zip([torque.of(&s[j]), s[j].tau_elbow]) {
                m[0] += x;
                m[1] += x * u;
                m[2] += x * u * u;
            }
        }
        let fit = |inv: &nalgebra::Matrix3<f64>, r: &[f64; 3], row: usize| {
            inv[(row, 0)] * r[0] + inv[(row, 1)] * r[1] + inv[(row, 2)] * r[2]
        };
        out.push(Filtered {
            t: c.t,
            value: moments.map(|m| fit(&inverse, &m, 0)),
            slope: moments.map(|m| fit(&inverse, &m, 1) / half_width),
            tau: fit(&inverse_tau, &tau[0], 0),
            tau_elbow: fit(&inverse_tau, &tau[1], 0),
        });
    }
    out
}

/// One second-order section of a low-pass (the audio cookbook's form, which with the
/// Butterworth's pole angles and the bilinear transform prewarped at the cutoff is the
/// Butterworth filter), normalised so that `a0 = 1`.
#[derive(Debug, Clone, Copy)]
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
}

impl Biquad {
    fn lowpass(cutoff: f64, rate: f64, q: f64) -> Biquad {
        let w0 = std::f64::consts::TAU * cutoff / rate;
        let (sin, cos) = w0.sin_cos();
        let alpha = sin / (2.0 * q);
        let a0 = 1.0 + alpha;
        let b0 = (1.0 - cos) / 2.0 / a0;
        Biquad {
            b: [b0, 2.0 * b0, b0],
            a: [-2.0 * cos / a0, (1.0 - alpha) / a0],
        }
    }

    /// `x` through the section, in place, starting at rest at its first value (the
    /// section's steady state for a constant input, its DC gain being 1).
    fn run(&self, x: &mut [f64]) {
        let Some(&first) = x.first() else { return };
        let ([b0, b1, b2], [a1, a2]) = (self.b, self.a);
        let (mut z1, mut z2) = ((1.0 - b0) * first, (b2 - a2) * first);
        for v in x.iter_mut() {
            let y = b0 * *v + z1;
            z1 = b1 * *v - a1 * y + z2;
            z2 = b2 * *v - a2 * y;
            *v = y;
        }
    }
}

/// `x` through the fourth-order Butterworth low-pass at `cutoff` Hz, forward then
/// backward, each end first extended by three periods of the cut-off: its odd
/// reflection about the end of a line fitted to the last period (so that the filter
/// starts on the signal's trend, neither on a step nor on the chatter of its last
/// sample).
fn filtfilt(x: &[f64], cutoff: f64, rate: f64) -> Vec<f64> {
    // The fourth order's two pole pairs: Q = 1 / (2 cos(pi/8)), 1 / (2 cos(3pi/8)).
    let sections = [std::f64::consts::FRAC_PI_8, 3.0 * std::f64::consts::FRAC_PI_8]
        .map(|angle| Biquad::lowpass(cutoff, rate, 1.0 / (2.0 * angle.cos())));
    let n = x.len();
    if n == 0 {
        return Vec::new();
    }
    let period = ((rate / cutoff).ceil() as usize).clamp(1, n);
    let pad = (3 * period).min(n - 1);
    let start = line_end(x[..period].iter().rev());
    let end = line_end(x[n - period..].iter());
    let mut y: Vec<f64> = (1..=pad)
        .rev()
        .map(|i| 2.0 * start - x[i])
        .chain(x.iter().copied())
        .chain((1..=pad).map(|i| 2.0 * end - x[n - 1 - i]))
        .collect();
    for _ in 0..2 {
        for s in &sections {
            s.run(&mut y);
        }
        y.reverse();
    }
    y[pad..pad + n].to_vec()
}

/// The value at the last of `values` (equally spaced) of the least-squares line
/// through them.
fn line_end<'a>(values: impl ExactSizeIterator<Item = &'a f64>) -> f64 {
    let n = values.len() as f64;
    let (mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0);
    for (i, &v) in values.enumerate() {
        let u = i as f64;
        (sx, sy, sxx, sxy) = (sx + u, sy + v, sxx + u * u, sxy + u * v);
    }
    let det = n * sxx - sx * sx;
    if det.abs() < f64::MIN_POSITIVE {
        return sy / n.max(1.0);
    }
    let slope = (n * sxy - sx * sy) / det;
    (sy - slope * sx) / n + slope * (n - 1.0)
}

/// The `N` channels and the torques of `record` through the Butterworth low-pass at
/// `cutoff` Hz (see [`Smoother::Butterworth`]): resampled to the record's mean rate
/// (the channels linearly, the torques as held), filtered, and differentiated by
/// central differences; the first and last two periods of the cut-off, where the
/// filter's start shows, are left out.
pub fn lowpass<const N: usize>(
    record: &Record,
    cutoff: f64,
    torque: TorqueSource,
    channels: impl Fn(&super::RecordSample) -> [f64; N],
) -> Vec<Filtered<N>> {
    let s = &record.samples;
    let (Some(first), Some(last)) = (s.first(), s.last()) else {
        return Vec::new();
    };
    let rate = record.rate();
    if !(rate.is_finite() && rate > 0.0 && cutoff > 0.0 && cutoff < 0.5 * rate) {
        return Vec::new();
    }
    let step = 1.0 / rate;
    let count = ((last.t - first.t) / step).floor() as usize + 1;
    let raw: Vec<[f64; N]> = s.iter().map(&channels).collect();
    // Each channel, then the two torques, on the uniform clock.
    let mut columns = vec![Vec::with_capacity(count); N + 2];
    let mut j = 0usize;
    for k in 0..count {
        let t = first.t + k as f64 * step;
        while j + 2 < s.len() && s[j + 1].t <= t {
            j += 1;
        }
        let (a, b) = (&s[j], &s[j + 1]);
        let w = ((t - a.t) / (b.t - a.t)).clamp(0.0, 1.0);
        for (c, column) in columns.iter_mut().take(N).enumerate() {
            column.push(raw[j][c] + w * (raw[j + 1][c] - raw[j][c]));
        }
        // A held torque is the one of the interval the instant lies in.
        let held = if t >= b.t { b } else { a };
        columns[N].push(torque.of(held));
        columns[N + 1].push(held.tau_elbow);
    }
    let filtered: Vec<Vec<f64>> = columns.iter().map(|c| filtfilt(c, cutoff, rate)).collect();
    let edge = (2.0 * rate / cutoff).ceil() as usize;
    (edge.max(1)..count.saturating_sub(edge.max(1)))
        .map(|k| Filtered {
            t: first.t + k as f64 * step,
            value: std::array::from_fn(|c| filtered[c][k]),
            slope: std::array::from_fn(|c| (filtered[c][k + 1] - filtered[c][k - 1]) * 0.5 * rate),
            tau: filtered[N][k],
            tau_elbow: filtered[N + 1][k],
        })
        .collect()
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
                    tau_elbow: -middle,
                }
            })
            .collect();
        let r = Record {
            origin: String::new(),
            format: Format::Platform,
            samples,
        };
        let elbow = filter(&r, 0.02, TorqueSource::Measured, |_| [0.0]);
        assert!(elbow.iter().all(|f| (f.tau_elbow + f.t).abs() < 1e-12));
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

    #[test]
    fn the_butterworth_passes_the_slow_signal_and_its_slope_and_stops_the_chatter() {
        // 0.5 Hz motion (in the pass band of a 4 Hz cut-off) with 14 Hz chatter on
        // top, sampled near 400 Hz on an uneven clock.
        let times: Vec<f64> = (0..4000)
            .map(|k| 0.0025 * k as f64 + 0.0001 * ((k * 7) % 3) as f64)
            .collect();
        let slow = |t: f64| (std::f64::consts::TAU * 0.5 * t).sin();
        let fast = |t: f64| 0.5 * (std::f64::consts::TAU * 14.0 * t).sin();
        let samples = times
            .iter()
            .map(|&t| RecordSample {
                t,
                state: State::new(slow(t) + fast(t), 0.0, 0.0, 0.0),
                tau_measured: 2.0,
                tau_commanded: 0.0,
                tau_elbow: -1.0,
            })
            .collect();
        let r = Record {
            origin: String::new(),
            format: Format::Platform,
            samples,
        };
        let out = Smoother::Butterworth { cutoff: 4.0 }.apply(&r, TorqueSource::Measured, |w| [w.state.q1]);
        // All but the first and last two periods of the cut-off (0.5 s each).
        assert!(out.len() >= 3590, "{}", out.len());
        let slope = |t: f64| std::f64::consts::TAU * 0.5 * (std::f64::consts::TAU * 0.5 * t).cos();
        for f in &out {
            // The chatter (0.5 rad, 44 rad/s) falls 87 dB at 14 Hz, forward and
            // backward; the slow motion passes whole, its slope within the central
            // difference's error.
            assert!(
                (f.value[0] - slow(f.t)).abs() < 5e-4,
                "t {}: {}",
                f.t,
                f.value[0] - slow(f.t)
            );
            assert!(
                (f.slope[0] - slope(f.t)).abs() < 1e-2,
                "t {}: {}",
                f.t,
                f.slope[0] - slope(f.t)
            );
            assert!((f.tau - 2.0).abs() < 1e-12 && (f.tau_elbow + 1.0).abs() < 1e-12);
        }
    }
}
