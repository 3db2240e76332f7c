//! A robustness protocol as a TOML file: the nominal plant and settings as scenario
//! key assignments, the horizon and step, the success test, and the criteria with
//! their levels, repetitions and score rules. Every value is checked when the file is
//! read, and a mistake is reported with its line.

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::Path;

use serde::Deserialize;
use thiserror::Error;
use toml::Spanned;

use super::RobustnessError;
use super::performance::{Formula, Measure, PerformanceRule, Term};
use pendubot_core::scenario::{Key, KeyError, Kind, Scenario, ScenarioError, Value};

/// The built-in protocols: (name, TOML text), the files under `assets/protocols/`.
pub(crate) const PROTOCOLS: [(&str, &str); 5] = [
    ("dfki-v1", include_str!("../../../../assets/protocols/dfki-v1.toml")),
    ("dfki-v2", include_str!("../../../../assets/protocols/dfki-v2.toml")),
    (
        "dfki-perf-v1",
        include_str!("../../../../assets/protocols/dfki-perf-v1.toml"),
    ),
    (
        "dfki-perf-v2",
        include_str!("../../../../assets/protocols/dfki-perf-v2.toml"),
    ),
    ("book", include_str!("../../../../assets/protocols/book.toml")),
];

pub fn protocol_names() -> Vec<&'static str> {
    PROTOCOLS.iter().map(|(n, _)| *n).collect()
}

/// The most steps a protocol's runs may take in all: 2^40, as many as one command's
/// run or map may take (`cli::MAX_STEPS`).
pub const MAX_STEPS: f64 = (1u64 << 40) as f64;

/// The most runs a protocol may ask for (the built-in ones have 672 and 722): every
/// run's record is kept for the scores, the CSV and the picture.
pub const MAX_RUNS: u64 = 1_000_000;

/// The keys a protocol sets on every run itself, which a sweep cannot change: the
/// step and the hold are its `dt`, the length its `horizon`, the seed its `--seed`
/// (drawn per run).
pub const PROTOCOL_KEYS: [Key; 4] = [Key::SimDt, Key::SimDuration, Key::SimControlPeriod, Key::PlantSeed];

/// The numeric keys a sweep may name: all but [`PROTOCOL_KEYS`].
pub fn sweepable_keys() -> impl Iterator<Item = Key> {
    Key::numeric().filter(|k| !PROTOCOL_KEYS.contains(k))
}

/// A key the protocol owns, refused in a sweep's `keys` or `set`, in words.
fn owned_key_message(key: Key) -> String {
    let why = match key {
        Key::PlantSeed => "each run's seed is drawn from --seed",
        Key::SimDuration => "every run lasts the protocol's horizon",
        _ => "every run steps and holds the torque at the protocol's dt",
    };
    let keys: Vec<&str> = sweepable_keys().map(Key::name).collect();
    format!(
        "{key} cannot be swept: the protocol owns it ({why}); a sweep may name {}",
        keys.join(", ")
    )
}

/// Text from the file that goes into one line of a report, a CSV field, a JSON key,
/// a Markdown cell: refused with a control character (a newline breaks every one of
/// those formats), or empty.
fn one_line(what: &'static str, text: &str) -> Result<(), TextError> {
    if text.trim().is_empty() {
        return Err(TextError::Empty(what));
    }
    if let Some(c) = text.chars().find(|c| c.is_control()) {
        return Err(TextError::Control {
            what,
            text: text.to_string(),
            c,
        });
    }
    Ok(())
}

/// Text from a protocol file that cannot go into one line of an output.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TextError {
    /// Nothing but blanks.
    #[error("{0} is empty; give it a few words")]
    Empty(&'static str),
    /// A newline, tab or other control character.
    #[error(
        "{what} {text:?} holds the control character {c:?}; give it on one line, without tabs or control characters"
    )]
    Control {
        /// What the text names (name, title, label, description).
        what: &'static str,
        /// The text.
        text: String,
        /// Its first control character.
        c: char,
    },
}

/// When a run counts as a success.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SuccessKind {
    /// Some state along the run is within the tolerances of the top.
    Any,
    /// The final state is.
    Final,
}

/// The success test: the kind and the tolerances on `(q1, q2, dq1, dq2)` from the top
/// (angles wrapped), in the protocol's order.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Success {
    pub kind: SuccessKind,
    pub tolerance: [f64; 4],
}

