//! Scenarios: everything a run needs, as built-in presets or TOML files with the same
//! keys. The presets are the files under `assets/scenarios/`, compiled in.

use std::path::Path;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::control::{Gains, LqrError, SwitchRule, TrajectoryError};
use crate::model::ParamError;

mod keys;
pub mod lesson;
mod presets;
mod setup;

pub use keys::{Key, KeyError, Kind, Range, Value};
pub(crate) use presets::preset_names;
pub use presets::{DEFAULT_PRESET, PRESETS, TRAJECTORIES};
pub use setup::Setup;

/// A scenario that cannot be loaded or run, with the key or file that is wrong.
#[derive(Debug, Error)]
pub enum ScenarioError {
    /// The name is neither a preset nor a file.
    #[error("unknown scenario '{name}': not a preset ({}) and no such file", preset_names().join(", "))]
    UnknownPreset {
        /// The name, as given.
        name: String,
    },
    /// The file exists but cannot be read.
    #[error("cannot read scenario file {path}: {source}")]
    Io {
        /// The file, as given.
        path: String,
        /// Why it cannot be read.
        #[source]
        source: std::io::Error,
    },
    /// The text is not a scenario: not TOML, an unknown key, a value of the wrong type.
    #[error("malformed scenario {origin}: {message}")]
    Parse {
        /// The preset or file.
        origin: String,
        /// The TOML reader's message.
        message: String,
    },
    /// A key whose value does not fit the rest of the scenario.
    #[error("{key}: {message}")]
    Invalid {
        /// The dotted key (or section).
        key: String,
        /// What is wrong and how to fix it.
        message: String,
    },
    // Not `#[from]`: that would make the inner error a source as well, and the
    // command line would print its text twice.
    /// The controller's model `[params]` is not a pendubot.
    #[error("invalid parameters: params.{0}")]
    Params(ParamError),
    /// The plant `[plant]` is not a pendubot.
    #[error("invalid plant: plant.{0}")]
    PlantParams(ParamError),
    /// The balancer's Riccati equation has no solution.
    #[error("balance: {0}")]
    Lqr(LqrError),
    /// The trajectory file cannot be read.
    #[error("swing.trajectory: cannot read {file}: {message} (give a built-in trajectory, {}, or a CSV file's path)", presets::TRAJECTORIES.map(|(n, _)| n).join(", "))]
    TrajectoryIo {
        /// The file, as given.
        file: String,
        /// Why it cannot be read.
        message: String,
    },
    /// The trajectory file is not a pendubot trajectory.
    #[error("swing.trajectory {file}: {error}")]
    Trajectory {
        /// The file, as given.
        file: String,
        /// What is wrong, and on which row.
        error: TrajectoryError,
    },
    /// A `--set` without `=`.
    #[error("--set {0}: expected KEY=VALUE, for example --set gains.ke=32")]
    SetSyntax(String),
    /// A bad `--set` (the value shown once, in the assignment).
    #[error("--set {}: {error}", one_line(assignment))]
    Set {
        /// The `KEY=VALUE` as given.
        assignment: String,
        /// What is wrong with it.
        error: KeyError,
    },
    /// A value from a file outside its key's range.
    #[error("{key} = {value}: {error}")]
    Value {
        /// The key.
        key: Key,
        /// The value, as short text.
        value: String,
        /// What is wrong with it.
        error: KeyError,
    },
}

impl From<ParamError> for ScenarioError {
    fn from(e: ParamError) -> Self {
        ScenarioError::Params(e)
    }
}

impl From<LqrError> for ScenarioError {
    fn from(e: LqrError) -> Self {
        ScenarioError::Lqr(e)
    }
}

