//! The typed keys of a scenario: one table that knows, for every dotted key of a file
//! (`gains.ke`, `initial.q1`, ...), its name, meaning, unit, kind and valid range, and
//! reads and writes it on a [`Scenario`]. `--set`, `basin --x/--y`, the units on map
//! axes, the key lists in error messages and the key table of docs/scenarios.md all
//! come from it.

use std::fmt;

use serde::Deserialize;
use thiserror::Error;

mod field;

use field::Field;
pub(crate) use field::Word;

use super::{BalanceLaw, InertiaAbout, LevelMatrix, PulseSection, Scenario, SpeedWord, SwingLaw, TrackingGains};

/// A closed or half-open interval of valid values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// The smallest valid value (itself excluded when `min_open`).
    pub min: f64,
    /// The largest valid value.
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

    /// Whether `v` lies in the range.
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
pub(crate) fn short(v: f64) -> String {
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
    /// `true` or `false`.
    Flag,
    /// A list of torque pulses, `[{ joint = "elbow", t = 5, width = 0.05, amplitude = 2 }]`.
    Pulses,
}

/// A key's value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A number.
    Number(f64),
    /// An optional number that is not given (the `[params]` keys).
    Unset,
    /// One of the key's words.
    Word(&'static str),
    /// Free text.
    Text(String),
    /// `true` or `false`.
    Flag(bool),
    /// Torque pulses, `[[disturbance.pulse]]`.
    Pulses(Vec<PulseSection>),
}

/// A bad key or value. The messages leave out the value: the caller shows it once.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum KeyError {
    /// No key has this name.
    #[error("unknown key '{}'; the keys are: {}", .0, names(Key::ALL.iter().copied()))]
    Unknown(String),
    /// No numeric key has this name (a map axis, a swept key).
    #[error("unknown key '{}'; the numeric keys are: {}", .0, names(Key::numeric()))]
    UnknownNumber(String),
    /// The key is not a number, so it cannot be swept.
    #[error("{} is {} and cannot be swept; the numeric keys are: {}", .0, .0.kind_text(), names(Key::numeric()))]
    NotNumeric(Key),
    /// The value is not a number.
    #[error("not a number; {} is a number in {}", .0, .0.range_text())]
    NotANumber(Key),
    /// The value is NaN or infinite.
    #[error("not a finite number; {} must be in {}", .0, .0.range_text())]
    NotFinite(Key),
    /// The value lies outside the key's range.
    #[error("out of range; {} must be in {}", .0, .0.range_text())]
    OutOfRange(Key),
    /// The value is not one of the key's words (or not a flag, not a list of pulses).
    #[error("{} is {}", .0, .0.kind_text())]
    UnknownWord(Key),
    /// The text is more than one TOML value.
    #[error("a value is one TOML value on one line (a number, a quoted string, or a word); {} is {}", .0, .0.kind_text())]
    NotOneValue(Key),
}