/// How a criterion's runs make its score.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ScoreRule {
    /// Successful runs over all runs.
    Successes,
    /// Levels where more than half of the repetitions succeed, over all levels.
    Majority,
}

/// A physical parameter of the controller's nominal model (inertias about the
/// joints) that a sweep scales, the others kept: the plant gets the thetas of the
/// scaled description.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Physical {
    M1,
    M2,
    L1,
    R1,
    R2,
    I1,
    I2,
}

/// What a sweep's level changes.
#[derive(Debug, Clone, PartialEq)]
pub enum Target {
    /// These numeric keys, each set to the level's value.
    Keys(Vec<Key>),
    /// A physical parameter, scaled by the level's value.
    Physical(Physical),
}

/// One parameter's levels: `levels` values over the linspace `from..=to`.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    pub label: String,
    pub target: Target,
    pub from: f64,
    pub to: f64,
    pub levels: u32,
    /// Keys set with every level (`plant.gear_ratio = 6` beside a rotor inertia).
    pub set: Vec<(Key, Value)>,
}

impl Sweep {
    /// The value of level `i` (numpy's linspace: `from + i (to - from) / (n - 1)`, the
    /// last level exactly `to`).
    pub fn value(&self, i: u32) -> f64 {
        if self.levels <= 1 {
            return self.from;
        }
        if i + 1 == self.levels {
            return self.to;
        }
        let step = (self.to - self.from) / f64::from(self.levels - 1);
        self.from + f64::from(i) * step
    }
}

/// Random Gaussian torque pulses, as the DFKI platform draws them: `2 per_joint`
/// centres, each `spacing` plus up to `slack` seconds after the one before, shuffled
/// between the joints; widths (standard deviations) and magnitudes uniform in their
/// ranges, each with a random sign.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PulseDraw {
    pub per_joint: u32,
    pub spacing: f64,
    pub slack: f64,
    pub width: [f64; 2],
    pub amplitude: [f64; 2],
}

/// What a criterion perturbs.
#[derive(Debug, Clone, PartialEq)]
pub enum Perturbation {
    Sweeps(Vec<Sweep>),
    /// One level of `repetitions` runs, each with its own pulses.
    Pulses(PulseDraw),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Criterion {
    /// The key in `--json` (`model`, `velocity_noise`, ...).
    pub name: String,
    /// The leaderboard's column (`Model`, `Velocity noise`, ...).
    pub title: String,
    pub score: ScoreRule,
    pub repetitions: u32,
    pub perturbation: Perturbation,
}

impl Criterion {
    /// The sweeps (none for pulses).
    pub fn sweeps(&self) -> &[Sweep] {
        match &self.perturbation {
            Perturbation::Sweeps(s) => s,
            Perturbation::Pulses(_) => &[],
        }
    }

    /// The levels of the criterion: one per sweep level, or one for pulses.
    pub(crate) fn levels(&self) -> usize {
        match &self.perturbation {
            Perturbation::Sweeps(s) => s.iter().map(|s| s.levels as usize).sum(),
            Perturbation::Pulses(_) => 1,
        }
    }

    pub fn runs(&self) -> usize {
        self.levels() * self.repetitions as usize
    }
}

/// A protocol, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct Protocol {
    pub name: String,
    pub description: String,
    /// Simulated seconds per run.
    pub horizon: f64,
    /// The integration step; the torque is computed once per step and held.
    pub dt: f64,
    /// The motor's limit, unless the controller's scenario sets a lower one.
    pub torque_limit: Option<f64>,
    /// The torque is computed once per step and held over it (true, the DFKI
    /// platform's simulator), or at every RK stage from the state (false: continuous
    /// feedback, as the book simulates; sensors and a motor that are not ideal still
    /// sample it every step).
    pub hold: bool,
    /// `KEY=VALUE` assignments applied to the user's scenario, with their lines.
    pub nominal: Vec<(String, usize)>,
    pub success: Success,
    pub criteria: Vec<Criterion>,
    /// What the protocol scores: the criteria's runs, or one nominal run's performance.
    pub score: Score,
}

/// What a protocol scores.
#[derive(Debug, Clone, PartialEq)]
pub enum Score {
    /// Each criterion's share of successes, and their mean.
    Robustness,
    /// The nominal run's measures, combined by the rule (no criteria: `success` and
    /// `criteria` are not used).
    Performance(PerformanceRule),
}

