//! The typed keys of a scenario: one table that knows, for every dotted key of a file
//! (`gains.ke`, `initial.q1`, ...), its name, meaning, unit, kind and valid range, and
//! reads and writes it on a [`Scenario`]. `--set`, `basin --x/--y`, the units on map
//! axes, the key lists in error messages and the README's key table all come from it.

use std::fmt;

use serde::Deserialize;
use thiserror::Error;

use super::{BalanceLaw, Scenario, SwingLaw};

/// A closed or half-open interval of valid values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub min: f64,
    pub max: f64,
    /// `min` itself is not valid (`(0, max]`).
    pub min_open: bool,
}

impl Range {
    const fn closed(min: f64, max: f64) -> Range {
        Range {
            min,
            max,
            min_open: false,
        }
    }

    /// Positive: `(0, max]`.
    const fn positive(max: f64) -> Range {
        Range {
            min: 0.0,
            max,
            min_open: true,
        }
    }

    pub fn contains(&self, v: f64) -> bool {
        let above = if self.min_open { v > self.min } else { v >= self.min };
        above && v <= self.max
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let open = if self.min_open { "(" } else { "[" };
        write!(f, "{open}{}, {}]", short(self.min), short(self.max))
    }
}

/// A number as short text: the shorter of plain and exponent notation (plain on a tie).
pub fn short(v: f64) -> String {
    let (plain, exp) = (format!("{v}"), format!("{v:e}"));
    if exp.len() < plain.len() { exp } else { plain }
}

/// What a key holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    /// A finite number in the range.
    Number(Range),
    /// One of these words (written bare, `--set swing.law=pfl`, or quoted).
    Word(&'static [&'static str]),
    /// Free text on one line.
    Text,
}

/// A key's value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Number(f64),
    /// An optional number that is not given (the `[params]` keys).
    Unset,
    Word(&'static str),
    Text(String),
}

/// A bad key or value. The messages leave out the value: the caller shows it once.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum KeyError {
    #[error("unknown key '{}'; the keys are: {}", .0, names(Key::ALL.iter().copied()))]
    Unknown(String),
    #[error("unknown key '{}'; the numeric keys are: {}", .0, names(Key::numeric()))]
    UnknownNumber(String),
    #[error("{} is {} and cannot be swept; the numeric keys are: {}", .0, .0.kind_text(), names(Key::numeric()))]
    NotNumeric(Key),
    #[error("not a number; {} is a number in {}", .0, .0.range_text())]
    NotANumber(Key),
    #[error("not a finite number; {} must be in {}", .0, .0.range_text())]
    NotFinite(Key),
    #[error("out of range; {} must be in {}", .0, .0.range_text())]
    OutOfRange(Key),
    #[error("{} is {}", .0, .0.kind_text())]
    UnknownWord(Key),
    #[error("a value is one TOML value on one line (a number, a quoted string, or a word); {} is {}", .0, .0.kind_text())]
    NotOneValue(Key),
}

fn names(keys: impl Iterator<Item = Key>) -> String {
    keys.map(Key::name).collect::<Vec<_>>().join(", ")
}

