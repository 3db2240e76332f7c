//! Time series of unbounded length in bounded memory, for plots: a min/max pyramid.
//!
//! Level 0 holds the newest raw samples; level k holds (min, max) over blocks of 2^k
//! samples. Every level is a ring of the same fixed size, so higher levels reach
//! further back in time at coarser resolution, and a view of any span finds a level
//! that covers it with at least two points per pixel column. Decimation takes min and
//! max per column from whole blocks, so every extreme of the raw trace survives.

/// Entries per level. A level k covers `LEVEL_CAPACITY * 2^k` samples; for a view
/// `W` columns wide the level chosen covers at least `LEVEL_CAPACITY / (4 W)` times
/// the span shown, so up to 4096 columns are served in full.
pub const LEVEL_CAPACITY: usize = 1 << 14;
const MAX_LEVELS: usize = 48;

#[derive(Debug, Clone)]
struct Level {
    min: Vec<f32>,
    max: Vec<f32>,
    /// Entries ever pushed; entry j sits at j % LEVEL_CAPACITY.
    count: u64,
}

impl Level {
    fn new() -> Self {
        Self {
            min: vec![0.0; LEVEL_CAPACITY],
            max: vec![0.0; LEVEL_CAPACITY],
            count: 0,
        }
    }

    fn push(&mut self, min: f32, max: f32) {
        let i = (self.count % LEVEL_CAPACITY as u64) as usize;
        self.min[i] = min;
        self.max[i] = max;
        self.count += 1;
    }

    fn get(&self, j: u64) -> (f32, f32) {
        let i = (j % LEVEL_CAPACITY as u64) as usize;
        (self.min[i], self.max[i])
    }

    /// The oldest entry still held.
    fn first(&self) -> u64 {
        self.count.saturating_sub(LEVEL_CAPACITY as u64)
    }
}

/// One decimated series: points `[t, value]` in time order, two per column (min and
/// max, in that order), ready for a line plot.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Decimated {
    /// `[t, value]` pairs in time order.
    pub points: Vec<[f64; 2]>,
    /// The level read: each point stands for 2^level raw samples.
    pub level: usize,
}

/// A uniformly sampled trace: sample i is at `t0 + i * interval`.
#[derive(Debug, Clone)]
pub struct Trace {
    t0: f64,
    interval: f64,
    levels: Vec<Level>,
    last: f32,
}

impl Trace {
    /// An empty trace whose first sample is at `t0`, one every `interval` seconds.
    pub fn new(t0: f64, interval: f64) -> Self {
        Self {
            t0,
            interval,
            levels: vec![Level::new()],
            last: f32::NAN,
        }
    }

    /// The samples pushed.
    pub fn len(&self) -> u64 {
        self.levels[0].count
    }

    /// No sample pushed yet.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Levels in use (memory grows with their count, logarithmically in time).
    pub fn levels(&self) -> usize {
        self.levels.len()
    }

    /// Seconds between samples.
    pub fn interval(&self) -> f64 {
        self.interval
    }

    /// Time of the newest sample (t0 if none).
    pub fn last_time(&self) -> f64 {
        self.t0 + self.len().saturating_sub(1) as f64 * self.interval
    }

    /// The newest value (after [`Self::push_run`], the run's largest; NaN if none).
    pub fn last(&self) -> f32 {
        self.last
    }

    /// Appends a sample (stored as f32).
    pub fn push(&mut self, value: f64) {
        let v = value as f32;
        self.last = v;
        let (mut lo, mut hi) = (v, v);
        for k in 0..MAX_LEVELS {
            if k == self.levels.len() {
                self.levels.push(Level::new());
            }
            let level = &mut self.levels[k];
            level.push(lo, hi);
            // A pair completes (entries 2m, 2m+1): it becomes entry m one level up.
            if level.count % 2 == 1 {
                break;
            }
            let (a_lo, a_hi) = level.get(level.count - 2);
            lo = nan_min(a_lo, lo);
            hi = nan_max(a_hi, hi);
        }
    }