impl Protocol {
    /// The performance rule, when the protocol scores one.
    pub fn performance(&self) -> Option<&PerformanceRule> {
        match &self.score {
            Score::Performance(rule) => Some(rule),
            Score::Robustness => None,
        }
    }
}

/// The kind of `[score]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
enum ScoreKind {
    Robustness,
    Performance,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ScoreFile {
    kind: ScoreKind,
    formula: Option<Formula>,
    height: Option<f64>,
    #[serde(default)]
    weights: BTreeMap<String, f64>,
    #[serde(default)]
    normalizers: BTreeMap<String, f64>,
}

/// A performance `[score]` checked: every measure named, weights finite and
/// non-negative, normalizers positive, the line within the arm's reach.
fn performance_rule(s: ScoreFile) -> Result<PerformanceRule, String> {
    let names: Vec<&str> = Measure::ALL.iter().map(|m| m.name()).collect();
    for name in s.weights.keys().chain(s.normalizers.keys()) {
        if !names.contains(&name.as_str()) {
            return Err(format!(
                "score: unknown measure {name:?}; the measures are {}",
                names.join(", ")
            ));
        }
    }
    let formula = s
        .formula
        .ok_or_else(|| "score: give formula = \"linear\" (version 1) or \"tanh\" (version 2)".to_string())?;
    let height = s.height.unwrap_or(0.9);
    if !(height.is_finite() && height > -1.0 && height < 1.0) {
        return Err(format!(
            "score.height = {height}: the line is a fraction of l1 + l2 above the shoulder, in (-1, 1)"
        ));
    }
    let mut terms = Vec::new();
    for measure in Measure::ALL {
        let weight = s.weights.get(measure.name()).copied().unwrap_or(0.0);
        if !(weight.is_finite() && weight >= 0.0) {
            return Err(format!(
                "score.weights.{} = {weight}: a weight is a non-negative number",
                measure.name()
            ));
        }
        let normalizer = s.normalizers.get(measure.name()).copied().unwrap_or(1.0);
        if !(normalizer.is_finite() && normalizer > 0.0) {
            return Err(format!(
                "score.normalizers.{} = {normalizer}: a normalizer is a positive number",
                measure.name()
            ));
        }
        terms.push(Term {
            measure,
            weight,
            normalizer,
        });
    }
    if terms.iter().all(|t| t.weight == 0.0) {
        return Err("score.weights: give at least one measure a positive weight".to_string());
    }
    Ok(PerformanceRule { height, formula, terms })
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ProtocolFile {
    name: String,
    #[serde(default)]
    description: String,
    horizon: f64,
    dt: f64,
    #[serde(default)]
    torque_limit: f64,
    #[serde(default = "held")]
    hold: bool,
    #[serde(default)]
    nominal: BTreeMap<String, Spanned<toml::Value>>,
    success: Option<Spanned<Success>>,
    #[serde(default)]
    criterion: Vec<Spanned<CriterionFile>>,
    score: Option<Spanned<ScoreFile>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CriterionFile {
    name: String,
    title: String,
    score: ScoreRule,
    #[serde(default = "one")]
    repetitions: u32,
    #[serde(default)]
    sweep: Vec<Spanned<SweepFile>>,
    pulses: Option<PulseDraw>,
}

fn one() -> u32 {
    1
}

fn held() -> bool {
    true
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    label: Option<String>,
    #[serde(default)]
    keys: Vec<String>,
    physical: Option<Physical>,
    from: f64,
    to: f64,
    levels: u32,
    #[serde(default)]
    set: BTreeMap<String, toml::Value>,
}

/// The line (from 1) of byte `at` in `text`.
fn line_of(text: &str, at: usize) -> usize {
    text[..at.min(text.len())].matches('\n').count() + 1
}

/// A TOML value as the text `--set` takes.
fn value_text(v: &toml::Value) -> Option<String> {
    match v {
        toml::Value::String(s) => Some(s.clone()),
        toml::Value::Float(f) => Some(format!("{f:?}")),
        toml::Value::Integer(i) => Some(i.to_string()),
        toml::Value::Boolean(b) => Some(b.to_string()),
        _ => None,
    }
}

impl Protocol {
    /// A built-in protocol by name, or a TOML file by path.
    pub fn load(name_or_path: &str) -> Result<Protocol, RobustnessError> {
        if let Some((_, text)) = PROTOCOLS.iter().find(|(n, _)| *n == name_or_path) {
            return Protocol::from_toml(text, &format!("protocol {name_or_path}"));
        }
        let path = Path::new(name_or_path);
        if !path.exists() {
            return Err(RobustnessError::Unknown {
                name: name_or_path.to_string(),
            });
        }
        let text = std::fs::read_to_string(path).map_err(|source| RobustnessError::Io {
            path: name_or_path.to_string(),
            source,
        })?;
        Protocol::from_toml(&text, name_or_path)
    }

    /// Parses and checks a protocol; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Protocol, RobustnessError> {
        let malformed = |span: Option<Range<usize>>, message: String| RobustnessError::Malformed {
            origin: origin.to_string(),
            line: span.map(|s| line_of(text, s.start)),
            message,
        };
        let file: ProtocolFile =
            toml::from_str(text).map_err(|e| malformed(e.span(), e.message().trim_end().to_string()))?;
        let whole = Some(0..0);
        one_line("name", &file.name).map_err(|e| malformed(whole.clone(), e.to_string()))?;
        if !file.description.is_empty() {
            one_line("description", &file.description).map_err(|e| malformed(whole.clone(), e.to_string()))?;
        }
        if !(file.horizon.is_finite() && file.horizon > 0.0 && file.horizon <= 1e6) {
            return Err(malformed(
                whole,
                format!("horizon = {}: must be in (0, 1e6] s", file.horizon),
            ));
        }
        if !(file.dt.is_finite() && file.dt >= 1e-6 && file.dt <= file.horizon) {
            return Err(malformed(
                whole,
                format!("dt = {}: must be at least 1e-6 s and at most the horizon", file.dt),
            ));
        }
        if !(file.torque_limit.is_finite() && file.torque_limit >= 0.0) {
            return Err(malformed(
                whole,
                format!(
                    "torque_limit = {}: must be 0 (none) or a limit in N m",
                    file.torque_limit
                ),
            ));
        }
        // Each nominal assignment is tried on a scenario here, so that a bad key or value
        // is reported with its line before anything runs.
        let mut probe = Scenario::default();
        let mut nominal = Vec::with_capacity(file.nominal.len());
        for (key, value) in &file.nominal {
            let span = Some(value.span());
            let shown = value_text(value.get_ref()).ok_or_else(|| {
                malformed(
                    span.clone(),
                    format!("nominal {key}: expected a number, a word or true/false"),
                )
            })?;
            let assignment = format!("{key}={shown}");
            if let Ok(owned) = Key::from_name(key)
                && PROTOCOL_KEYS.contains(&owned)
            {
                let message = match owned {
                    Key::PlantSeed => "each run's seed is drawn from --seed",
                    Key::SimDuration => "the protocol's horizon sets it",
                    _ => "the protocol's dt sets it (and the hold)",
                };
                return Err(malformed(span, format!("nominal \"{key}\": {message}")));
            }
            probe.set(&assignment).map_err(|e| {
                let message = match e {
                    ScenarioError::Set { error, .. } => format!("nominal \"{key}\" = {shown}: {error}"),
                    other => format!("nominal \"{key}\": {other}"),
                };
                malformed(span.clone(), message)
            })?;
            nominal.push((assignment, span.map_or(0, |s| line_of(text, s.start))));
        }
        let score = match file.score {
            Some(s) if s.get_ref().kind == ScoreKind::Performance => {
                let span = Some(s.span());
                if let Some(c) = file.criterion.first() {
                    return Err(malformed(
                        Some(c.span()),
                        "a performance protocol scores its nominal run only; remove the [[criterion]] tables, or give [score] kind = \"robustness\"".to_string(),
                    ));
                }
                Score::Performance(performance_rule(s.into_inner()).map_err(|m| malformed(span, m))?)
            }
            Some(s) => {
                let s = s.into_inner();
                if s.formula.is_some() || s.height.is_some() || !s.weights.is_empty() || !s.normalizers.is_empty() {
                    return Err(malformed(
                        whole.clone(),
                        "score: formula, height, weights and normalizers belong to kind = \"performance\"".to_string(),
                    ));
                }
                Score::Robustness
            }
            None => Score::Robustness,
        };
        let success = match (file.success, &score) {
            (Some(success), _) => {
                let success_span = Some(success.span());
                let success = success.into_inner();
                if !success.tolerance.iter().all(|t| t.is_finite() && *t > 0.0) {
                    return Err(malformed(
                        success_span,
                        "success.tolerance: four positive numbers".to_string(),
                    ));
                }
                success
            }
            // Not used by a performance score, which has its own line.
            (None, Score::Performance(_)) => Success {
                kind: SuccessKind::Final,
                tolerance: [0.1, 0.1, 0.5, 0.5],
            },
            (None, Score::Robustness) => {
                return Err(malformed(
                    whole,
                    "missing [success]: give kind and tolerance".to_string(),
                ));
            }
        };
        if file.criterion.is_empty() && score == Score::Robustness {
            return Err(malformed(whole, "no [[criterion]]".to_string()));
        }
        let mut criteria = Vec::with_capacity(file.criterion.len());
        for c in file.criterion {
            let span = c.span();
            let c = c.into_inner();
            let at = |span: &Range<usize>, error: CriterionError| RobustnessError::Criterion {
                origin: origin.to_string(),
                line: Some(line_of(text, span.start)),
                criterion: c.name.clone(),
                error: Box::new(error),
            };
            one_line("name", &c.name).map_err(|e| at(&span, e.into()))?;
            one_line("title", &c.title).map_err(|e| at(&span, e.into()))?;
            if criteria.iter().any(|k: &Criterion| k.name == c.name) || c.name == "overall" {
                return Err(at(&span, CriterionError::NameTaken));
            }
            if !(1..=100_000).contains(&c.repetitions) {
                return Err(at(&span, CriterionError::Repetitions(c.repetitions)));
            }
            let perturbation = match (c.pulses, c.sweep.is_empty()) {
                (Some(p), true) => Perturbation::Pulses(check_pulses(p, file.horizon).map_err(|e| at(&span, e))?),
                (None, false) => {
                    let mut sweeps = Vec::with_capacity(c.sweep.len());
                    for s in c.sweep {
                        let span = s.span();
                        sweeps.push(sweep_of(s.into_inner()).map_err(|e| at(&span, e))?);
                    }
                    Perturbation::Sweeps(sweeps)
                }
                _ => return Err(at(&span, CriterionError::Perturbation)),
            };
            criteria.push(Criterion {
                name: c.name,
                title: c.title,
                score: c.score,
                repetitions: c.repetitions,
                perturbation,
            });
        }
        let protocol = Protocol {
            name: file.name,
            description: file.description,
            horizon: file.horizon,
            dt: file.dt,
            torque_limit: (file.torque_limit > 0.0).then_some(file.torque_limit),
            hold: file.hold,
            nominal,
            success,
            criteria,
            score,
        };
        protocol.check_totals().map_err(|m| malformed(whole, m))?;
        Ok(protocol)
    }

    /// The totals within their bounds, with the figure and the limit: the runs (each
    /// one's record is kept), and the steps of all of them (as a map's are).
    fn check_totals(&self) -> Result<(), String> {
        let runs: u128 = self
            .criteria
            .iter()
            .map(|c| c.levels() as u128 * u128::from(c.repetitions))
            .sum();
        if runs > u128::from(MAX_RUNS) {
            let each: Vec<String> = self
                .criteria
                .iter()
                .map(|c| format!("{} {} x {}", c.name, c.levels(), c.repetitions))
                .collect();
            return Err(format!(
                "{runs} runs (levels x repetitions: {}), more than the {MAX_RUNS} a protocol may have; give fewer levels or repetitions",
                each.join(", ")
            ));
        }
        let steps = self.steps() as f64;
        let total = runs as f64 * steps;
        if total > MAX_STEPS {
            return Err(format!(
                "{runs} runs of {steps} steps (horizon {} s at dt = {} s) is {total:.3e} steps, more than the {:.3e} (2^40) a protocol may take; give fewer runs, a shorter horizon or a larger dt",
                self.horizon, self.dt, MAX_STEPS
            ));
        }
        Ok(())
    }

    /// All runs of the protocol.
    pub fn runs(&self) -> usize {
        self.criteria.iter().map(Criterion::runs).sum()
    }

    /// Steps per run.
    pub fn steps(&self) -> u64 {
        (self.horizon / self.dt).round() as u64
    }
}

/// A criterion of a protocol file that cannot be run as written.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CriterionError {
    /// Another criterion has the name, or it is `overall`.
    #[error("the name is taken")]
    NameTaken,
    /// Repetitions outside 1 to 100000.
    #[error("repetitions = {0}: must be 1 to 100000")]
    Repetitions(u32),
    /// Both sweeps and pulses, or neither.
    #[error("give either [[criterion.sweep]] tables or one [criterion.pulses]")]
    Perturbation,
    /// Pulses per joint outside 1 to 1000.
    #[error("pulses.per_joint = {0}: must be 1 to 1000")]
    PerJoint(u32),
    /// A spacing, slack, width or amplitude that is negative or not a number.
    #[error("pulses: spacing, slack, widths and amplitudes must be non-negative numbers, widths positive")]
    PulseNumbers,
    /// A width or amplitude range whose minimum exceeds its maximum.
    #[error("pulses: width and amplitude are [min, max] ranges")]
    PulseRanges,
    /// The pulses' centres do not fit in the horizon.
    #[error(
        "pulses: {centres} centres {spacing} s apart (plus slack) need {need} s, more than the horizon of {horizon} s"
    )]
    PulsesPastHorizon {
        /// The pulses of a run, on both joints.
        centres: u32,
        /// The spacing of their centres, s.
        spacing: f64,
        /// The time they need, slack included, s.
        need: f64,
        /// The protocol's horizon, s.
        horizon: f64,
    },
    /// Levels outside 1 to 100000.
    #[error("levels = {0}: must be 1 to 100000")]
    Levels(u32),
    /// A sweep's `from` or `to` is not a finite number.
    #[error("from and to must be numbers")]
    FromTo,
    /// A physical parameter's factor that is not positive.
    #[error("a physical parameter's levels are positive factors on its nominal value")]
    PhysicalFactors,
    /// A key the sweep names is not a (numeric) key.
    #[error("{0}")]
    Key(KeyError),
    /// A level outside a swept key's range.
    #[error("{name} = {value}: {error}")]
    Level {
        /// The key, as the file names it.
        name: String,
        /// The level, `from` or `to`.
        value: f64,
        /// What is wrong with it.
        error: KeyError,
    },
    /// Both keys and a physical parameter, or neither.
    #[error("give either keys = [..] or physical = \"..\"")]
    Target,
    /// A key the protocol sets on every run, named by a sweep.
    #[error("{}", owned_key_message(*.0))]
    Owned(Key),
    /// A key the protocol sets on every run, named by a sweep's `set`.
    #[error("set: {}", owned_key_message(*.0))]
    SetOwned(Key),
    /// A name, title or label that is not one line of text.
    #[error(transparent)]
    Text(#[from] TextError),
    /// A `set` of the pulses, which a level cannot hold.
    #[error("set: {0} cannot be set with a level")]
    SetPulses(String),
    /// A `set` value that is not a number, a word or a flag.
    #[error("set {0}: expected a number, a word or true/false")]
    SetValue(String),
    /// A `set` value its key refuses.
    #[error("set {name}: {error}")]
    Set {
        /// The key, as the file names it.
        name: String,
        /// What is wrong with the value.
        error: KeyError,
    },
}

