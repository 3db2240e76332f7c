//! Scenarios: everything a run needs, as built-in presets or TOML files with the same
//! keys. The presets are the files under `assets/scenarios/`, compiled in.

use std::path::Path;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::control::{
    BalancerChoice, EnergySwingUp, Gains, LinearBalancer, LqrError, PflSwingUp, Supervisor, SwingUp, SwitchRule,
    lyapunov_matrix, solve_riccati,
};
use crate::model::{Model, ParamError, Params, Physical, State};
use crate::sim::{SimConfig, Simulation};

/// The built-in presets: (name, TOML text).
pub const PRESETS: [(&str, &str); 5] = [
    ("book-sim", include_str!("../../assets/scenarios/book-sim.toml")),
    (
        "book-sim-book-k",
        include_str!("../../assets/scenarios/book-sim-book-k.toml"),
    ),
    (
        "book-experiment",
        include_str!("../../assets/scenarios/book-experiment.toml"),
    ),
    ("hanging", include_str!("../../assets/scenarios/hanging.toml")),
    ("pfl", include_str!("../../assets/scenarios/pfl.toml")),
];

/// The scenario the app and the commands use when none is named.
pub const DEFAULT_PRESET: &str = "book-sim";

#[derive(Debug, Error)]
pub enum ScenarioError {
    #[error("unknown scenario '{name}': not a preset ({}) and no such file", preset_names().join(", "))]
    UnknownPreset { name: String },
    #[error("cannot read scenario file {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("malformed scenario {origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("{key}: {message}")]
    Invalid { key: String, message: String },
    #[error("invalid parameters: params.{0}")]
    Params(#[from] ParamError),
    #[error("balance: {0}")]
    Lqr(#[from] LqrError),
    #[error("--set {0}: expected KEY=VALUE, for example --set gains.ke=32")]
    SetSyntax(String),
    #[error("--set {assignment}: {message}")]
    Set { assignment: String, message: String },
}

fn invalid(key: &str, message: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        key: key.to_string(),
        message: message.into(),
    }
}

pub fn preset_names() -> Vec<&'static str> {
    PRESETS.iter().map(|(n, _)| *n).collect()
}

/// `[params]`: either the five thetas (5.1) and g, or the physical masses, lengths,
/// centres of mass and inertias. In theta form, `l1` and `l2` are optional drawing
/// lengths; missing thetas are the book's.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamsSection {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta1: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta2: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta3: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta4: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta5: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub g: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub m1: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub m2: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub l1: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub l2: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lc1: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lc2: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub i1: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub i2: Option<f64>,
}

/// `[friction]`: viscous friction at the joints, N m s / rad (zero by default).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrictionSection {
    pub shoulder: f64,
    pub elbow: f64,
}

/// `[gains]`: kP, kD, kE of (5.21).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GainsSection {
    pub kp: f64,
    pub kd: f64,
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
    pub q1: f64,
    pub dq1: f64,
    pub q2: f64,
    pub dq2: f64,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SwingLaw {
    #[default]
    Energy,
    Pfl,
}

/// `[swing]`: the swing-up law, and the PFL outer-loop gains.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SwingSection {
    pub law: SwingLaw,
    pub pfl_kp: f64,
    pub pfl_kd: f64,
}

impl Default for SwingSection {
    fn default() -> Self {
        Self {
            law: SwingLaw::Energy,
            pfl_kp: 75.0,
            pfl_kd: 10.0,
        }
    }
}

/// `[switch]`: the box around the top (bounds on |q1 - pi/2|, |dq1|, |q2| wrapped,
/// |dq2|) and an optional sublevel set `e^T P e <= lyapunov_level` of the balancer's
/// quadratic Lyapunov function (0: not required).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SwitchSection {
    pub q1: f64,
    pub dq1: f64,
    pub q2: f64,
    pub dq2: f64,
    pub lyapunov_level: f64,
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
        }
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BalanceLaw {
    #[default]
    Riccati,
    Book,
    None,
}

