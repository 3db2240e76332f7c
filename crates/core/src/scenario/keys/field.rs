//! How the keys read and write the fields of a scenario, and the words of a file.

use super::Value;
use crate::scenario::{
    BalanceLaw, InertiaAbout, JointWord, LevelMatrix, PulseSection, SpeedWord, SwingLaw, TrackingGains,
};

/// How a key's field on [`Scenario`] reads and writes a [`Value`].
pub(super) trait Field {
    fn value(&self) -> Value;
    /// Stores a value already checked against the key's kind.
    fn store(&mut self, v: Value);
}

impl Field for f64 {
    fn value(&self) -> Value {
        Value::Number(*self)
    }
    fn store(&mut self, v: Value) {
        if let Value::Number(x) = v {
            *self = x;
        }
    }
}

impl Field for Option<f64> {
    fn value(&self) -> Value {
        self.map_or(Value::Unset, Value::Number)
    }
    fn store(&mut self, v: Value) {
        match v {
            Value::Number(x) => *self = Some(x),
            Value::Unset => *self = None,
            Value::Word(_) | Value::Text(_) | Value::Flag(_) | Value::Pulses(_) => {}
        }
    }
}

impl Field for bool {
    fn value(&self) -> Value {
        Value::Flag(*self)
    }
    fn store(&mut self, v: Value) {
        if let Value::Flag(b) = v {
            *self = b;
        }
    }
}

impl Field for Vec<PulseSection> {
    fn value(&self) -> Value {
        Value::Pulses(self.clone())
    }
    fn store(&mut self, v: Value) {
        if let Value::Pulses(p) = v {
            *self = p;
        }
    }
}

impl Field for String {
    fn value(&self) -> Value {
        Value::Text(self.clone())
    }
    fn store(&mut self, v: Value) {
        if let Value::Text(t) = v {
            *self = t;
        }
    }
}

/// An enumerated word of a file (`swing.law`, `balance.law`).
pub(crate) trait Word: Copy + Sized + 'static {
    const ALL: &'static [Self];
    const NAMES: &'static [&'static str];
    fn name(self) -> &'static str;
}

impl<W: Word> Field for W {
    fn value(&self) -> Value {
        Value::Word(self.name())
    }
    fn store(&mut self, v: Value) {
        if let Value::Word(w) = v
            && let Some(found) = W::ALL.iter().find(|x| x.name() == w)
        {
            *self = *found;
        }
    }
}

impl Word for SwingLaw {
    const ALL: &'static [Self] = &[
        SwingLaw::Energy,
        SwingLaw::Pfl,
        SwingLaw::PflEnergy,
        SwingLaw::Trajectory,
        SwingLaw::None,
    ];
    const NAMES: &'static [&'static str] = &["energy", "pfl", "pfl-energy", "trajectory", "none"];
    fn name(self) -> &'static str {
        match self {
            SwingLaw::Energy => "energy",
            SwingLaw::Pfl => "pfl",
            SwingLaw::PflEnergy => "pfl-energy",
            SwingLaw::Trajectory => "trajectory",
            SwingLaw::None => "none",
        }
    }
}

impl Word for TrackingGains {
    const ALL: &'static [Self] = &[TrackingGains::Tvlqr, TrackingGains::File];
    const NAMES: &'static [&'static str] = &["tvlqr", "file"];
    fn name(self) -> &'static str {
        match self {
            TrackingGains::Tvlqr => "tvlqr",
            TrackingGains::File => "file",
        }
    }
}

impl Word for LevelMatrix {
    const ALL: &'static [Self] = &[LevelMatrix::Lyapunov, LevelMatrix::Riccati];
    const NAMES: &'static [&'static str] = &["lyapunov", "riccati"];
    fn name(self) -> &'static str {
        match self {
            LevelMatrix::Lyapunov => "lyapunov",
            LevelMatrix::Riccati => "riccati",
        }
    }
}

impl Word for BalanceLaw {
    const ALL: &'static [Self] = &[BalanceLaw::Riccati, BalanceLaw::Book, BalanceLaw::None];
    const NAMES: &'static [&'static str] = &["riccati", "book", "none"];
    fn name(self) -> &'static str {
        match self {
            BalanceLaw::Riccati => "riccati",
            BalanceLaw::Book => "book",
            BalanceLaw::None => "none",
        }
    }
}

impl Word for InertiaAbout {
    const ALL: &'static [Self] = &[InertiaAbout::Com, InertiaAbout::Joint];
    const NAMES: &'static [&'static str] = &["com", "joint"];
    fn name(self) -> &'static str {
        match self {
            InertiaAbout::Com => "com",
            InertiaAbout::Joint => "joint",
        }
    }
}

impl Word for SpeedWord {
    const ALL: &'static [Self] = &[SpeedWord::Measured, SpeedWord::Difference];
    const NAMES: &'static [&'static str] = &["measured", "difference"];
    fn name(self) -> &'static str {
        match self {
            SpeedWord::Measured => "measured",
            SpeedWord::Difference => "difference",
        }
    }
}

impl Word for JointWord {
    const ALL: &'static [Self] = &[JointWord::Shoulder, JointWord::Elbow];
    const NAMES: &'static [&'static str] = &["shoulder", "elbow"];
    fn name(self) -> &'static str {
        match self {
            JointWord::Shoulder => "shoulder",
            JointWord::Elbow => "elbow",
        }
    }
}