/// How a key's field on [`Scenario`] reads and writes a [`Value`].
trait Field {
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
            Value::Word(_) | Value::Text(_) => {}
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
pub trait Word: Copy + Sized + 'static {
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
    const ALL: &'static [Self] = &[SwingLaw::Energy, SwingLaw::Pfl];
    const NAMES: &'static [&'static str] = &["energy", "pfl"];
    fn name(self) -> &'static str {
        match self {
            SwingLaw::Energy => "energy",
            SwingLaw::Pfl => "pfl",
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

/// A key's row of the table.
#[derive(Debug, Clone, Copy)]
struct Spec {
    name: &'static str,
    unit: &'static str,
    kind: Kind,
    meaning: &'static str,
}

const ANGLE: Range = Range::closed(-1e3, 1e3);
const SPEED: Range = Range::closed(-1e4, 1e4);
const GAIN: Range = Range::positive(1e6);
const THETA: Range = Range::closed(1e-6, 1e3);
const MASS: Range = Range::closed(1e-6, 1e3);
const LENGTH: Range = Range::closed(1e-3, 1e2);
const WEIGHT: Range = Range::closed(0.0, 1e6);

/// The table: `Variant => "name", [field path on Scenario], "unit", kind, "meaning";`.
macro_rules! keys {
    ($( $variant:ident => $name:literal, [$($path:ident).+], $unit:literal, $kind:expr, $meaning:literal; )*) => {
        /// Every dotted key of a scenario file.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Key { $($variant),* }

        impl Key {
            /// Every key, in the order of a file.
            pub const ALL: &'static [Key] = &[$(Key::$variant),*];

            fn spec(self) -> Spec {
                match self {
                    $(Key::$variant => Spec { name: $name, unit: $unit, kind: $kind, meaning: $meaning }),*
                }
            }

            fn field(self, s: &Scenario) -> &dyn Field {
                match self {
                    $(Key::$variant => &s$(.$path)+),*
                }
            }

            fn field_mut(self, s: &mut Scenario) -> &mut dyn Field {
                match self {
                    $(Key::$variant => &mut s$(.$path)+),*
                }
            }
        }
    };
}

keys! {
    Name => "name", [name], "", Kind::Text, "the scenario's name";
    Description => "description", [description], "", Kind::Text, "one line saying what it shows";
    Theta1 => "params.theta1", [params.theta1], "kg m^2", Kind::Number(THETA), "theta1 = m1 lc1^2 + m2 l1^2 + I1 of (5.1) (default: the book's 0.034)";
    Theta2 => "params.theta2", [params.theta2], "kg m^2", Kind::Number(THETA), "theta2 = m2 lc2^2 + I2 (default 0.0125)";
    Theta3 => "params.theta3", [params.theta3], "kg m^2", Kind::Number(THETA), "theta3 = m2 l1 lc2 (default 0.01); theta1 theta2 > theta3^2";
    Theta4 => "params.theta4", [params.theta4], "kg m", Kind::Number(THETA), "theta4 = m1 lc1 + m2 l1 (default 0.215)";
    Theta5 => "params.theta5", [params.theta5], "kg m", Kind::Number(THETA), "theta5 = m2 lc2 (default 0.073)";
    G => "params.g", [params.g], "m/s^2", Kind::Number(Range::positive(1e3)), "gravity (default 9.81)";
    M1 => "params.m1", [params.m1], "kg", Kind::Number(MASS), "physical form (all of m1, m2, l1, l2, lc1, lc2, i1, i2, instead of the thetas): mass of link 1";
    M2 => "params.m2", [params.m2], "kg", Kind::Number(MASS), "physical form: mass of link 2";
    L1 => "params.l1", [params.l1], "m", Kind::Number(LENGTH), "length of link 1 (with thetas: for drawing only, default theta3/theta5)";
    L2 => "params.l2", [params.l2], "m", Kind::Number(LENGTH), "length of link 2 (with thetas: for drawing only, default 1.5 theta2/theta5)";
    Lc1 => "params.lc1", [params.lc1], "m", Kind::Number(Range::closed(0.0, 1e2)), "physical form: shoulder to link 1's centre of mass, at most l1";
    Lc2 => "params.lc2", [params.lc2], "m", Kind::Number(LENGTH), "physical form: elbow to link 2's centre of mass, at most l2";
    I1 => "params.i1", [params.i1], "kg m^2", Kind::Number(MASS), "physical form: inertia of link 1 about its centre of mass";
    I2 => "params.i2", [params.i2], "kg m^2", Kind::Number(MASS), "physical form: inertia of link 2 about its centre of mass";
    FrictionShoulder => "friction.shoulder", [friction.shoulder], "N m s/rad", Kind::Number(Range::closed(0.0, 1e3)), "viscous friction at the shoulder (default 0)";
    FrictionElbow => "friction.elbow", [friction.elbow], "N m s/rad", Kind::Number(Range::closed(0.0, 1e3)), "viscous friction at the elbow (default 0)";
    GainsKp => "gains.kp", [gains.kp], "", Kind::Number(GAIN), "kP of the swing-up law (5.21)";
    GainsKd => "gains.kd", [gains.kd], "", Kind::Number(GAIN), "kD of (5.21)";
    GainsKe => "gains.ke", [gains.ke], "", Kind::Number(GAIN), "kE of (5.21)";
    InitialQ1 => "initial.q1", [initial.q1], "rad", Kind::Number(ANGLE), "initial angle of link 1 from the horizontal";
    InitialDq1 => "initial.dq1", [initial.dq1], "rad/s", Kind::Number(SPEED), "initial speed of link 1";
    InitialQ2 => "initial.q2", [initial.q2], "rad", Kind::Number(ANGLE), "initial angle of link 2 relative to link 1";
    InitialDq2 => "initial.dq2", [initial.dq2], "rad/s", Kind::Number(SPEED), "initial speed of link 2";
    SwingLaw => "swing.law", [swing.law], "", Kind::Word(SwingLaw::NAMES), "the swing-up law: energy (5.33) or pfl (Spong and Block)";
    SwingPflKp => "swing.pfl_kp", [swing.pfl_kp], "1/s^2", Kind::Number(GAIN), "PFL outer-loop stiffness (default 75)";
    SwingPflKd => "swing.pfl_kd", [swing.pfl_kd], "1/s", Kind::Number(WEIGHT), "PFL outer-loop damping (default 10)";
    SwitchQ1 => "switch.q1", [switch.q1], "rad", Kind::Number(Range::positive(1e3)), "switching box: half-width around q1 = pi/2 (default 0.2)";
    SwitchDq1 => "switch.dq1", [switch.dq1], "rad/s", Kind::Number(Range::positive(1e4)), "switching box: half-width around dq1 = 0 (default 0.2)";
    SwitchQ2 => "switch.q2", [switch.q2], "rad", Kind::Number(Range::positive(1e3)), "switching box: half-width around q2 = 0, q2 wrapped into (-pi, pi] (default 0.3)";
    SwitchDq2 => "switch.dq2", [switch.dq2], "rad/s", Kind::Number(Range::positive(1e4)), "switching box: half-width around dq2 = 0 (default 0.2)";
    SwitchLyapunovLevel => "switch.lyapunov_level", [switch.lyapunov_level], "", Kind::Number(Range::closed(0.0, 1e12)), "also require e'Pe <= level for the balancer's Lyapunov matrix P (0: off)";
    BalanceLaw => "balance.law", [balance.law], "", Kind::Word(BalanceLaw::NAMES), "the balancer: riccati (LQR), book (the book's K) or none";
    BalanceQ1 => "balance.q1", [balance.q1], "", Kind::Number(WEIGHT), "LQR weight Q11 on q1 - pi/2 (default 1)";
    BalanceDq1 => "balance.dq1", [balance.dq1], "", Kind::Number(WEIGHT), "LQR weight Q22 on dq1 (default 1)";
    BalanceQ2 => "balance.q2", [balance.q2], "", Kind::Number(WEIGHT), "LQR weight Q33 on q2 (default 1)";
    BalanceDq2 => "balance.dq2", [balance.dq2], "", Kind::Number(WEIGHT), "LQR weight Q44 on dq2 (default 1)";
    BalanceR => "balance.r", [balance.r], "", Kind::Number(Range::closed(1e-6, 1e6)), "LQR weight R on the torque (default 1)";
    ActuatorTorqueLimit => "actuator.torque_limit", [actuator.torque_limit], "N m", Kind::Number(Range::closed(0.0, 1e6)), "torque saturation (0: none)";
    SimDt => "sim.dt", [sim.dt], "s", Kind::Number(Range::closed(1e-9, 0.05)), "RK4 step (default 0.001)";
    SimDuration => "sim.duration", [sim.duration], "s", Kind::Number(Range::closed(0.0, 1e12)), "simulated time (default 300); the commands also limit the number of steps";
    SimControlPeriod => "sim.control_period", [sim.control_period], "s", Kind::Number(Range::closed(0.0, 10.0)), "zero-order hold of the control, a whole multiple of sim.dt (0: continuous feedback at every RK stage)";
}

impl fmt::Display for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl Key {
    /// The dotted name, as in a file.
    pub fn name(self) -> &'static str {
        self.spec().name
    }

    /// One line saying what it is.
    pub fn meaning(self) -> &'static str {
        self.spec().meaning
    }

    /// The unit (None for the dimensionless and for words and text).
    pub fn unit(self) -> Option<&'static str> {
        let u = self.spec().unit;
        (!u.is_empty()).then_some(u)
    }

    pub fn kind(self) -> Kind {
        self.spec().kind
    }

    /// The valid range of a numeric key.
    pub fn range(self) -> Option<Range> {
        match self.kind() {
            Kind::Number(r) => Some(r),
            Kind::Word(_) | Kind::Text => None,
        }
    }

    /// The numeric keys (those a map can sweep).
    pub fn numeric() -> impl Iterator<Item = Key> {
        Key::ALL.iter().copied().filter(|k| k.range().is_some())
    }

    /// The key of a dotted name.
    pub fn from_name(name: &str) -> Result<Key, KeyError> {
        let name = name.trim();
        Key::ALL
            .iter()
            .copied()
            .find(|k| k.name() == name)
            .ok_or_else(|| KeyError::Unknown(name.to_string()))
    }

    /// The numeric key of a dotted name.
    pub fn number_from_name(name: &str) -> Result<Key, KeyError> {
        match Key::from_name(name) {
            Ok(k) if k.range().is_some() => Ok(k),
            Ok(k) => Err(KeyError::NotNumeric(k)),
            Err(_) => Err(KeyError::UnknownNumber(name.trim().to_string())),
        }
    }

    /// The range with the unit, e.g. `[1e-9, 0.05] s`.
    fn range_text(self) -> String {
        match (self.range(), self.unit()) {
            (Some(r), Some(u)) => format!("{r} {u}"),
            (Some(r), None) => r.to_string(),
            (None, _) => self.kind_text(),
        }
    }

    /// What the key takes, in words.
    fn kind_text(self) -> String {
        match self.kind() {
            Kind::Number(_) => format!("a number in {}", self.range_text()),
            Kind::Word(words) => format!("one of {}", words.join(", ")),
            Kind::Text => "text".to_string(),
        }
    }

    /// Checks a number against the key's range (a word or text key takes no number).
    pub fn check(self, v: f64) -> Result<f64, KeyError> {
        let Some(range) = self.range() else {
            return Err(KeyError::NotNumeric(self));
        };
        if !v.is_finite() {
            Err(KeyError::NotFinite(self))
        } else if !range.contains(v) {
            Err(KeyError::OutOfRange(self))
        } else {
            Ok(v)
        }
    }

    /// Parses one value for this key: a number (TOML, or any float Rust reads), a word
    /// (bare or quoted), or text (quoted, or bare to the end of the line).
    pub fn parse(self, text: &str) -> Result<Value, KeyError> {
        let text = text.trim();
        if text.chars().any(char::is_control) {
            return Err(KeyError::NotOneValue(self));
        }
        let toml_value = one_toml_value(text);
        match self.kind() {
            Kind::Number(_) => {
                let number = match toml_value {
                    Some(toml::Value::Integer(i)) => Some(i as f64),
                    Some(toml::Value::Float(f)) => Some(f),
                    Some(_) => None,
                    // What TOML refuses but is still a number, e.g. 1e400 (too large).
                    None => text.parse::<f64>().ok(),
                };
                let v = number.ok_or(KeyError::NotANumber(self))?;
                Ok(Value::Number(self.check(v)?))
            }
            Kind::Word(words) => {
                let word = match &toml_value {
                    Some(toml::Value::String(s)) => s.as_str(),
                    _ => text,
                };
                words
                    .iter()
                    .find(|w| **w == word)
                    .map(|w| Value::Word(w))
                    .ok_or(KeyError::UnknownWord(self))
            }
            Kind::Text => Ok(Value::Text(match toml_value {
                Some(toml::Value::String(s)) => s,
                _ => text.to_string(),
            })),
        }
    }

    /// The key's value on a scenario.
    pub fn get(self, s: &Scenario) -> Value {
        self.field(s).value()
    }

    /// The key's number on a scenario (None for a word, text, or an unset parameter).
    pub fn number(self, s: &Scenario) -> Option<f64> {
        match self.get(s) {
            Value::Number(v) => Some(v),
            Value::Unset | Value::Word(_) | Value::Text(_) => None,
        }
    }

    /// Checks a value against the key's kind and range and stores it. Nothing else is
    /// validated here: [`Scenario::setup`] checks the whole scenario, once, after all
    /// changes. Setting one of the physical parameters of a scenario given in thetas
    /// switches `[params]` to the physical form (the thetas go), and setting a theta
    /// does the reverse; each form is then complete or refused by `setup`.
    pub fn set(self, s: &mut Scenario, v: Value) -> Result<(), KeyError> {
        let v = match (self.kind(), v) {
            (Kind::Number(_), Value::Number(x)) => Value::Number(self.check(x)?),
            (Kind::Number(_), Value::Unset) if self.is_param() => Value::Unset,
            (Kind::Word(words), Value::Word(w)) if words.contains(&w) => Value::Word(w),
            (Kind::Text, Value::Text(t)) if !t.chars().any(char::is_control) => Value::Text(t),
            (Kind::Number(_), _) => return Err(KeyError::NotANumber(self)),
            (Kind::Word(_), _) => return Err(KeyError::UnknownWord(self)),
            (Kind::Text, _) => return Err(KeyError::NotOneValue(self)),
        };
        let p = &mut s.params;
        if matches!(v, Value::Number(_)) {
            if self.is_physical_only() {
                [p.theta1, p.theta2, p.theta3, p.theta4, p.theta5] = [None; 5];
            } else if self.is_theta() {
                [p.m1, p.m2, p.lc1, p.lc2, p.i1, p.i2] = [None; 6];
            }
        }
        self.field_mut(s).store(v);
        Ok(())
    }

    /// One of `params.*`, all optional.
    fn is_param(self) -> bool {
        self.is_theta() || self.is_physical_only() || matches!(self, Key::G | Key::L1 | Key::L2)
    }

    fn is_theta(self) -> bool {
        matches!(
            self,
            Key::Theta1 | Key::Theta2 | Key::Theta3 | Key::Theta4 | Key::Theta5
        )
    }

    /// The keys only the physical form of `[params]` has.
    fn is_physical_only(self) -> bool {
        matches!(self, Key::M1 | Key::M2 | Key::Lc1 | Key::Lc2 | Key::I1 | Key::I2)
    }

    /// One of `initial.*`.
    pub fn is_initial(self) -> bool {
        matches!(
            self,
            Key::InitialQ1 | Key::InitialDq1 | Key::InitialQ2 | Key::InitialDq2
        )
    }

    /// One of the swing-up gains `gains.*`.
    pub fn is_gain(self) -> bool {
        matches!(self, Key::GainsKp | Key::GainsKd | Key::GainsKe)
    }

    /// The README's table of every key: name, unit, valid values, meaning.
    pub fn markdown_table() -> String {
        let mut t = String::from("| key | unit | valid values | meaning |\n|---|---|---|---|\n");
        for k in Key::ALL {
            let values = match k.kind() {
                Kind::Number(r) => r.to_string(),
                Kind::Word(words) => words.iter().map(|w| format!("`{w}`")).collect::<Vec<_>>().join(", "),
                Kind::Text => "text".to_string(),
            };
            t.push_str(&format!(
                "| `{}` | {} | {values} | {} |\n",
                k.name(),
                k.unit().unwrap_or(""),
                k.meaning()
            ));
        }
        t
    }
}