/// Text shown on one line: newlines and other control characters escaped.
fn one_line(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

/// `[params]`: either the five thetas (5.1) and g, or the physical masses, lengths,
/// centres of mass and inertias. In theta form, `l1` and `l2` are optional drawing
/// lengths; missing thetas are the book's.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamsSection {
    /// Whether `i1`, `i2` of the physical form are about the centres of mass or the
    /// joint axes (as robot datasheets give them).
    #[serde(default, skip_serializing_if = "InertiaAbout::is_default")]
    pub inertia_about: InertiaAbout,
    /// theta1 (5.1), kg m^2 (None: the book's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta1: Option<f64>,
    /// theta2, kg m^2 (None: the book's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta2: Option<f64>,
    /// theta3, kg m^2 (None: the book's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta3: Option<f64>,
    /// theta4, kg m (None: the book's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta4: Option<f64>,
    /// theta5, kg m (None: the book's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta5: Option<f64>,
    /// Gravity, m/s^2 (None: the book's 9.81).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub g: Option<f64>,
    /// Physical form: mass of link 1, kg.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub m1: Option<f64>,
    /// Physical form: mass of link 2, kg.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub m2: Option<f64>,
    /// Length of link 1, m (with thetas: for drawing only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub l1: Option<f64>,
    /// Length of link 2, m (with thetas: for drawing only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub l2: Option<f64>,
    /// Physical form: shoulder to link 1's centre of mass, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lc1: Option<f64>,
    /// Physical form: elbow to link 2's centre of mass, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lc2: Option<f64>,
    /// Physical form: inertia of link 1, kg m^2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub i1: Option<f64>,
    /// Physical form: inertia of link 2, kg m^2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub i2: Option<f64>,
}

/// Where the inertias `i1`, `i2` of a physical description are taken.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InertiaAbout {
    /// About the link's centre of mass.
    #[default]
    Com,
    /// About the joint axis (`I = I_com + m lc^2`).
    Joint,
}

impl InertiaAbout {
    fn is_default(&self) -> bool {
        *self == InertiaAbout::Com
    }
}

/// `[plant]`: the simulated plant where it differs from the controller's model
/// `[params]`: its own thetas (missing ones are the model's) or a whole physical
/// description, a scale per theta, a motor rotor, and the seed of every noise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantSection {
    /// Whether the plant's `i1`, `i2` are about the centres of mass or the joint axes.
    #[serde(skip_serializing_if = "InertiaAbout::is_default")]
    pub inertia_about: InertiaAbout,
    /// The plant's theta1, kg m^2 (None: the model's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta1: Option<f64>,
    /// The plant's theta2, kg m^2 (None: the model's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta2: Option<f64>,
    /// The plant's theta3, kg m^2 (None: the model's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta3: Option<f64>,
    /// The plant's theta4, kg m (None: the model's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta4: Option<f64>,
    /// The plant's theta5, kg m (None: the model's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta5: Option<f64>,
    /// The plant's gravity, m/s^2 (None: the model's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub g: Option<f64>,
    /// The plant in physical form: mass of link 1, kg.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub m1: Option<f64>,
    /// The plant's mass of link 2, kg.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub m2: Option<f64>,
    /// The plant's length of link 1, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub l1: Option<f64>,
    /// The plant's length of link 2, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub l2: Option<f64>,
    /// The plant's shoulder to link 1's centre of mass, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lc1: Option<f64>,
    /// The plant's elbow to link 2's centre of mass, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lc2: Option<f64>,
    /// The plant's inertia of link 1, kg m^2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub i1: Option<f64>,
    /// The plant's inertia of link 2, kg m^2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub i2: Option<f64>,
    /// The motor's rotor inertia `Ir`, kg m^2 (0: none).
    pub rotor_inertia: f64,
    /// The motor's gear ratio `gr`.
    pub gear_ratio: f64,
    /// The seed of every noise (its integer part).
    pub seed: f64,
    /// Factors on the plant's thetas.
    pub scale: ScaleSection,
}

impl Default for PlantSection {
    fn default() -> Self {
        Self {
            inertia_about: InertiaAbout::Com,
            theta1: None,
            theta2: None,
            theta3: None,
            theta4: None,
            theta5: None,
            g: None,
            m1: None,
            m2: None,
            l1: None,
            l2: None,
            lc1: None,
            lc2: None,
            i1: None,
            i2: None,
            rotor_inertia: 0.0,
            gear_ratio: 1.0,
            seed: 0.0,
            scale: ScaleSection::default(),
        }
    }
}

impl PlantSection {
    /// The plant's own parameters, in the form of `[params]`.
    pub(crate) fn params(&self) -> ParamsSection {
        ParamsSection {
            inertia_about: self.inertia_about,
            theta1: self.theta1,
            theta2: self.theta2,
            theta3: self.theta3,
            theta4: self.theta4,
            theta5: self.theta5,
            g: self.g,
            m1: self.m1,
            m2: self.m2,
            l1: self.l1,
            l2: self.l2,
            lc1: self.lc1,
            lc2: self.lc2,
            i1: self.i1,
            i2: self.i2,
        }
    }
}

