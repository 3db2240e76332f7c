//! Runs drawn beside the simulated one: the trajectory law's reference (what the
//! tracker is asked to follow) and a robot's record (what a real arm did). Each shows
//! as a ghost arm at the run's time, its path in the phase plot and its angles in the
//! traces; a record's error to the simulated run gets a trace of its own.

use pendubot_core::model::{State, wrap_angle};
use pendubot_core::record::Record;
use pendubot_core::scenario::{Scenario, SwingLaw};

/// Which run a reference is: it decides its colour and its name in legends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReferenceKind {
    /// The trajectory law's reference (`swing.law = "trajectory"`).
    Trajectory,
    /// A robot's measured run (`pendubot app --record`).
    Record,
}

impl ReferenceKind {
    /// Its colour in the plots, and with [`GHOST_ALPHA`] the ghost arm's.
    pub fn rgb(self) -> [u8; 3] {
        match self {
            // Apart from the links' blue and orange and the compared run's teal.
            ReferenceKind::Trajectory => [120, 200, 60],
            ReferenceKind::Record => [200, 70, 200],
        }
    }

    /// Its short name, in the traces' legends.
    pub fn word(self) -> &'static str {
        match self {
            ReferenceKind::Trajectory => "reference",
            ReferenceKind::Record => "record",
        }
    }

    pub fn colour(self) -> egui::Color32 {
        let [r, g, b] = self.rgb();
        egui::Color32::from_rgb(r, g, b)
    }

    /// The ghost arm's colour: translucent, so that the simulated arm shows through.
    pub fn ghost_colour(self) -> [f32; 4] {
        let [r, g, b] = self.rgb().map(|c| f32::from(c) / 255.0);
        [r, g, b, GHOST_ALPHA]
    }
}

/// The ghost arm's opacity.
const GHOST_ALPHA: f32 = 0.45;

/// A run as times and states (our coordinates), times from 0 at its start.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    pub kind: ReferenceKind,
    /// Its name in legends: "reference" or the record's file name.
    pub name: String,
    t: Vec<f64>,
    x: Vec<State>,
    /// Link 2's path in the phase plot, (q2 wrapped, dq2) at every sample: made once,
    /// not on every frame.
    phase: Vec<[f64; 2]>,
}

impl Reference {
    /// The reference of `scenario`'s trajectory law, when its swing-up is one and its
    /// trajectory reads (the scenario's own check reports a trajectory that does not).
    pub fn of_scenario(scenario: &Scenario) -> Option<Reference> {
        if scenario.swing.law != SwingLaw::Trajectory {
            return None;
        }
        let traj = scenario.trajectory().ok()?;
        let t0 = traj.t.first().copied().unwrap_or(0.0);
        Some(Reference::new(
            ReferenceKind::Trajectory,
            "reference".to_string(),
            traj.t.iter().map(|t| t - t0).collect(),
            traj.x,
        ))
    }

    /// `record`'s measured run, named `name`, its clock from 0 at its first sample.
    pub fn of_record(record: &Record, name: String) -> Reference {
        let t0 = record.samples.first().map_or(0.0, |s| s.t);
        Reference::new(
            ReferenceKind::Record,
            name,
            record.samples.iter().map(|s| s.t - t0).collect(),
            record.samples.iter().map(|s| s.state).collect(),
        )
    }

    fn new(kind: ReferenceKind, name: String, t: Vec<f64>, x: Vec<State>) -> Reference {
        let phase = x.iter().map(|x| [wrap_angle(x.q2), x.dq2]).collect();
        Reference {
            kind,
            name,
            t,
            x,
            phase,
        }
    }

    /// The run's state at time `t`, linear between its samples; `None` before its
    /// start and after its end (the ghost leaves once the run it shows has ended).
    pub fn at(&self, t: f64) -> Option<State> {
        let (&first, &last) = (self.t.first()?, self.t.last()?);
        if !(first..=last).contains(&t) {
            return None;
        }
        if self.t.len() == 1 {
            return self.x.first().copied();
        }
        let i = self.t.partition_point(|&ti| ti <= t).clamp(1, self.t.len() - 1);
        let (t0, t1) = (self.t[i - 1], self.t[i]);
        let (a, b) = (self.x[i - 1], self.x[i]);
        let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
        let lerp = |p: f64, q: f64| p + w * (q - p);
        Some(State {
            q1: lerp(a.q1, b.q1),
            q2: lerp(a.q2, b.q2),
            dq1: lerp(a.dq1, b.dq1),
            dq2: lerp(a.dq2, b.dq2),
        })
    }

    /// The run's end, s from its start.
    pub fn end(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }

    /// Link 2's path in the phase plot: (q2 wrapped, dq2) at every sample.
    pub(crate) fn phase_path(&self) -> &[[f64; 2]] {
        &self.phase
    }

    /// (t, q) of the samples between `from` and `to`, `q` picking the coordinate.
    pub(crate) fn series(&self, from: f64, to: f64, q: impl Fn(&State) -> f64) -> Vec<[f64; 2]> {
        self.t
            .iter()
            .zip(&self.x)
            .filter(|(t, _)| (from..=to).contains(*t))
            .map(|(t, x)| [*t, q(x)])
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pendubot_core::record::{Format, RecordSample};

    fn record(times: &[f64]) -> Record {
        Record {
            origin: "test".to_string(),
            format: Format::Platform,
            samples: times
                .iter()
                .map(|&t| RecordSample {
                    t,
                    state: State {
                        q1: t,
                        q2: -2.0 * t,
                        dq1: 1.0,
                        dq2: -2.0,
                    },
                    tau_measured: 0.0,
                    tau_commanded: 0.0,
                    tau_elbow: 0.0,
                })
                .collect(),
        }
    }

    #[test]
    fn a_record_is_read_from_its_start_and_interpolated_between_samples() {
        let r = Reference::of_record(&record(&[10.0, 10.5, 11.0]), "run".to_string());
        assert_eq!(r.end(), 1.0);
        let x = r.at(0.25).expect("inside the run");
        assert!((x.q1 - 10.25).abs() < 1e-12 && (x.q2 + 20.5).abs() < 1e-12, "{x:?}");
        assert_eq!(r.at(1.0).map(|x| x.q1), Some(11.0));
        assert_eq!(r.at(0.0).map(|x| x.q1), Some(10.0));
        assert_eq!(r.at(-0.01), None);
        assert_eq!(r.at(1.01), None);
        assert_eq!(r.series(0.4, 2.0, |x| x.q1), vec![[0.5, 10.5], [1.0, 11.0]]);
    }

    #[test]
    fn only_a_trajectory_law_has_a_reference_and_it_starts_where_its_file_does() {
        let energy = Scenario::preset("dfki-pendubot").expect("preset");
        assert_eq!(Reference::of_scenario(&energy), None);
        let tracked = Scenario::preset("dfki-tvlqr").expect("preset");
        let r = Reference::of_scenario(&tracked).expect("a trajectory");
        let traj = tracked.trajectory().expect("it reads");
        assert_eq!(r.kind, ReferenceKind::Trajectory);
        assert_eq!(r.at(0.0), traj.x.first().copied());
        assert!((r.end() - (traj.end() - traj.t[0])).abs() < 1e-12);
    }
}
