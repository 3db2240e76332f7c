//! A robot's measured run (or one of our own simulations) as a list of samples in our
//! coordinates, and what is done with it: [`replay`] our plant from every measured
//! state under the recorded torque, and [`identify`] the plant's parameters from it
//! by least squares.

mod identify;
mod load;
mod replay;
mod smooth;

pub use identify::{
    Estimate, IDENTIFIABLE, Identified, IdentifyError, IdentifyOptions, Speeds, identifiable_values, identify,
    scenario_with_plant,
};
pub use load::{Format, RecordError};
pub use replay::{HorizonError, OverlayPoint, ReplayError, ReplayOptions, ReplayReport, replay};
pub use smooth::{Filtered, Smoothed, Smoother, filter, lowpass, smooth};

use crate::model::State;

/// One measured instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordSample {
    /// Time, s.
    pub t: f64,
    /// The measured state, in our coordinates (q1 from the horizontal).
    pub state: State,
    /// The torque measured at the shoulder, held from this sample to the next, N m.
    pub tau_measured: f64,
    /// The torque the controller commanded, held from this sample to the next, N m.
    pub tau_commanded: f64,
    /// The torque commanded at the elbow, held to the next sample, N m: the DFKI
    /// robot has a motor there that its controller uses to cancel the elbow's
    /// friction (its `tau_con2`); 0 where a record has none, as on a pendubot proper.
    pub tau_elbow: f64,
}

/// Which of a record's torques drives a replay or an identification.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TorqueSource {
    /// The torque the robot measured at its shoulder (the motor's current).
    #[default]
    Measured,
    /// The torque its controller commanded.
    Commanded,
}

impl TorqueSource {
    /// The words the command line takes.
    pub const NAMES: [&'static str; 2] = ["measured", "commanded"];

    /// The source named `word` (see [`Self::NAMES`]).
    pub fn from_name(word: &str) -> Option<Self> {
        match word {
            "measured" => Some(Self::Measured),
            "commanded" => Some(Self::Commanded),
            _ => None,
        }
    }

    /// This source's torque in `s`.
    pub fn of(self, s: &RecordSample) -> f64 {
        match self {
            Self::Measured => s.tau_measured,
            Self::Commanded => s.tau_commanded,
        }
    }
}

/// A run: its samples in time order (strictly increasing times, at least two).
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// Where it came from, for messages.
    pub origin: String,
    /// The file's layout.
    pub format: Format,
    /// The samples.
    pub samples: Vec<RecordSample>,
}

impl Record {
    /// The run's length, s.
    pub fn duration(&self) -> f64 {
        match (self.samples.first(), self.samples.last()) {
            (Some(a), Some(b)) => b.t - a.t,
            _ => 0.0,
        }
    }

    /// The mean sampling rate, Hz.
    pub fn rate(&self) -> f64 {
        (self.samples.len().saturating_sub(1)) as f64 / self.duration()
    }
}