/// `[plant.scale]`: factors on the plant's thetas (1.1 on theta5: a heavier link 2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScaleSection {
    /// The factor on the plant's theta1.
    pub theta1: f64,
    /// The factor on the plant's theta2.
    pub theta2: f64,
    /// The factor on the plant's theta3.
    pub theta3: f64,
    /// The factor on the plant's theta4.
    pub theta4: f64,
    /// The factor on the plant's theta5.
    pub theta5: f64,
}

impl Default for ScaleSection {
    fn default() -> Self {
        Self {
            theta1: 1.0,
            theta2: 1.0,
            theta3: 1.0,
            theta4: 1.0,
            theta5: 1.0,
        }
    }
}

/// `[friction]`: the plant's joint friction, viscous (N m s / rad) and Coulomb
/// `cf atan(k dq)` (N m); zero by default, and not in the controller's model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrictionSection {
    /// Viscous friction at the shoulder, N m s/rad.
    pub shoulder: f64,
    /// Viscous friction at the elbow, N m s/rad.
    pub elbow: f64,
    /// Coulomb friction `cf atan(k dq1)` at the shoulder, N m.
    pub coulomb_shoulder: f64,
    /// Coulomb friction `cf atan(k dq2)` at the elbow, N m.
    pub coulomb_elbow: f64,
    /// The steepness `k` of the Coulomb friction's `atan(k dq)`, s/rad.
    pub coulomb_steepness: f64,
}

impl Default for FrictionSection {
    fn default() -> Self {
        Self {
            shoulder: 0.0,
            elbow: 0.0,
            coulomb_shoulder: 0.0,
            coulomb_elbow: 0.0,
            coulomb_steepness: crate::model::COULOMB_STEEPNESS,
        }
    }
}

/// How the controller gets the joint speeds (`sensor.speed`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SpeedWord {
    /// `measured`: the true speeds plus their noise.
    #[default]
    Measured,
    /// `difference`: a backward difference of the measured angles.
    Difference,
}

/// `[sensor]`: what the controller reads (exact by default).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSection {
    /// Encoder counts per revolution on each angle (0: exact angles).
    pub encoder_counts: f64,
    /// How the speeds are got.
    pub speed: SpeedWord,
    /// Cut-off of the low-pass on the difference speeds, Hz (0: none).
    pub speed_cutoff: f64,
    /// Standard deviation of the noise on the measured q1, rad.
    pub noise_q1: f64,
    /// Standard deviation of the noise on the measured q2, rad.
    pub noise_q2: f64,
    /// Standard deviation of the noise on the measured dq1, rad/s.
    pub noise_dq1: f64,
    /// Standard deviation of the noise on the measured dq2, rad/s.
    pub noise_dq2: f64,
    /// Transport delay of the measurement, s: a whole number of control periods.
    pub delay: f64,
}

/// A joint, as `[[disturbance.pulse]]` names it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JointWord {
    /// `shoulder`: joint 1, driven by the motor.
    #[default]
    Shoulder,
    /// `elbow`: joint 2, free.
    Elbow,
}

/// One `[[disturbance.pulse]]`: a Gaussian torque pulse on a joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PulseSection {
    /// The joint the pulse acts on.
    pub joint: JointWord,
    /// Centre, s.
    pub t: f64,
    /// Standard deviation in time, s.
    pub width: f64,
    /// Peak torque, N m (either sign).
    pub amplitude: f64,
}

/// `[disturbance]`: torque pulses on the joints, added after the motor's saturation.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceSection {
    /// The pulses, in any order.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub pulse: Vec<PulseSection>,
}

/// `[gains]`: kP, kD, kE of (5.21).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GainsSection {
    /// kP of (5.21).
    pub kp: f64,
    /// kD of (5.21).
    pub kd: f64,
    /// kE of (5.21).
    pub ke: f64,
}

impl Default for GainsSection {
    fn default() -> Self {
        let g = Gains::BOOK_SIMULATION;
        Self {
            kp: g.kp,
            kd: g.kd,
            ke: g.ke,
        }
    }
}