/// The text as exactly one TOML value, or None (a bare word, text, or anything that is
/// not a single value: `7\n[sim]` is refused before this, `7, x = 1` here).
fn one_toml_value(text: &str) -> Option<toml::Value> {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct One {
        v: toml::Value,
    }
    toml::from_str::<One>(&format!("v = {text}")).ok().map(|one| one.v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_has_a_distinct_name_and_reads_back_what_is_set() {
        let mut names: Vec<&str> = Key::ALL.iter().map(|k| k.name()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), Key::ALL.len());
        for &k in Key::ALL {
            let mut s = Scenario::default();
            let v = match k.kind() {
                Kind::Number(r) => Value::Number(if r.min_open { r.max } else { r.min }),
                Kind::Word(words) => Value::Word(words[words.len() - 1]),
                Kind::Text => Value::Text("a b = c".to_string()),
            };
            k.set(&mut s, v.clone()).expect("a valid value");
            assert_eq!(k.get(&s), v, "{k}");
            assert_eq!(Key::from_name(k.name()), Ok(k));
        }
    }

    #[test]
    fn words_are_the_file_format_words() {
        for law in SwingLaw::ALL {
            let text = toml::Value::try_from(law).expect("serializes");
            assert_eq!(text.as_str(), Some(law.name()));
        }
        for law in BalanceLaw::ALL {
            let text = toml::Value::try_from(law).expect("serializes");
            assert_eq!(text.as_str(), Some(law.name()));
        }
        let names: Vec<&str> = SwingLaw::ALL.iter().map(|l| l.name()).collect();
        assert_eq!(names, SwingLaw::NAMES);
        let names: Vec<&str> = BalanceLaw::ALL.iter().map(|l| l.name()).collect();
        assert_eq!(names, BalanceLaw::NAMES);
    }

    #[test]
    fn values_are_one_value_in_range() {
        let k = Key::GainsKe;
        assert_eq!(k.parse("32"), Ok(Value::Number(32.0)));
        assert_eq!(k.parse(" 1.5e1 "), Ok(Value::Number(15.0)));
        assert_eq!(k.parse("1e308"), Err(KeyError::OutOfRange(k)));
        assert_eq!(k.parse("1e400"), Err(KeyError::NotFinite(k)));
        assert_eq!(k.parse("nan"), Err(KeyError::NotFinite(k)));
        assert_eq!(k.parse("0"), Err(KeyError::OutOfRange(k)));
        assert_eq!(k.parse("abc"), Err(KeyError::NotANumber(k)));
        assert_eq!(k.parse("\"5\""), Err(KeyError::NotANumber(k)));
        assert_eq!(k.parse("7\n[sim]\nduration = 5"), Err(KeyError::NotOneValue(k)));
        assert_eq!(k.parse("7, x = 5"), Err(KeyError::NotANumber(k)));
        assert_eq!(Key::SwingLaw.parse("pfl"), Ok(Value::Word("pfl")));
        assert_eq!(Key::SwingLaw.parse("\"pfl\""), Ok(Value::Word("pfl")));
        assert_eq!(Key::SwingLaw.parse("pdl"), Err(KeyError::UnknownWord(Key::SwingLaw)));
        assert_eq!(Key::Name.parse("\"a b\""), Ok(Value::Text("a b".into())));
        assert_eq!(
            Key::Description.parse("swings up = fast"),
            Ok(Value::Text("swings up = fast".into()))
        );
    }

    #[test]
    fn messages_name_the_range_and_the_unit() {
        assert_eq!(
            KeyError::OutOfRange(Key::GainsKe).to_string(),
            "out of range; gains.ke must be in (0, 1e6]"
        );
        assert_eq!(
            KeyError::OutOfRange(Key::SimDt).to_string(),
            "out of range; sim.dt must be in [1e-9, 0.05] s"
        );
        assert_eq!(
            KeyError::NotFinite(Key::GainsKp).to_string(),
            "not a finite number; gains.kp must be in (0, 1e6]"
        );
        let unknown = KeyError::Unknown("gains.kx".into()).to_string();
        assert!(
            unknown.starts_with("unknown key 'gains.kx'; the keys are: name, description, params.theta1"),
            "{unknown}"
        );
        assert!(unknown.ends_with("sim.control_period"), "{unknown}");
        assert_eq!(
            KeyError::UnknownWord(Key::BalanceLaw).to_string(),
            "balance.law is one of riccati, book, none"
        );
    }

    #[test]
    fn a_physical_parameter_switches_params_to_the_physical_form() {
        let mut s = Scenario::preset("book-sim").expect("preset");
        Key::M1.set(&mut s, Value::Number(0.5)).expect("m1");
        assert_eq!((s.params.theta1, s.params.m1), (None, Some(0.5)));
        Key::Theta1.set(&mut s, Value::Number(0.03)).expect("theta1");
        assert_eq!((s.params.theta1, s.params.m1), (Some(0.03), None));
    }
}
