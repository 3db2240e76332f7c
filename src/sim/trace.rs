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
    pub fn new(t0: f64, interval: f64) -> Self {
        Self {
            t0,
            interval,
            levels: vec![Level::new()],
            last: f32::NAN,
        }
    }

    pub fn len(&self) -> u64 {
        self.levels[0].count
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Levels in use (memory grows with their count, logarithmically in time).
    pub fn levels(&self) -> usize {
        self.levels.len()
    }

    pub fn interval(&self) -> f64 {
        self.interval
    }

    /// Time of the newest sample (t0 if none).
    pub fn last_time(&self) -> f64 {
        self.t0 + self.len().saturating_sub(1) as f64 * self.interval
    }

    pub fn last(&self) -> f32 {
        self.last
    }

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
    pub energy_error: Trace,
    pub lyapunov: Trace,
    pub tau: Trace,
    pub q1: Trace,
    pub q2: Trace,
    /// Times at which the supervisor switched to balancing.
    pub switches: Vec<f64>,
}

impl TraceSet {
    pub fn new(interval: f64) -> Self {
        Self {
            energy_error: Trace::new(0.0, interval),
            lyapunov: Trace::new(0.0, interval),
            tau: Trace::new(0.0, interval),
            q1: Trace::new(0.0, interval),
            q2: Trace::new(0.0, interval),
            switches: Vec::new(),
        }
    }

    pub fn push(&mut self, s: &super::Sample) {
        self.energy_error.push(s.energy_error);
        self.lyapunov.push(s.lyapunov);
        self.tau.push(s.tau);
        self.q1.push(s.state.q1);
        self.q2.push(s.state.q2);
    }

    pub fn last_time(&self) -> f64 {
        self.q1.last_time()
    }
}