/// `[initial]`: the initial state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialSection {
    /// Link 1's angle from the horizontal, rad.
    pub q1: f64,
    /// Link 1's speed, rad/s.
    pub dq1: f64,
    /// Link 2's angle relative to link 1, rad.
    pub q2: f64,
    /// Link 2's speed, rad/s.
    pub dq2: f64,
}

/// The swing-up law (`swing.law`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SwingLaw {
    /// Fantoni and Lozano's energy law (5.33).
    #[default]
    Energy,
    /// Spong and Block's partial feedback linearization.
    Pfl,
    /// The DFKI platform's "Energy PFL" with its LQR catch.
    #[serde(rename = "pfl-energy")]
    PflEnergy,
    /// A reference trajectory from `swing.trajectory`, tracked as `[tracking]` says.
    Trajectory,
    /// No swing-up torque: the passive pendubot.
    None,
}

/// `[swing]`: the swing-up law, and the PFL outer-loop gains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SwingSection {
    /// The swing-up law.
    pub law: SwingLaw,
    /// The PFL outer loop's stiffness, 1/s^2.
    pub pfl_kp: f64,
    /// The PFL outer loop's damping, 1/s.
    pub pfl_kd: f64,
    /// Energy PFL: `k1` of `ddq1 = -k1 (q1 - pi) - k2 dq1 + k3 dq2 (E - E_top)`, `q1` the
    /// platform's (from hanging), 1/s^2.
    pub pfl_energy_kpos: f64,
    /// Energy PFL: `k2`, 1/s.
    pub pfl_energy_kvel: f64,
    /// Energy PFL: `k3`, on the energy, 1/(J s).
    pub pfl_energy_ken: f64,
    /// Energy PFL: the torque at rest hanging down, N m.
    pub pfl_energy_kick: f64,
    /// Energy PFL: the level of `y^T S y` at and below which its LQR acts.
    pub pfl_energy_catch: f64,
    /// The trajectory file (a built-in trajectory's name, or a path) for
    /// `law = "trajectory"` (written only where given).
    #[serde(skip_serializing_if = "String::is_empty")]
    pub trajectory: String,
}

impl Default for SwingSection {
    fn default() -> Self {
        Self {
            law: SwingLaw::Energy,
            pfl_kp: 75.0,
            pfl_kd: 10.0,
            pfl_energy_kpos: 1.0,
            pfl_energy_kvel: 1.0,
            pfl_energy_ken: 0.5,
            pfl_energy_kick: 3.0,
            pfl_energy_catch: 15.0,
            trajectory: String::new(),
        }
    }
}

/// `[switch]`: the box around the top (bounds on |q1 - pi/2|, |dq1|, |q2| wrapped,
/// |dq2|) and an optional sublevel set `e^T P e <= lyapunov_level` of the balancer's
/// quadratic Lyapunov function (0: not required).
///
/// With `reswing`, the supervisor falls back to the swing-up when the balancer has
/// lost the arm: outside the larger box `lost_*`, or `e^T P e > lost_level` (0: off).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SwitchSection {
    /// Half-width of the switching box around q1 = pi/2, rad.
    pub q1: f64,
    /// Half-width of the switching box around dq1 = 0, rad/s.
    pub dq1: f64,
    /// Half-width of the switching box around q2 = 0 (wrapped), rad.
    pub q2: f64,
    /// Half-width of the switching box around dq2 = 0, rad/s.
    pub dq2: f64,
    /// The level that `e^T P e` must not exceed to switch (0: not required).
    pub lyapunov_level: f64,
    /// The matrix P of the level set: the balancer's Lyapunov matrix, or its Riccati
    /// solution.
    pub level_matrix: LevelMatrix,
    /// Whether the swing-up takes over again when the balancer has lost the arm.
    pub reswing: bool,
    /// Half-width of the lost box around q1 = pi/2, rad.
    pub lost_q1: f64,
    /// Half-width of the lost box around dq1 = 0, rad/s.
    pub lost_dq1: f64,
    /// Half-width of the lost box around q2 = 0 (wrapped), rad.
    pub lost_q2: f64,
    /// Half-width of the lost box around dq2 = 0, rad/s.
    pub lost_dq2: f64,
    /// The level of `e^T P e` above which the arm is lost (0: off).
    pub lost_level: f64,
}

