//! What the UI keeps of the simulation: traces and short histories, fed by batches.

use std::collections::VecDeque;
use std::sync::Arc;

use super::reference::Reference;
use crate::backlog::Gap;
use crate::worker::{Batch, Snapshot};
use pendubot_core::control::Mode;
use pendubot_core::model::wrap_angle;
use pendubot_core::sim::{Sample, Trace, TraceSet};

/// Phase-plot and trail histories are kept at this interval (seconds).
const HISTORY_INTERVAL: f64 = 0.01;
/// The phase plot keeps this much history at most (seconds).
pub(crate) const PHASE_SPAN: f64 = 120.0;
/// The book's phase plots (figures 5.3 and 5.4) keep the first this many seconds of a
/// run, q2 unwrapped: the longest span of the book's figures.
pub(crate) const BOOK_PHASE_SPAN: f64 = 200.0;
/// The arm's trail shows link 2's tip over this long (seconds).
pub(crate) const TRAIL_SPAN: f64 = 1.5;

/// A trace that starts when its signal first appears: a run that never has the
/// signal (an ideal one) pays nothing for it. After the start every sample pushes a
/// value, NaN where the signal is absent (plots skip NaN), so the trace stays uniform.
#[derive(Debug, Clone, Default)]
pub(crate) struct LateTrace(Option<Trace>);

impl LateTrace {
    pub(crate) fn trace(&self) -> Option<&Trace> {
        self.0.as_ref()
    }

    /// The next sample, at `t`: a value, or None (NaN once the trace has started).
    fn push(&mut self, t: f64, interval: f64, value: Option<f64>) {
        match (&mut self.0, value) {
            (Some(trace), v) => trace.push(v.unwrap_or(f64::NAN)),
            (None, Some(v)) => {
                let mut trace = Trace::new(t, interval);
                trace.push(v);
                self.0 = Some(trace);
            }
            (None, None) => {}
        }
    }

    /// `n` steps of which nothing is known (the worker kept only the true signals).
    fn push_unknown(&mut self, n: u64) {
        if let Some(trace) = &mut self.0 {
            trace.push_run(f32::NAN, f32::NAN, n);
        }
    }
}

/// What the controller read (where it was not the true state) and the disturbance
/// torques, beside the true traces.
#[derive(Debug, Clone, Default)]
pub(crate) struct RealTraces {
    /// The measured q1, q2.
    pub(crate) q1: LateTrace,
    pub(crate) q2: LateTrace,
    /// The disturbance torques on the shoulder and the elbow.
    pub(crate) disturbance: [LateTrace; 2],
}

impl RealTraces {
    fn push(&mut self, s: &Sample, interval: f64) {
        self.q1.push(s.t, interval, s.measured.map(|m| m.q1));
        self.q2.push(s.t, interval, s.measured.map(|m| m.q2));
        for (trace, d) in self.disturbance.iter_mut().zip(s.disturbance) {
            // Only a torque that is there starts the trace; once started, zeros count.
            let value = (d != 0.0 || trace.trace().is_some()).then_some(d);
            trace.push(s.t, interval, value);
        }
    }

    fn push_unknown(&mut self, n: u64) {
        for t in [&mut self.q1, &mut self.q2]
            .into_iter()
            .chain(self.disturbance.iter_mut())
        {
            t.push_unknown(n);
        }
    }
}

/// The runs drawn beside the simulated one.
#[derive(Debug, Clone, Default)]
pub(crate) struct References {
    /// The trajectory law's reference, with the `swing.trajectory` it was read from.
    pub(crate) trajectory: Option<(String, Arc<Reference>)>,
    /// A robot's record (`pendubot app --record`).
    pub(crate) record: Option<Arc<Reference>>,
}

impl References {
    /// Both, the trajectory's first.
    pub(crate) fn iter(&self) -> impl Iterator<Item = &Reference> {
        let trajectory = self.trajectory.as_ref().map(|(_, r)| r.as_ref());
        trajectory.into_iter().chain(self.record.as_deref())
    }
}

