//! What the UI keeps of the simulation: traces and short histories, fed by batches.

use std::collections::VecDeque;

use crate::app::backlog::Gap;
use crate::app::worker::{Batch, Snapshot};
use crate::model::wrap_angle;
use crate::sim::{Sample, TraceSet};

/// Phase-plot and trail histories are kept at this interval (seconds).
const HISTORY_INTERVAL: f64 = 0.01;
/// The phase plot keeps this much history at most (seconds).
pub const PHASE_SPAN: f64 = 120.0;
/// The book's phase plots (figures 5.3 and 5.4) keep the first this many seconds of a
/// run, q2 unwrapped: the longest span of the book's figures.
pub const BOOK_PHASE_SPAN: f64 = 200.0;
/// The arm's trail shows link 2's tip over this long (seconds).
pub const TRAIL_SPAN: f64 = 1.5;

/// The simulation as the UI sees it: built only from samples and snapshots.
pub struct ViewData {
    pub traces: TraceSet,
    /// (t, q2 wrapped, dq2).
    pub phase: VecDeque<[f64; 3]>,
    /// (t, q2 unwrapped, dq2) over the first [`BOOK_PHASE_SPAN`] seconds, as the book
    /// plots link 2's phase (bounded: at most 20 001 points).
    pub book_phase: Vec<[f64; 3]>,
    /// (t, x, y) of link 2's tip.
    pub trail: VecDeque<[f64; 3]>,
    pub snapshot: Option<Snapshot>,
    pub latest: Option<Sample>,
    generation: u64,
    last_kept: f64,
    lengths: [f64; 2],
}

impl ViewData {
    pub fn new(dt: f64, lengths: [f64; 2]) -> Self {
        Self {
            traces: TraceSet::new(dt),
            phase: VecDeque::new(),
            book_phase: Vec::new(),
            trail: VecDeque::new(),
            snapshot: None,
            latest: None,
            generation: 0,
            last_kept: f64::NEG_INFINITY,
            lengths,
        }
    }

    /// Starts again (a reset): empty traces at the new step.
    pub fn clear(&mut self, dt: f64, lengths: [f64; 2]) {
        *self = ViewData {
            generation: self.generation,
            ..ViewData::new(dt, lengths)
        };
    }

    pub fn set_lengths(&mut self, lengths: [f64; 2]) {
        self.lengths = lengths;
    }

    pub fn ingest(&mut self, batch: Batch) {
        if batch.snapshot.generation != self.generation || (self.traces.q1.interval() - batch.snapshot.dt).abs() > 1e-15
        {
            self.generation = batch.snapshot.generation;
            self.clear(batch.snapshot.dt, self.lengths);
        }
        if let Some(gap) = &batch.gap {
            self.push_gap(gap);
        }
        for s in &batch.samples {
            self.push(s);
        }
        if let Some((t, _)) = batch.snapshot.switched
            && self.traces.switches.last() != Some(&t)
        {
            self.traces.switches.push(t);
        }
        self.snapshot = Some(batch.snapshot);
    }

    /// Steps the worker kept only as extremes (the UI was away): into the traces,
    /// not the phase plot or the trail (which show the recent samples that follow).
    pub fn push_gap(&mut self, gap: &Gap) {
        if (gap.t0 - self.next_time()).abs() > 0.5 * self.traces.q1.interval() {
            return;
        }
        let t = &mut self.traces;
        for (e, n) in &gap.blocks {
            t.energy_error.push_run(e.energy_error[0], e.energy_error[1], *n);
            t.lyapunov.push_run(e.lyapunov[0], e.lyapunov[1], *n);
            t.tau.push_run(e.tau[0], e.tau[1], *n);
            t.q1.push_run(e.q1[0], e.q1[1], *n);
            t.q2.push_run(e.q2[0], e.q2[1], *n);
            t.dq1.push_run(e.dq1[0], e.dq1[1], *n);
            t.dq2.push_run(e.dq2[0], e.dq2[1], *n);
        }
    }

    /// The time the next sample must have (a trace is uniform).
    fn next_time(&self) -> f64 {
        if self.traces.q1.is_empty() {
            0.0
        } else {
            self.traces.last_time() + self.traces.q1.interval()
        }
    }

    pub fn push(&mut self, s: &Sample) {
        // The traces take every sample; times must follow on (a trace is uniform).
        if (s.t - self.next_time()).abs() > 0.5 * self.traces.q1.interval() {
            return;
        }
        self.traces.push(s);
        self.latest = Some(*s);
        if s.t >= self.last_kept + HISTORY_INTERVAL - 1e-12 {
            self.last_kept = s.t;
            let x = s.state;
            self.phase.push_back([s.t, wrap_angle(x.q2), x.dq2]);
            if s.t <= BOOK_PHASE_SPAN + 1e-9 {
                self.book_phase.push([s.t, x.q2, x.dq2]);
            }
            while self.phase.front().is_some_and(|p| p[0] < s.t - PHASE_SPAN) {
                self.phase.pop_front();
            }
            let (_, tip) = crate::model::joints(self.lengths, x.q1, x.q2);
            self.trail.push_back([s.t, tip[0], tip[1]]);
            while self.trail.front().is_some_and(|p| p[0] < s.t - TRAIL_SPAN) {
                self.trail.pop_front();
            }
        }
    }
}