fn check_pulses(p: PulseDraw, horizon: f64) -> Result<PulseDraw, CriterionError> {
    let ok = |v: f64| v.is_finite() && v >= 0.0;
    if !(1..=1000).contains(&p.per_joint) {
        return Err(CriterionError::PerJoint(p.per_joint));
    }
    if !(ok(p.spacing)
        && ok(p.slack)
        && p.width.iter().all(|&w| ok(w) && w > 0.0)
        && p.amplitude.iter().all(|&a| ok(a)))
    {
        return Err(CriterionError::PulseNumbers);
    }
    if p.width[0] > p.width[1] || p.amplitude[0] > p.amplitude[1] {
        return Err(CriterionError::PulseRanges);
    }
    let last = f64::from(2 * p.per_joint) * (p.spacing + p.slack);
    if last > horizon {
        return Err(CriterionError::PulsesPastHorizon {
            centres: 2 * p.per_joint,
            spacing: p.spacing,
            need: last,
            horizon,
        });
    }
    Ok(p)
}

fn sweep_of(s: SweepFile) -> Result<Sweep, CriterionError> {
    if !(1..=100_000).contains(&s.levels) {
        return Err(CriterionError::Levels(s.levels));
    }
    if !(s.from.is_finite() && s.to.is_finite()) {
        return Err(CriterionError::FromTo);
    }
    let (target, label) = match (s.physical, s.keys.is_empty()) {
        (Some(p), true) => {
            if !(s.from > 0.0 && s.to > 0.0) {
                return Err(CriterionError::PhysicalFactors);
            }
            (Target::Physical(p), format!("{p:?}").to_lowercase())
        }
        (None, false) => {
            let mut keys = Vec::with_capacity(s.keys.len());
            for name in &s.keys {
                let key = Key::number_from_name(name).map_err(CriterionError::Key)?;
                if PROTOCOL_KEYS.contains(&key) {
                    return Err(CriterionError::Owned(key));
                }
                for value in [s.from, s.to] {
                    key.check(value).map_err(|error| CriterionError::Level {
                        name: name.clone(),
                        value,
                        error,
                    })?;
                }
                keys.push(key);
            }
            (Target::Keys(keys), s.keys.join(", "))
        }
        _ => return Err(CriterionError::Target),
    };
    let mut set = Vec::with_capacity(s.set.len());
    for (name, v) in &s.set {
        let key = Key::from_name(name).map_err(CriterionError::Key)?;
        if PROTOCOL_KEYS.contains(&key) {
            return Err(CriterionError::SetOwned(key));
        }
        if matches!(key.kind(), Kind::Pulses) {
            return Err(CriterionError::SetPulses(name.clone()));
        }
        let text = value_text(v).ok_or_else(|| CriterionError::SetValue(name.clone()))?;
        let value = key.parse(&text).map_err(|error| CriterionError::Set {
            name: name.clone(),
            error,
        })?;
        set.push((key, value));
    }
    if let Some(label) = &s.label {
        one_line("label", label)?;
    }
    Ok(Sweep {
        label: s.label.unwrap_or(label),
        target,
        from: s.from,
        to: s.to,
        levels: s.levels,
        set,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_builtin_protocols_load() {
        let v1 = Protocol::load("dfki-v1").expect("v1");
        assert_eq!(v1.runs(), 210 + 210 + 210 + 21 + 21);
        assert_eq!(v1.steps(), 5000);
        let v2 = Protocol::load("dfki-v2").expect("v2");
        assert_eq!(v2.runs(), 672 + 50);
        assert_eq!(v2.success.kind, SuccessKind::Final);
    }

    #[test]
    fn linspace_levels_end_exactly() {
        let s = Sweep {
            label: String::new(),
            target: Target::Keys(vec![]),
            from: 0.1,
            to: 2.0,
            levels: 21,
            set: vec![],
        };
        assert_eq!(s.value(0), 0.1);
        assert_eq!(s.value(20), 2.0);
        assert!((s.value(10) - 1.05).abs() < 1e-15);
    }

    #[test]
    fn a_bad_key_is_reported_with_its_line() {
        let text = "name = \"x\"\nhorizon = 1.0\ndt = 0.01\n[nominal]\n\"gains.kq\" = 3.0\n[success]\nkind = \"any\"\ntolerance = [0.1, 0.1, 0.5, 0.5]\n[[criterion]]\nname = \"a\"\ntitle = \"A\"\nscore = \"successes\"\n[[criterion.sweep]]\nkeys = [\"gains.kp\"]\nfrom = 1.0\nto = 2.0\nlevels = 3\n";
        match Protocol::from_toml(text, "t.toml") {
            Err(RobustnessError::Malformed { line, message, .. }) => {
                assert_eq!(line, Some(5), "{message}");
            }
            other => panic!("{other:?}"),
        }
        let bad_sweep = text.replace("\"gains.kp\"]", "\"gains.kz\"]");
        let bad_sweep = bad_sweep.replace("\"gains.kq\"", "\"gains.kp\"");
        match Protocol::from_toml(&bad_sweep, "t.toml") {
            Err(RobustnessError::Criterion {
                line, criterion, error, ..
            }) => {
                assert_eq!((line, criterion.as_str()), (Some(13), "a"));
                assert_eq!(*error, CriterionError::Key(KeyError::UnknownNumber("gains.kz".into())));
            }
            other => panic!("{other:?}"),
        }
    }
}