/// The simulation as the UI sees it: built only from samples and snapshots.
pub struct ViewData {
    pub traces: TraceSet,
    /// The measured signals and the disturbances, where there are any.
    pub(crate) real: RealTraces,
    /// (t, q2 wrapped, dq2).
    pub(crate) phase: VecDeque<[f64; 3]>,
    /// (t, q2 wrapped, dq2) as the controller read them, at the times of `phase`
    /// (empty while it reads the true state).
    pub(crate) measured_phase: VecDeque<[f64; 3]>,
    /// (t, q2 unwrapped, dq2) over the first [`BOOK_PHASE_SPAN`] seconds, as the book
    /// plots link 2's phase (bounded: at most 20 001 points).
    pub(crate) book_phase: Vec<[f64; 3]>,
    /// (t, x, y) of link 2's tip.
    pub(crate) trail: VecDeque<[f64; 3]>,
    pub snapshot: Option<Snapshot>,
    pub latest: Option<Sample>,
    /// The times the balancer lost the arm and the swing-up took over again
    /// (`switch.reswing`); the switches to the balancer are in `traces.switches`.
    pub(crate) lost: Vec<f64>,
    /// The runs drawn beside this one; they belong to the scenario and the window, so a
    /// reset keeps them.
    pub(crate) references: References,
    /// The simulated (q1, q2) minus the record's, while the record lasts.
    pub(crate) record_error: [LateTrace; 2],
    last_mode: Option<Mode>,
    generation: u64,
    last_kept: f64,
    lengths: [f64; 2],
}

impl ViewData {
    pub fn new(dt: f64, lengths: [f64; 2]) -> Self {
        Self {
            traces: TraceSet::new(dt),
            real: RealTraces::default(),
            phase: VecDeque::new(),
            measured_phase: VecDeque::new(),
            book_phase: Vec::new(),
            trail: VecDeque::new(),
            snapshot: None,
            latest: None,
            lost: Vec::new(),
            references: References::default(),
            record_error: Default::default(),
            last_mode: None,
            generation: 0,
            last_kept: f64::NEG_INFINITY,
            lengths,
        }
    }

    /// Starts again (a reset): empty traces at the new step.
    pub(crate) fn clear(&mut self, dt: f64, lengths: [f64; 2]) {
        *self = ViewData {
            generation: self.generation,
            references: std::mem::take(&mut self.references),
            ..ViewData::new(dt, lengths)
        };
    }

    pub(crate) fn set_lengths(&mut self, lengths: [f64; 2]) {
        self.lengths = lengths;
    }

    /// The reference of `scenario`'s trajectory law, read again only when the
    /// trajectory it names changes (sliders send the scenario many times a second).
    pub(crate) fn follow_trajectory(&mut self, scenario: &pendubot_core::scenario::Scenario) {
        let named = (scenario.swing.law == pendubot_core::scenario::SwingLaw::Trajectory)
            .then(|| scenario.swing.trajectory.clone());
        let now = self.references.trajectory.as_ref().map(|(n, _)| n.clone());
        if named != now {
            self.references.trajectory = Reference::of_scenario(scenario)
                .zip(named)
                .map(|(r, n)| (n, Arc::new(r)));
        }
    }

    /// Shows `record` beside the run from now on (the error trace starts with the
    /// next reset).
    pub fn set_record(&mut self, record: Option<Reference>) {
        self.references.record = record.map(Arc::new);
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
        if let Some((t, _)) = batch.snapshot.switched {
            self.note_switch(t);
        }
        self.snapshot = Some(batch.snapshot);
    }

    /// A switch to the balancer at `t`, once (the samples and the snapshots both tell
    /// of it, a step apart through a sensor that is not exact), in time order.
    pub(crate) fn note_switch(&mut self, t: f64) {
        let near = 1.5 * self.traces.q1.interval();
        let switches = &mut self.traces.switches;
        if !switches.iter().any(|&s| (s - t).abs() <= near) {
            let at = switches.partition_point(|&s| s < t);
            switches.insert(at, t);
        }
    }