impl Default for SwitchSection {
    fn default() -> Self {
        let [q1, dq1, q2, dq2] = SwitchRule::BOOK_BOX;
        Self {
            q1,
            dq1,
            q2,
            dq2,
            lyapunov_level: 0.0,
            level_matrix: LevelMatrix::Lyapunov,
            reswing: false,
            lost_q1: 1.0,
            lost_dq1: 10.0,
            lost_q2: 1.0,
            lost_dq2: 10.0,
            lost_level: 0.0,
        }
    }
}

/// Where a trajectory law's gains come from (`tracking.gains`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TrackingGains {
    /// A TVLQR computed along the trajectory from `[tracking]`'s weights.
    #[default]
    Tvlqr,
    /// The file's own gains `K11..K14, k1`.
    File,
}

/// `[tracking]`: how a trajectory law (`swing.law = "trajectory"`) tracks its
/// reference: the gains, their weights, and the interpolation between samples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackingSection {
    /// Where the gains come from.
    pub gains: TrackingGains,
    /// Cubic least-squares sections of the interpolation (0: linear between samples).
    pub sections: f64,
    /// The TVLQR's Q11 on q1, per trajectory step.
    pub q1: f64,
    /// Q22 on dq1.
    pub dq1: f64,
    /// Q33 on q2.
    pub q2: f64,
    /// Q44 on dq2.
    pub dq2: f64,
    /// R on the torque, per step.
    pub r: f64,
    /// The final cost's diagonal (all 0: the balancer's Riccati solution).
    pub qf_q1: f64,
    /// Qf22 on dq1.
    pub qf_dq1: f64,
    /// Qf33 on q2.
    pub qf_q2: f64,
    /// Qf44 on dq2.
    pub qf_dq2: f64,
}

impl Default for TrackingSection {
    fn default() -> Self {
        Self {
            gains: TrackingGains::Tvlqr,
            sections: 40.0,
            q1: 1.0,
            dq1: 1.0,
            q2: 1.0,
            dq2: 1.0,
            r: 1.0,
            qf_q1: 0.0,
            qf_dq1: 0.0,
            qf_q2: 0.0,
            qf_dq2: 0.0,
        }
    }
}

impl TrackingSection {
    fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

/// The matrix of the switch's level set (`switch.level_matrix`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LevelMatrix {
    /// `lyapunov`: the balancer's closed-loop Lyapunov matrix P (`A_cl' P + P A_cl = -(Q + K'RK)`).
    #[default]
    Lyapunov,
    /// `riccati`: the Riccati solution S of the balancer's LQR, as the DFKI platform's
    /// controllers catch where `y'Sy` is under their level.
    Riccati,
}

/// The balancer (`balance.law`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BalanceLaw {
    /// `riccati`: the LQR from the Riccati equation with the weights of `[balance]`.
    #[default]
    Riccati,
    /// `book`: the book's printed gains, sign-corrected.
    Book,
    /// `none`: no balancer; the swing-up runs for the whole run.
    None,
}

/// `[balance]`: the balancer, and for `riccati` the diagonal of Q and R.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BalanceSection {
    /// The balancer.
    pub law: BalanceLaw,
    /// The LQR weight Q11 on q1 - pi/2.
    pub q1: f64,
    /// The LQR weight Q22 on dq1.
    pub dq1: f64,
    /// The LQR weight Q33 on q2.
    pub q2: f64,
    /// The LQR weight Q44 on dq2.
    pub dq2: f64,
    /// The LQR weight R on the torque.
    pub r: f64,
}

impl Default for BalanceSection {
    fn default() -> Self {
        Self {
            law: BalanceLaw::Riccati,
            q1: 1.0,
            dq1: 1.0,
            q2: 1.0,
            dq2: 1.0,
            r: 1.0,
        }
    }
}

/// `[actuator]`: the motor: torque saturation in N m (0: none), its response per
/// control step (or a time constant), its torque noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorSection {
    /// Torque saturation, N m (0: none).
    pub torque_limit: f64,
    /// The motor's response per control step, `u = u_prev + k (u_desired - u_prev)` (1: at once).
    pub response: f64,
    /// The response as a time constant instead, s (0: none).
    pub time_constant: f64,
    /// Standard deviation of the noise on the applied torque, N m.
    pub torque_noise: f64,
}