    /// Appends `n` samples of which only the extremes `lo` and `hi` are known (a
    /// worker's folded backlog). Every block they touch spans at least `lo..=hi`, so no
    /// extreme is lost. Only the newest `LEVEL_CAPACITY` entries of each level are
    /// written: a run of any length costs at most that many writes per level.
    pub fn push_run(&mut self, lo: f32, hi: f32, n: u64) {
        if n == 0 {
            return;
        }
        let (c0, c1) = (self.len(), self.len() + n);
        // The extremes of the samples not yet a whole block at each level: level j's
        // incomplete block is made of the odd entries left at the levels below it.
        let mut partial = [(f32::NAN, f32::NAN); MAX_LEVELS];
        let mut acc = (f32::NAN, f32::NAN);
        for (j, p) in partial.iter_mut().enumerate() {
            *p = acc;
            if let Some(level) = self.levels.get(j)
                && (c0 >> j) & 1 == 1
            {
                let (a, b) = level.get(level.count - 1);
                acc = (nan_min(acc.0, a), nan_max(acc.1, b));
            }
        }
        for (j, &(p_lo, p_hi)) in partial.iter().enumerate() {
            let count = c1 >> j;
            if j > 0 && count == 0 {
                break;
            }
            if j == self.levels.len() {
                self.levels.push(Level::new());
            }
            let level = &mut self.levels[j];
            let old = c0 >> j;
            for m in old.max(count.saturating_sub(LEVEL_CAPACITY as u64))..count {
                let i = (m % LEVEL_CAPACITY as u64) as usize;
                // Only the first new block can hold samples from before the run.
                let (a, b) = if m == old {
                    (nan_min(p_lo, lo), nan_max(p_hi, hi))
                } else {
                    (lo, hi)
                };
                level.min[i] = a;
                level.max[i] = b;
            }
            level.count = count;
        }
        self.last = hi;
    }

    /// Min and max per column of `columns` equal time columns over `[t_from, t_to]`,
    /// read from the finest level that covers the span with at least two raw samples
    /// (or one block) per column.
    pub fn decimate(&self, t_from: f64, t_to: f64, columns: usize) -> Decimated {
        let n = self.len();
        if n == 0 || columns == 0 || t_to.is_nan() || t_from.is_nan() || t_to <= t_from {
            return Decimated::default();
        }
        // The sample range in view, clamped to what exists.
        let first = ((t_from - self.t0) / self.interval).floor().max(0.0) as u64;
        let last = (((t_to - self.t0) / self.interval).ceil().max(0.0) as u64).min(n - 1);
        if first > last {
            return Decimated::default();
        }
        let span = last - first + 1;
        let per_column = span as f64 / columns as f64;
        // Finest level whose blocks are at most half a column, then coarser until the
        // level still holds the start of the range.
        let mut k = 0;
        while k + 1 < self.levels.len() && ((1u64 << (k + 1)) as f64) <= per_column / 2.0 {
            k += 1;
        }
        while k + 1 < self.levels.len() && (first >> k) < self.levels[k].first() {
            k += 1;
        }
        let level = &self.levels[k];
        let block = 1u64 << k;
        // Only whole blocks exist at level k (the newest partial block is not yet up).
        let j_from = (first >> k).max(level.first());
        let j_to = ((last + 1) >> k).min(level.count);
        let j_to = if j_to == 0 { 0 } else { j_to - 1 };
        let mut points = Vec::with_capacity(2 * columns + 2);
        if level.count == 0 || j_from > j_to {
            return Decimated { points, level: k };
        }
        let t_of = |sample: u64| self.t0 + sample as f64 * self.interval;
        let col_width = (j_to - j_from + 1) as f64 / columns as f64;
        let mut j = j_from;
        for c in 0..columns {
            let end = if c + 1 == columns {
                j_to + 1
            } else {
                (j_from as f64 + (c + 1) as f64 * col_width).floor() as u64
            };
            if end <= j {
                continue;
            }
            let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
            let (mut j_lo, mut j_hi) = (j, j);
            for jj in j..end {
                let (a, b) = level.get(jj);
                if a < lo {
                    lo = a;
                    j_lo = jj;
                }
                if b > hi {
                    hi = b;
                    j_hi = jj;
                }
            }
            // Keep the two points in the order they happened, so lines stay honest.
            let (t_lo, t_hi) = (t_of(j_lo * block), t_of(j_hi * block));
            if lo.is_finite() && hi.is_finite() {
                if j_lo <= j_hi {
                    points.push([t_lo, lo as f64]);
                    points.push([t_hi, hi as f64]);
                } else {
                    points.push([t_hi, hi as f64]);
                    points.push([t_lo, lo as f64]);
                }
            }
            j = end;
        }
        Decimated { points, level: k }
    }
}