    /// Steps the worker kept only as extremes (the UI was away): into the traces,
    /// not the phase plot or the trail (which show the recent samples that follow).
    pub(crate) fn push_gap(&mut self, gap: &Gap) {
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
            self.real.push_unknown(*n);
        }
        // The mode changes in the gap, at their own times: the first raw sample after
        // it is no switch of its own.
        for &(t, mode) in &gap.modes {
            self.note_mode(t, mode);
        }
    }

    /// The supervisor's mode at time `t`: a change to the balancer is a switch, a
    /// change back a loss of the arm.
    fn note_mode(&mut self, t: f64, mode: Mode) {
        if self.last_mode != Some(mode) {
            match mode {
                Mode::Balance => self.note_switch(t),
                Mode::Swing if self.last_mode.is_some() => self.lost.push(t),
                Mode::Swing => {}
            }
            self.last_mode = Some(mode);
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

    pub(crate) fn push(&mut self, s: &Sample) {
        // The traces take every sample; times must follow on (a trace is uniform).
        if (s.t - self.next_time()).abs() > 0.5 * self.traces.q1.interval() {
            return;
        }
        self.traces.push(s);
        self.real.push(s, self.traces.q1.interval());
        if let Some(record) = &self.references.record {
            let recorded = record.at(s.t);
            let interval = self.traces.q1.interval();
            let [e1, e2] = &mut self.record_error;
            e1.push(s.t, interval, recorded.map(|x| s.state.q1 - x.q1));
            e2.push(s.t, interval, recorded.map(|x| s.state.q2 - x.q2));
        }
        self.latest = Some(*s);
        self.note_mode(s.t, s.mode);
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
            if let Some(m) = s.measured {
                self.measured_phase.push_back([s.t, wrap_angle(m.q2), m.dq2]);
            }
            while self.measured_phase.front().is_some_and(|p| p[0] < s.t - PHASE_SPAN) {
                self.measured_phase.pop_front();
            }
            let (_, tip) = pendubot_core::model::joints(self.lengths, x.q1, x.q2);
            self.trail.push_back([s.t, tip[0], tip[1]]);
            while self.trail.front().is_some_and(|p| p[0] < s.t - TRAIL_SPAN) {
                self.trail.pop_front();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pendubot_core::model::State;
    use pendubot_core::scenario::Scenario;

    fn samples(modes: &[Mode], measured: impl Fn(usize) -> Option<State>) -> Vec<Sample> {
        let sim = Scenario::preset("book-sim")
            .expect("preset")
            .setup()
            .expect("setup")
            .simulation();
        modes
            .iter()
            .enumerate()
            .map(|(i, &mode)| Sample {
                t: i as f64 * 1e-3,
                mode,
                measured: measured(i),
                disturbance: [0.0, if i >= 3 { 0.5 } else { 0.0 }],
                ..sim.sample()
            })
            .collect()
    }

    #[test]
    fn each_switch_and_each_loss_is_marked_once() {
        use Mode::{Balance, Swing};
        let mut data = ViewData::new(1e-3, [0.1, 0.2]);
        for s in samples(&[Swing, Balance, Balance, Swing, Swing, Balance], |_| None) {
            data.push(&s);
        }
        // The snapshot's first switch, a step off, is the same one.
        data.note_switch(0.0);
        data.note_switch(1e-3);
        assert_eq!(data.traces.switches, vec![1e-3, 5e-3]);
        assert_eq!(data.lost, vec![3e-3]);
    }

    #[test]
    fn measured_and_disturbance_traces_start_when_their_signal_does() {
        let mut data = ViewData::new(1e-3, [0.1, 0.2]);
        let at = |i: usize| (i >= 2 && i != 4).then(|| State::new(1.0, 0.0, 2.0, 0.0));
        for s in samples(&[Mode::Swing; 6], at) {
            data.push(&s);
        }
        let q2 = data.real.q2.trace().expect("started at the first measurement");
        // Samples 2..5; sample 4 had none (NaN: the plot skips it).
        assert_eq!((q2.len(), q2.last()), (4, 2.0));
        let elbow = data.real.disturbance[1].trace().expect("started with the torque");
        assert_eq!((elbow.len(), elbow.last()), (3, 0.5));
        assert!(data.real.disturbance[0].trace().is_none(), "no torque on the shoulder");
        // An ideal run has none of them.
        let mut ideal = ViewData::new(1e-3, [0.1, 0.2]);
        let mut s = samples(&[Mode::Swing], |_| None)[0];
        s.disturbance = [0.0; 2];
        ideal.push(&s);
        assert!(ideal.real.q1.trace().is_none() && ideal.real.disturbance[1].trace().is_none());
    }

    #[test]
    fn a_record_gives_the_error_trace_while_it_lasts_and_a_reset_keeps_it() {
        use pendubot_core::record::{Format, Record, RecordSample};
        let recorded = State::new(1.0, 0.0, -1.0, 0.0);
        let record = Record {
            origin: "test".to_string(),
            format: Format::Platform,
            samples: [5.0, 5.003, 5.0045]
                .map(|t| RecordSample {
                    t,
                    state: recorded,
                    tau_measured: 0.0,
                    tau_commanded: 0.0,
                    tau_elbow: 0.0,
                })
                .to_vec(),
        };
        let mut data = ViewData::new(1e-3, [0.1, 0.2]);
        data.set_record(Some(Reference::of_record(&record, "r".to_string())));
        let run = samples(&[Mode::Swing; 7], |_| None);
        for s in &run[..5] {
            data.push(s);
        }
        let [e1, e2] = data
            .record_error
            .each_ref()
            .map(|e| e.trace().expect("started with the run"));
        let x = run[4].state;
        assert_eq!((e1.len(), e1.last()), (5, (x.q1 - 1.0) as f32));
        assert_eq!(e2.last(), (x.q2 + 1.0) as f32);
        // Past the record's end the trace goes on with gaps.
        for s in &run[5..] {
            data.push(s);
        }
        let e1 = data.record_error[0].trace().expect("started");
        assert!(e1.len() == 7 && e1.last().is_nan());
        data.clear(1e-3, [0.1, 0.2]);
        assert!(data.references.record.is_some() && data.record_error[0].trace().is_none());
    }
}