impl Default for ActuatorSection {
    fn default() -> Self {
        Self {
            torque_limit: 0.0,
            response: 1.0,
            time_constant: 0.0,
            torque_noise: 0.0,
        }
    }
}

/// `[sim]`: step, duration, and the control's sampling period (0: continuous).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSection {
    /// The RK4 step, s.
    pub dt: f64,
    /// The simulated time, s.
    pub duration: f64,
    /// The zero-order hold of the control, s (0: continuous feedback).
    pub control_period: f64,
}

impl Default for SimSection {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            duration: 300.0,
            control_period: 0.0,
        }
    }
}

/// A whole scenario, as in a TOML file. Every section and key is optional; what is
/// left out is the `book-sim` value.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// The scenario's name.
    pub name: String,
    /// One line saying what it shows.
    pub description: String,
    /// The controller's model `[params]`.
    pub params: ParamsSection,
    /// The plant where it differs from the model `[plant]`.
    pub plant: PlantSection,
    /// The plant's joint friction `[friction]`.
    pub friction: FrictionSection,
    /// The swing-up gains `[gains]`.
    pub gains: GainsSection,
    /// The initial state `[initial]`.
    pub initial: InitialSection,
    /// The swing-up law `[swing]`.
    pub swing: SwingSection,
    /// How a trajectory law tracks its reference `[tracking]` (written only where it
    /// differs from the defaults).
    #[serde(skip_serializing_if = "TrackingSection::is_default")]
    pub tracking: TrackingSection,
    /// When to switch to the balancer `[switch]`.
    pub switch: SwitchSection,
    /// The balancer `[balance]`.
    pub balance: BalanceSection,
    /// The motor `[actuator]`.
    pub actuator: ActuatorSection,
    /// What the controller reads `[sensor]`.
    pub sensor: SensorSection,
    /// Torque pulses `[disturbance]`.
    pub disturbance: DisturbanceSection,
    /// The step, the duration and the hold `[sim]`.
    pub sim: SimSection,
}

impl Scenario {
    /// A preset by name, or a TOML file by path.
    pub fn load(name_or_path: &str) -> Result<Scenario, ScenarioError> {
        if let Some((_, text)) = PRESETS.iter().find(|(n, _)| *n == name_or_path) {
            return Scenario::from_toml(text, &format!("preset {name_or_path}"));
        }
        let path = Path::new(name_or_path);
        if !path.exists() {
            return Err(ScenarioError::UnknownPreset {
                name: name_or_path.to_string(),
            });
        }
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: name_or_path.to_string(),
            source,
        })?;
        Scenario::from_toml(&text, name_or_path)
    }

    /// A built-in preset by name.
    pub fn preset(name: &str) -> Result<Scenario, ScenarioError> {
        match PRESETS.iter().find(|(n, _)| *n == name) {
            Some((_, text)) => Scenario::from_toml(text, &format!("preset {name}")),
            None => Err(ScenarioError::UnknownPreset { name: name.to_string() }),
        }
    }

    /// Parses and validates a scenario; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        let scenario: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            origin: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        scenario.setup()?;
        Ok(scenario)
    }

    /// The scenario as a TOML file's text.
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(self)
    }

    /// Applies `KEY=VALUE` with the file's own dotted keys (`gains.ke=32`): the value
    /// is parsed, checked against the key's range and stored; nothing else is checked
    /// until [`Scenario::setup`], so that the order of several changes does not matter.
    pub fn set(&mut self, assignment: &str) -> Result<(), ScenarioError> {
        let (key, value) = assignment
            .split_once('=')
            .ok_or_else(|| ScenarioError::SetSyntax(one_line(assignment)))?;
        let set_err = |error: KeyError| ScenarioError::Set {
            assignment: assignment.to_string(),
            error,
        };
        let key = Key::from_name(key).map_err(set_err)?;
        let value = key.parse(value).map_err(set_err)?;
        key.set(self, value).map_err(set_err)
    }

    /// Sets a numeric key (as `basin` sweeps them), checked against its range only.
    pub fn set_number(&mut self, key: Key, value: f64) -> Result<(), KeyError> {
        key.set(self, Value::Number(value))
    }
}