fn nan_min(a: f32, b: f32) -> f32 {
    if a.is_nan() { b } else { a.min(b) }
}

fn nan_max(a: f32, b: f32) -> f32 {
    if a.is_nan() { b } else { a.max(b) }
}

/// The traces the app plots, all on one time axis.
#[derive(Debug, Clone)]
pub struct TraceSet {
    /// `E~ = E - E_top`, J.
    pub energy_error: Trace,
    /// The swing-up's V (5.21).
    pub lyapunov: Trace,
    /// The applied torque `tau1`, N m.
    pub tau: Trace,
    /// `q1`, rad.
    pub q1: Trace,
    /// `q2`, rad (unwrapped).
    pub q2: Trace,
    /// `dq1`, rad/s.
    pub dq1: Trace,
    /// `dq2`, rad/s.
    pub dq2: Trace,
    /// Times at which the supervisor switched to balancing.
    pub switches: Vec<f64>,
}

impl TraceSet {
    /// Empty traces, one sample every `interval` seconds from t = 0.
    pub fn new(interval: f64) -> Self {
        Self {
            energy_error: Trace::new(0.0, interval),
            lyapunov: Trace::new(0.0, interval),
            tau: Trace::new(0.0, interval),
            q1: Trace::new(0.0, interval),
            q2: Trace::new(0.0, interval),
            dq1: Trace::new(0.0, interval),
            dq2: Trace::new(0.0, interval),
            switches: Vec::new(),
        }
    }

    /// Appends a sample to every trace.
    pub fn push(&mut self, s: &super::Sample) {
        self.energy_error.push(s.energy_error);
        self.lyapunov.push(s.lyapunov);
        self.tau.push(s.tau);
        self.q1.push(s.state.q1);
        self.q2.push(s.state.q2);
        self.dq1.push(s.state.dq1);
        self.dq2.push(s.state.dq2);
    }

    /// Time of the newest sample, s.
    pub fn last_time(&self) -> f64 {
        self.q1.last_time()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The extremes of a whole-range view.
    fn extremes(t: &Trace, columns: usize) -> (f64, f64) {
        let d = t.decimate(0.0, t.last_time(), columns);
        d.points
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), p| (lo.min(p[1]), hi.max(p[1])))
    }

    #[test]
    fn a_run_of_extremes_stands_for_its_samples() {
        // The same values pushed one by one, and with a stretch of them as one run
        // (its min and max): the run's view loses no extreme of the one-by-one view
        // and invents none beyond the values pushed.
        for (lead, run, tail) in [
            (0u64, 1u64 << 16, 5u64),
            (3, 100_003, 7),
            (12_345, 3 * (1 << 14) + 1, 1),
        ] {
            let value = |i: u64| ((i as f64) * 0.37).sin() + if i == lead + run / 2 { 3.0 } else { 0.0 };
            let (mut a, mut b) = (Trace::new(0.0, 1e-3), Trace::new(0.0, 1e-3));
            for i in 0..lead {
                a.push(value(i));
                b.push(value(i));
            }
            let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
            for i in lead..lead + run {
                a.push(value(i));
                lo = lo.min(value(i) as f32);
                hi = hi.max(value(i) as f32);
            }
            b.push_run(lo, hi, run);
            for i in lead + run..lead + run + tail {
                a.push(value(i));
                b.push(value(i));
            }
            assert_eq!(a.len(), b.len());
            assert_eq!(a.levels(), b.levels());
            let all: Vec<f64> = (0..lead + run + tail).map(|i| value(i) as f32 as f64).collect();
            let (min, max) = all
                .iter()
                .fold((f64::MAX, f64::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
            for columns in [1, 7, 300] {
                let (ea, eb) = (extremes(&a, columns), extremes(&b, columns));
                assert!(
                    eb.0 <= ea.0 && eb.1 >= ea.1,
                    "run {run} after {lead}, {columns} columns: {ea:?} {eb:?}"
                );
                assert!(eb.0 >= min && eb.1 <= max, "nothing beyond the values pushed");
            }
            assert_eq!(extremes(&b, 50).1, f64::from(hi), "the spike survives");
        }
    }
}