/// `[balance]`: the balancer, and for `riccati` the diagonal of Q and R.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BalanceSection {
    pub law: BalanceLaw,
    pub q1: f64,
    pub dq1: f64,
    pub q2: f64,
    pub dq2: f64,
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

/// `[actuator]`: torque saturation in N m (0: none).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorSection {
    pub torque_limit: f64,
}

/// `[sim]`: step, duration, and the control's sampling period (0: continuous).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSection {
    pub dt: f64,
    pub duration: f64,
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
    pub name: String,
    pub description: String,
    pub params: ParamsSection,
    pub friction: FrictionSection,
    pub gains: GainsSection,
    pub initial: InitialSection,
    pub swing: SwingSection,
    pub switch: SwitchSection,
    pub balance: BalanceSection,
    pub actuator: ActuatorSection,
    pub sim: SimSection,
}

/// Everything a run is built from, validated.
#[derive(Debug, Clone)]
pub struct Setup {
    pub model: Model,
    pub supervisor: Supervisor,
    pub config: SimConfig,
    pub initial: State,
    pub duration: f64,
}

impl Setup {
    pub fn simulation(&self) -> Simulation {
        Simulation::new(self.model, self.supervisor, self.config, self.initial)
    }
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

    /// Applies `KEY=VALUE` with the file's own dotted keys (`gains.ke=32`).
    pub fn set(&mut self, assignment: &str) -> Result<(), ScenarioError> {
        let (key, value) = assignment
            .split_once('=')
            .ok_or_else(|| ScenarioError::SetSyntax(assignment.to_string()))?;
        let (key, value) = (key.trim(), value.trim());
        let set_err = |message: String| ScenarioError::Set {
            assignment: assignment.to_string(),
            message,
        };
        // The value as TOML (a number, a boolean, a quoted string) or else a bare word.
        let parsed = toml::from_str::<toml::Table>(&format!("v = {value}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_string()));
        self.set_value(key, parsed).map_err(set_err)
    }

    /// Sets a numeric key (as `basin` sweeps them).
    pub fn set_number(&mut self, key: &str, value: f64) -> Result<(), String> {
        self.set_value(key, toml::Value::Float(value))
    }

    fn set_value(&mut self, key: &str, value: toml::Value) -> Result<(), String> {
        let parts: Vec<&str> = key.split('.').collect();
        if key.is_empty() || parts.iter().any(|p| p.is_empty()) {
            return Err(format!("'{key}' is not a dotted key such as gains.ke"));
        }
        let known = Scenario::keys();
        if !known.iter().any(|k| k == key) {
            return Err(format!("unknown key '{key}'; the keys are: {}", known.join(", ")));
        }
        let mut table = toml::Table::try_from(self.clone()).map_err(|e| e.to_string())?;
        let mut node = &mut table;
        for part in &parts[..parts.len() - 1] {
            node = node
                .entry(part.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .ok_or_else(|| format!("'{part}' is not a section"))?;
        }
        let last = parts[parts.len() - 1];
        // Integers are fine where floats are meant (--set gains.ke=32).
        let value = match (value, node.get(last)) {
            (toml::Value::Integer(i), Some(toml::Value::Float(_))) | (toml::Value::Integer(i), None) => {
                toml::Value::Float(i as f64)
            }
            (v, _) => v,
        };
        node.insert(last.to_string(), value);
        let next: Scenario = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| e.message().to_string())?;
        next.setup().map_err(|e| e.to_string())?;
        *self = next;
        Ok(())
    }

    /// Every dotted key a scenario has.
    pub fn keys() -> Vec<String> {
        let mut keys = vec!["name".to_string(), "description".to_string()];
        for p in [
            "theta1", "theta2", "theta3", "theta4", "theta5", "g", "m1", "m2", "l1", "l2", "lc1", "lc2", "i1", "i2",
        ] {
            keys.push(format!("params.{p}"));
        }
        let sections: [(&str, &[&str]); 8] = [
            ("friction", &["shoulder", "elbow"]),
            ("gains", &["kp", "kd", "ke"]),
            ("initial", &["q1", "dq1", "q2", "dq2"]),
            ("swing", &["law", "pfl_kp", "pfl_kd"]),
            ("switch", &["q1", "dq1", "q2", "dq2", "lyapunov_level"]),
            ("balance", &["law", "q1", "dq1", "q2", "dq2", "r"]),
            ("actuator", &["torque_limit"]),
            ("sim", &["dt", "duration", "control_period"]),
        ];
        for (section, names) in sections {
            for n in names {
                keys.push(format!("{section}.{n}"));
            }
        }
        keys
    }

    /// The numeric keys (those `basin` can sweep).
    pub fn numeric_keys() -> Vec<String> {
        Scenario::keys()
            .into_iter()
            .filter(|k| !matches!(k.as_str(), "name" | "description" | "swing.law" | "balance.law"))
            .collect()
    }

    /// The validated parameters, from thetas or from the physical description.
    pub fn model(&self) -> Result<Model, ScenarioError> {
        let p = &self.params;
        let physical = [p.m1, p.m2, p.lc1, p.lc2, p.i1, p.i2];
        let thetas = [p.theta1, p.theta2, p.theta3, p.theta4, p.theta5];
        let g = p.g.unwrap_or(Params::BOOK.g);
        let mut model = if physical.iter().any(Option::is_some) {
            if thetas.iter().any(Option::is_some) {
                return Err(invalid(
                    "params",
                    "give either theta1..theta5 or the physical m1, m2, l1, l2, lc1, lc2, i1, i2, not both",
                ));
            }
            let need = |name: &str, v: Option<f64>| {
                v.ok_or_else(|| {
                    invalid(
                        &format!("params.{name}"),
                        "missing: the physical form needs all of m1, m2, l1, l2, lc1, lc2, i1, i2",
                    )
                })
            };
            let phys = Physical {
                m1: need("m1", p.m1)?,
                m2: need("m2", p.m2)?,
                l1: need("l1", p.l1)?,
                l2: need("l2", p.l2)?,
                lc1: need("lc1", p.lc1)?,
                lc2: need("lc2", p.lc2)?,
                i1: need("i1", p.i1)?,
                i2: need("i2", p.i2)?,
                g,
            };
            let mut m = Model::new(Params::from_physical(&phys)?);
            m.lengths = [phys.l1, phys.l2];
            m
        } else {
            let b = Params::BOOK.theta;
            let theta = [
                p.theta1.unwrap_or(b[0]),
                p.theta2.unwrap_or(b[1]),
                p.theta3.unwrap_or(b[2]),
                p.theta4.unwrap_or(b[3]),
                p.theta5.unwrap_or(b[4]),
            ];
            let mut m = Model::new(Params::new(theta, g)?);
            for (i, (name, l)) in [("l1", p.l1), ("l2", p.l2)].into_iter().enumerate() {
                if let Some(l) = l {
                    positive(&format!("params.{name}"), l)?;
                    m.lengths[i] = l;
                }
            }
            m
        };
        non_negative("friction.shoulder", self.friction.shoulder)?;
        non_negative("friction.elbow", self.friction.elbow)?;
        model.friction = [self.friction.shoulder, self.friction.elbow];
        Ok(model)
    }

    pub fn gains(&self) -> Result<Gains, ScenarioError> {
        Ok(Gains {
            kp: positive("gains.kp", self.gains.kp)?,
            kd: positive("gains.kd", self.gains.kd)?,
            ke: positive("gains.ke", self.gains.ke)?,
        })
    }

    pub fn initial_state(&self) -> Result<State, ScenarioError> {
        let i = &self.initial;
        Ok(State::new(
            finite("initial.q1", i.q1)?,
            finite("initial.dq1", i.dq1)?,
            finite("initial.q2", i.q2)?,
            finite("initial.dq2", i.dq2)?,
        ))
    }

    pub fn balancer_choice(&self) -> BalancerChoice {
        let b = &self.balance;
        match b.law {
            BalanceLaw::Riccati => BalancerChoice::Riccati {
                q: [b.q1, b.dq1, b.q2, b.dq2],
                r: b.r,
            },
            BalanceLaw::Book => BalancerChoice::Book,
            BalanceLaw::None => BalancerChoice::None,
        }
    }

    /// Validates everything and builds the pieces of a run.
    pub fn setup(&self) -> Result<Setup, ScenarioError> {
        let model = self.model()?;
        let params = model.params;
        let energy = EnergySwingUp::new(params, self.gains()?);
        let swing = match self.swing.law {
            SwingLaw::Energy => SwingUp::Energy,
            SwingLaw::Pfl => SwingUp::Pfl(PflSwingUp::new(
                params,
                positive("swing.pfl_kp", self.swing.pfl_kp)?,
                non_negative("swing.pfl_kd", self.swing.pfl_kd)?,
            )),
        };
        let lin = params.linearization();
        let (balancer, q, r) = match self.balancer_choice() {
            BalancerChoice::Riccati { q, r } => {
                let ric = solve_riccati(&lin, &q, r)?;
                (Some(LinearBalancer { k: ric.k }), q, r)
            }
            BalancerChoice::Book => (Some(LinearBalancer::BOOK), [1.0; 4], 1.0),
            BalancerChoice::None => (None, [1.0; 4], 1.0),
        };
        let s = &self.switch;
        let bounds = [
            positive("switch.q1", s.q1)?,
            positive("switch.dq1", s.dq1)?,
            positive("switch.q2", s.q2)?,
            positive("switch.dq2", s.dq2)?,
        ];
        let level = non_negative("switch.lyapunov_level", s.lyapunov_level)?;
        let lyapunov = match (level > 0.0, &balancer) {
            (true, Some(b)) => Some((
                lyapunov_matrix(&lin, &b.k, &q, r).ok_or_else(|| {
                    invalid(
                        "switch.lyapunov_level",
                        "the balancer does not stabilize the linearization, so it has no quadratic Lyapunov function",
                    )
                })?,
                level,
            )),
            _ => None,
        };
        let rule = SwitchRule { bounds, lyapunov };
        let dt = positive("sim.dt", self.sim.dt)?;
        if dt > 0.05 {
            return Err(invalid(
                "sim.dt",
                format!("{dt} s is too coarse for RK4 here; use at most 0.05"),
            ));
        }
        let duration = non_negative("sim.duration", self.sim.duration)?;
        let period = non_negative("sim.control_period", self.sim.control_period)?;
        let hold_steps = if period > 0.0 {
            let n = (period / dt).round();
            if n < 1.0 || ((n * dt - period).abs() > 1e-9 * period.max(dt)) {
                return Err(invalid(
                    "sim.control_period",
                    format!("{period} s must be a whole multiple of sim.dt = {dt} s (or 0 for continuous feedback)"),
                ));
            }
            Some(n as u32)
        } else {
            None
        };
        let limit = non_negative("actuator.torque_limit", self.actuator.torque_limit)?;
        let config = SimConfig {
            dt,
            hold_steps,
            torque_limit: (limit > 0.0).then_some(limit),
        };
        Ok(Setup {
            model,
            supervisor: Supervisor::new(energy, swing, balancer, rule),
            config,
            initial: self.initial_state()?,
            duration,
        })
    }
}

fn finite(key: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(invalid(key, format!("must be a finite number, got {v}")))
    }
}

fn positive(key: &str, v: f64) -> Result<f64, ScenarioError> {
    finite(key, v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(key, format!("must be positive, got {v}")))
    }
}

fn non_negative(key: &str, v: f64) -> Result<f64, ScenarioError> {
    finite(key, v)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(invalid(key, format!("must be zero or positive, got {v}")))
    }
}