fn names(keys: impl Iterator<Item = Key>) -> String {
    keys.map(Key::name).collect::<Vec<_>>().join(", ")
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
const SCALE: Range = Range::closed(0.01, 100.0);
const NOISE_ANGLE: Range = Range::closed(0.0, 10.0);
const NOISE_SPEED: Range = Range::closed(0.0, 1e3);
// Either sign: a robustness protocol sweeps friction through zero (a negative value
// feeds energy in, as a model error can).
const FRICTION: Range = Range::closed(-1e3, 1e3);

/// The table: `Variant => "name", [field path on Scenario], "unit", kind, "meaning";`.
macro_rules! keys {
    ($( $variant:ident => $name:literal, [$($path:ident).+], $unit:literal, $kind:expr, $meaning:literal; )*) => {
        /// Every dotted key of a scenario file.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Key { $(#[doc = concat!("`", $name, "`: ", $meaning, ".")] $variant),* }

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
    I1 => "params.i1", [params.i1], "kg m^2", Kind::Number(MASS), "physical form: inertia of link 1 about its centre of mass (or its joint, see params.inertia_about)";
    I2 => "params.i2", [params.i2], "kg m^2", Kind::Number(MASS), "physical form: inertia of link 2 about its centre of mass (or its joint)";
    InertiaAbout => "params.inertia_about", [params.inertia_about], "", Kind::Word(InertiaAbout::NAMES), "i1, i2 are about the centres of mass (com, the default) or the joint axes (joint, as datasheets give them)";
    PlantTheta1 => "plant.theta1", [plant.theta1], "kg m^2", Kind::Number(THETA), "the simulated plant's theta1, where it differs from the controller's model params.* (default: the model's)";
    PlantTheta2 => "plant.theta2", [plant.theta2], "kg m^2", Kind::Number(THETA), "the plant's theta2 (default: the model's)";
    PlantTheta3 => "plant.theta3", [plant.theta3], "kg m^2", Kind::Number(THETA), "the plant's theta3 (default: the model's)";
    PlantTheta4 => "plant.theta4", [plant.theta4], "kg m", Kind::Number(THETA), "the plant's theta4 (default: the model's)";
    PlantTheta5 => "plant.theta5", [plant.theta5], "kg m", Kind::Number(THETA), "the plant's theta5 (default: the model's)";
    PlantG => "plant.g", [plant.g], "m/s^2", Kind::Number(Range::positive(1e3)), "the plant's gravity (default: the model's)";
    PlantM1 => "plant.m1", [plant.m1], "kg", Kind::Number(MASS), "the plant in physical form (all of m1, m2, l1, l2, lc1, lc2, i1, i2): mass of link 1";
    PlantM2 => "plant.m2", [plant.m2], "kg", Kind::Number(MASS), "the plant's mass of link 2";
    PlantL1 => "plant.l1", [plant.l1], "m", Kind::Number(LENGTH), "the plant's length of link 1 (with thetas: for drawing only)";
    PlantL2 => "plant.l2", [plant.l2], "m", Kind::Number(LENGTH), "the plant's length of link 2 (with thetas: for drawing only)";
    PlantLc1 => "plant.lc1", [plant.lc1], "m", Kind::Number(Range::closed(0.0, 1e2)), "the plant's shoulder to link 1's centre of mass";
    PlantLc2 => "plant.lc2", [plant.lc2], "m", Kind::Number(LENGTH), "the plant's elbow to link 2's centre of mass";
    PlantI1 => "plant.i1", [plant.i1], "kg m^2", Kind::Number(MASS), "the plant's inertia of link 1 (about its centre of mass or its joint, see plant.inertia_about)";
    PlantI2 => "plant.i2", [plant.i2], "kg m^2", Kind::Number(MASS), "the plant's inertia of link 2";
    PlantInertiaAbout => "plant.inertia_about", [plant.inertia_about], "", Kind::Word(InertiaAbout::NAMES), "the plant's i1, i2 are about the centres of mass (com) or the joint axes (joint)";
    PlantRotorInertia => "plant.rotor_inertia", [plant.rotor_inertia], "kg m^2", Kind::Number(Range::closed(0.0, 10.0)), "the motor's rotor inertia Ir: adds (gr^2 + 1) Ir to D11, -gr Ir to D12, gr^2 Ir to D22 (default 0)";
    PlantGearRatio => "plant.gear_ratio", [plant.gear_ratio], "", Kind::Number(Range::closed(0.0, 1e3)), "the motor's gear ratio gr (default 1)";
    PlantScaleTheta1 => "plant.scale.theta1", [plant.scale.theta1], "", Kind::Number(SCALE), "a factor on the plant's theta1 (default 1)";
    PlantScaleTheta2 => "plant.scale.theta2", [plant.scale.theta2], "", Kind::Number(SCALE), "a factor on the plant's theta2 (default 1)";
    PlantScaleTheta3 => "plant.scale.theta3", [plant.scale.theta3], "", Kind::Number(SCALE), "a factor on the plant's theta3 (default 1)";
    PlantScaleTheta4 => "plant.scale.theta4", [plant.scale.theta4], "", Kind::Number(SCALE), "a factor on the plant's theta4 (default 1)";
    PlantScaleTheta5 => "plant.scale.theta5", [plant.scale.theta5], "", Kind::Number(SCALE), "a factor on the plant's theta5 (1.1: a heavier link 2; default 1)";
    PlantSeed => "plant.seed", [plant.seed], "", Kind::Number(Range::closed(0.0, 4294967295.0)), "the seed of every noise (its integer part; default 0): the same seed, the same run";
    FrictionShoulder => "friction.shoulder", [friction.shoulder], "N m s/rad", Kind::Number(FRICTION), "viscous friction at the shoulder (default 0)";
    FrictionElbow => "friction.elbow", [friction.elbow], "N m s/rad", Kind::Number(FRICTION), "viscous friction at the elbow (default 0)";
    FrictionCoulombShoulder => "friction.coulomb_shoulder", [friction.coulomb_shoulder], "N m", Kind::Number(FRICTION), "Coulomb friction cf atan(k dq1) at the shoulder (default 0)";
    FrictionCoulombElbow => "friction.coulomb_elbow", [friction.coulomb_elbow], "N m", Kind::Number(FRICTION), "Coulomb friction cf atan(k dq2) at the elbow (default 0)";
    FrictionCoulombSteepness => "friction.coulomb_steepness", [friction.coulomb_steepness], "s/rad", Kind::Number(Range::positive(1e6)), "the steepness k of the Coulomb friction's atan(k dq) (default 100, as the DFKI platform)";
    GainsKp => "gains.kp", [gains.kp], "", Kind::Number(GAIN), "kP of the swing-up law (5.21)";
    GainsKd => "gains.kd", [gains.kd], "", Kind::Number(GAIN), "kD of (5.21)";
    GainsKe => "gains.ke", [gains.ke], "", Kind::Number(GAIN), "kE of (5.21)";
    InitialQ1 => "initial.q1", [initial.q1], "rad", Kind::Number(ANGLE), "initial angle of link 1 from the horizontal";
    InitialDq1 => "initial.dq1", [initial.dq1], "rad/s", Kind::Number(SPEED), "initial speed of link 1";
    InitialQ2 => "initial.q2", [initial.q2], "rad", Kind::Number(ANGLE), "initial angle of link 2 relative to link 1";
    InitialDq2 => "initial.dq2", [initial.dq2], "rad/s", Kind::Number(SPEED), "initial speed of link 2";
    SwingLaw => "swing.law", [swing.law], "", Kind::Word(SwingLaw::NAMES), "the swing-up law: energy (5.33), pfl (Spong and Block), pfl-energy (the DFKI platform's Energy PFL with its own LQR catch from balance.*; the switch box is not used), trajectory (tracks swing.trajectory as [tracking] says, then the balancer by the switch box), or none (no torque while swinging: the passive pendubot of section 5.3; with balance.law = none the arm is never driven)";
    SwingPflKp => "swing.pfl_kp", [swing.pfl_kp], "1/s^2", Kind::Number(GAIN), "PFL outer-loop stiffness (default 75)";
    SwingPflKd => "swing.pfl_kd", [swing.pfl_kd], "1/s", Kind::Number(WEIGHT), "PFL outer-loop damping (default 10)";
    SwingPflEnergyKpos => "swing.pfl_energy_kpos", [swing.pfl_energy_kpos], "1/s^2", Kind::Number(WEIGHT), "pfl-energy: k1 of ddq1 = -k1 (q1 - pi) - k2 dq1 + k3 dq2 (E - E_top), q1 from hanging (default 1)";
    SwingPflEnergyKvel => "swing.pfl_energy_kvel", [swing.pfl_energy_kvel], "1/s", Kind::Number(WEIGHT), "pfl-energy: k2 (default 1)";
    SwingPflEnergyKen => "swing.pfl_energy_ken", [swing.pfl_energy_ken], "1/(J s)", Kind::Number(WEIGHT), "pfl-energy: k3, on the energy (default 0.5)";
    SwingPflEnergyKick => "swing.pfl_energy_kick", [swing.pfl_energy_kick], "N m", Kind::Number(Range::closed(-1e3, 1e3)), "pfl-energy: the torque at rest hanging down, where the law gives none (default 3, the published torque limit)";
    SwingPflEnergyCatch => "swing.pfl_energy_catch", [swing.pfl_energy_catch], "", Kind::Number(Range::positive(1e12)), "pfl-energy: its LQR acts wherever y'Sy <= this, S the Riccati solution (default 15, as published)";
    SwingTrajectory => "swing.trajectory", [swing.trajectory], "", Kind::Text, "trajectory: a built-in trajectory (dfki-ilqr-pendubot) or a CSV file (a path from the working directory) in the DFKI platform's layout, time,pos1,pos2,vel1,vel2,tau1,tau2 and optionally K11..K14,K21..K24,k1,k2, pos1 from hanging";
    TrackingGains => "tracking.gains", [tracking.gains], "", Kind::Word(TrackingGains::NAMES), "trajectory: tvlqr (a time-varying LQR computed along the trajectory from tracking.q1..r and the final cost tracking.qf_*; the default) or file (the file's own K and k as the platform applies them: tau1 = tau1_ref + K (x - x_ref) + k)";
    TrackingSections => "tracking.sections", [tracking.sections], "", Kind::Number(Range::closed(0.0, 1e5)), "trajectory: the reference, torque and gains are cubics fitted by least squares to this many sections of the samples, as the DFKI platform interpolates (default 40; 0: linear between samples)";
    TrackingQ1 => "tracking.q1", [tracking.q1], "", Kind::Number(WEIGHT), "TVLQR weight Q11 on q1 - q1_ref, per trajectory step (default 1)";
    TrackingDq1 => "tracking.dq1", [tracking.dq1], "", Kind::Number(WEIGHT), "TVLQR weight Q22 on dq1 - dq1_ref (default 1)";
    TrackingQ2 => "tracking.q2", [tracking.q2], "", Kind::Number(WEIGHT), "TVLQR weight Q33 on q2 - q2_ref (default 1)";
    TrackingDq2 => "tracking.dq2", [tracking.dq2], "", Kind::Number(WEIGHT), "TVLQR weight Q44 on dq2 - dq2_ref (default 1)";
    TrackingR => "tracking.r", [tracking.r], "", Kind::Number(Range::closed(1e-6, 1e6)), "TVLQR weight R on the torque, per step (default 1)";
    TrackingQfQ1 => "tracking.qf_q1", [tracking.qf_q1], "", Kind::Number(WEIGHT), "TVLQR final cost Qf11 at the last sample (all four 0, the default: the balancer's Riccati solution P)";
    TrackingQfDq1 => "tracking.qf_dq1", [tracking.qf_dq1], "", Kind::Number(WEIGHT), "TVLQR final cost Qf22 (default 0)";
    TrackingQfQ2 => "tracking.qf_q2", [tracking.qf_q2], "", Kind::Number(WEIGHT), "TVLQR final cost Qf33 (default 0)";
    TrackingQfDq2 => "tracking.qf_dq2", [tracking.qf_dq2], "", Kind::Number(WEIGHT), "TVLQR final cost Qf44 (default 0)";
    SwitchQ1 => "switch.q1", [switch.q1], "rad", Kind::Number(Range::positive(1e3)), "switching box: half-width around q1 = pi/2 (default 0.2)";
    SwitchDq1 => "switch.dq1", [switch.dq1], "rad/s", Kind::Number(Range::positive(1e4)), "switching box: half-width around dq1 = 0 (default 0.2)";
    SwitchQ2 => "switch.q2", [switch.q2], "rad", Kind::Number(Range::positive(1e3)), "switching box: half-width around q2 = 0, q2 wrapped into (-pi, pi] (default 0.3)";
    SwitchDq2 => "switch.dq2", [switch.dq2], "rad/s", Kind::Number(Range::positive(1e4)), "switching box: half-width around dq2 = 0 (default 0.2)";
    SwitchLyapunovLevel => "switch.lyapunov_level", [switch.lyapunov_level], "", Kind::Number(Range::closed(0.0, 1e12)), "also require e'Pe <= level, P as switch.level_matrix says (0: off)";
    SwitchLevelMatrix => "switch.level_matrix", [switch.level_matrix], "", Kind::Word(LevelMatrix::NAMES), "the matrix P of the level set e'Pe: lyapunov (the balancer's closed-loop Lyapunov matrix, the default) or riccati (its LQR's Riccati solution S: the DFKI platform's y'Sy catch; needs balance.law = riccati)";
    SwitchReswing => "switch.reswing", [switch.reswing], "", Kind::Flag, "fall back to the swing-up when the balancer has lost the arm (outside the lost box, or above lost_level), and switch again on re-entering the box (default false: the book switches once)";
    SwitchLostQ1 => "switch.lost_q1", [switch.lost_q1], "rad", Kind::Number(Range::positive(1e3)), "lost box: half-width around q1 = pi/2, at least switch.q1 (default 1)";
    SwitchLostDq1 => "switch.lost_dq1", [switch.lost_dq1], "rad/s", Kind::Number(Range::positive(1e4)), "lost box: half-width around dq1 = 0, at least switch.dq1 (default 10)";
    SwitchLostQ2 => "switch.lost_q2", [switch.lost_q2], "rad", Kind::Number(Range::positive(1e3)), "lost box: half-width around q2 = 0 (wrapped), at least switch.q2 (default 1)";
    SwitchLostDq2 => "switch.lost_dq2", [switch.lost_dq2], "rad/s", Kind::Number(Range::positive(1e4)), "lost box: half-width around dq2 = 0, at least switch.dq2 (default 10)";
    SwitchLostLevel => "switch.lost_level", [switch.lost_level], "", Kind::Number(Range::closed(0.0, 1e12)), "also lost when e'Pe > level, above switch.lyapunov_level (0: off)";
    BalanceLaw => "balance.law", [balance.law], "", Kind::Word(BalanceLaw::NAMES), "the balancer: riccati (LQR), book (the book's K) or none";
    BalanceQ1 => "balance.q1", [balance.q1], "", Kind::Number(WEIGHT), "LQR weight Q11 on q1 - pi/2 (default 1)";
    BalanceDq1 => "balance.dq1", [balance.dq1], "", Kind::Number(WEIGHT), "LQR weight Q22 on dq1 (default 1)";
    BalanceQ2 => "balance.q2", [balance.q2], "", Kind::Number(WEIGHT), "LQR weight Q33 on q2 (default 1)";
    BalanceDq2 => "balance.dq2", [balance.dq2], "", Kind::Number(WEIGHT), "LQR weight Q44 on dq2 (default 1)";
    BalanceR => "balance.r", [balance.r], "", Kind::Number(Range::closed(1e-6, 1e6)), "LQR weight R on the torque (default 1)";
    ActuatorTorqueLimit => "actuator.torque_limit", [actuator.torque_limit], "N m", Kind::Number(Range::closed(0.0, 1e6)), "torque saturation (0: none)";
    ActuatorResponse => "actuator.response", [actuator.response], "", Kind::Number(Range::positive(2.0)), "the motor's response per control step, u = u_prev + k (u_desired - u_prev): below 1 it lags, above 1 it overshoots (default 1: at once)";
    ActuatorTimeConstant => "actuator.time_constant", [actuator.time_constant], "s", Kind::Number(Range::closed(0.0, 100.0)), "the motor's response as a time constant tau instead, k = 1 - exp(-period / tau) (0: none)";
    ActuatorTorqueNoise => "actuator.torque_noise", [actuator.torque_noise], "N m", Kind::Number(Range::closed(0.0, 1e3)), "standard deviation of Gaussian noise on the applied torque, after the response and before the saturation (default 0)";
    SensorEncoderCounts => "sensor.encoder_counts", [sensor.encoder_counts], "1/rev", Kind::Number(Range::closed(0.0, 1e9)), "encoder counts per revolution on each angle, read to the nearest count (0: exact)";
    SensorSpeed => "sensor.speed", [sensor.speed], "", Kind::Word(SpeedWord::NAMES), "the speeds the controller gets: measured (true plus noise) or difference (backward difference of the measured angles over a control period)";
    SensorSpeedCutoff => "sensor.speed_cutoff", [sensor.speed_cutoff], "Hz", Kind::Number(Range::closed(0.0, 1e6)), "cut-off of a first-order low-pass on the difference speeds (0: none)";
    SensorNoiseQ1 => "sensor.noise_q1", [sensor.noise_q1], "rad", Kind::Number(NOISE_ANGLE), "standard deviation of Gaussian noise on the measured q1 (default 0)";
    SensorNoiseQ2 => "sensor.noise_q2", [sensor.noise_q2], "rad", Kind::Number(NOISE_ANGLE), "standard deviation of Gaussian noise on the measured q2 (default 0)";
    SensorNoiseDq1 => "sensor.noise_dq1", [sensor.noise_dq1], "rad/s", Kind::Number(NOISE_SPEED), "standard deviation of Gaussian noise on the measured dq1 (default 0)";
    SensorNoiseDq2 => "sensor.noise_dq2", [sensor.noise_dq2], "rad/s", Kind::Number(NOISE_SPEED), "standard deviation of Gaussian noise on the measured dq2 (default 0)";
    SensorDelay => "sensor.delay", [sensor.delay], "s", Kind::Number(Range::closed(0.0, 10.0)), "transport delay of the measured state, a whole number of control periods (default 0)";
    DisturbancePulse => "disturbance.pulse", [disturbance.pulse], "", Kind::Pulses, "torque pulses added after the saturation, Gaussian in time: [[disturbance.pulse]] tables with joint (shoulder or elbow), t (centre, s), width (standard deviation, s), amplitude (peak, N m)";
    SimDt => "sim.dt", [sim.dt], "s", Kind::Number(Range::closed(1e-9, 0.05)), "RK4 step (default 0.001)";
    SimDuration => "sim.duration", [sim.duration], "s", Kind::Number(Range::closed(0.0, 1e12)), "simulated time (default 300); the commands also limit the number of steps";
    SimControlPeriod => "sim.control_period", [sim.control_period], "s", Kind::Number(Range::closed(0.0, 10.0)), "zero-order hold of the control, a whole multiple of sim.dt (0: continuous feedback at every RK stage; with a sensor or motor effect on, every step)";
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

    /// What the key holds: a number in its range, a word, text, a flag or pulses.
    pub fn kind(self) -> Kind {
        self.spec().kind
    }

    /// The valid range of a numeric key.
    pub fn range(self) -> Option<Range> {
        match self.kind() {
            Kind::Number(r) => Some(r),
            Kind::Word(_) | Kind::Text | Kind::Flag | Kind::Pulses => None,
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
            Kind::Flag => "true or false".to_string(),
            Kind::Pulses => {
                "a list of pulses, e.g. [{ joint = \"elbow\", t = 5, width = 0.05, amplitude = 2 }]".to_string()
            }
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
            Kind::Flag => match toml_value {
                Some(toml::Value::Boolean(b)) => Ok(Value::Flag(b)),
                _ => Err(KeyError::UnknownWord(self)),
            },
            Kind::Pulses => toml_value
                .and_then(|v| v.try_into::<Vec<PulseSection>>().ok())
                .map(Value::Pulses)
                .ok_or(KeyError::UnknownWord(self)),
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
            Value::Unset | Value::Word(_) | Value::Text(_) | Value::Flag(_) | Value::Pulses(_) => None,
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
            (Kind::Flag, Value::Flag(b)) => Value::Flag(b),
            (Kind::Pulses, Value::Pulses(p)) => Value::Pulses(p),
            (Kind::Number(_), _) => return Err(KeyError::NotANumber(self)),
            (Kind::Word(_) | Kind::Flag | Kind::Pulses, _) => return Err(KeyError::UnknownWord(self)),
            (Kind::Text, _) => return Err(KeyError::NotOneValue(self)),
        };
        if matches!(v, Value::Number(_)) {
            let p = &mut s.params;
            let q = &mut s.plant;
            if self.is_physical_only() {
                [p.theta1, p.theta2, p.theta3, p.theta4, p.theta5] = [None; 5];
            } else if self.is_theta() {
                [p.m1, p.m2, p.lc1, p.lc2, p.i1, p.i2] = [None; 6];
            } else if self.is_plant_physical_only() {
                [q.theta1, q.theta2, q.theta3, q.theta4, q.theta5] = [None; 5];
            } else if self.is_plant_theta() {
                [q.m1, q.m2, q.lc1, q.lc2, q.i1, q.i2] = [None; 6];
            }
        }
        self.field_mut(s).store(v);
        Ok(())
    }

    /// One of `params.*` or of the plant's own parameters, all optional.
    fn is_param(self) -> bool {
        self.is_theta()
            || self.is_physical_only()
            || self.is_plant_theta()
            || self.is_plant_physical_only()
            || matches!(
                self,
                Key::G | Key::L1 | Key::L2 | Key::PlantG | Key::PlantL1 | Key::PlantL2
            )
    }

    /// The plant's own thetas, `plant.theta1..5`.
    fn is_plant_theta(self) -> bool {
        matches!(
            self,
            Key::PlantTheta1 | Key::PlantTheta2 | Key::PlantTheta3 | Key::PlantTheta4 | Key::PlantTheta5
        )
    }

    /// The keys only the physical form of `[plant]` has.
    fn is_plant_physical_only(self) -> bool {
        matches!(
            self,
            Key::PlantM1 | Key::PlantM2 | Key::PlantLc1 | Key::PlantLc2 | Key::PlantI1 | Key::PlantI2
        )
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

    /// The table of every key in docs/scenarios.md: name, unit, valid values, meaning.
    pub fn markdown_table() -> String {
        let mut t = String::from("| key | unit | valid values | meaning |\n|---|---|---|---|\n");
        for k in Key::ALL {
            let values = match k.kind() {
                Kind::Number(r) => r.to_string(),
                Kind::Word(words) => words.iter().map(|w| format!("`{w}`")).collect::<Vec<_>>().join(", "),
                Kind::Text => "text".to_string(),
                Kind::Flag => "`true`, `false`".to_string(),
                Kind::Pulses => "a list of tables".to_string(),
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
    use crate::scenario::JointWord;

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
                Kind::Flag => Value::Flag(true),
                Kind::Pulses => Value::Pulses(vec![PulseSection {
                    joint: JointWord::Elbow,
                    t: 1.0,
                    width: 0.05,
                    amplitude: -2.0,
                }]),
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
        // The plant's own two forms work alike, and leave the model's alone.
        Key::PlantTheta2.set(&mut s, Value::Number(0.02)).expect("plant.theta2");
        Key::PlantM2.set(&mut s, Value::Number(0.6)).expect("plant.m2");
        assert_eq!((s.plant.theta2, s.plant.m2), (None, Some(0.6)));
        Key::PlantTheta2.set(&mut s, Value::Number(0.02)).expect("plant.theta2");
        assert_eq!((s.plant.theta2, s.plant.m2), (Some(0.02), None));
        assert_eq!((s.params.theta1, s.params.m1), (Some(0.03), None));
    }
}
