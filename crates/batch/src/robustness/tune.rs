//! Automatic tuning: the scenario keys that give the highest robustness score, found
//! by CMA-ES (the `cmaes` crate): a derivative-free search that adapts its own step
//! sizes and correlations, suited to a score that is a step function of the keys (a
//! count of successful runs) and to a handful of keys; seeded, so a tune is
//! reproducible.

use std::cell::RefCell;

use cmaes::{CMAESOptions, DVector};
use thiserror::Error;

use super::performance::performance;
use super::{Engine, Protocol, RobustnessError, scores};
use pendubot_core::scenario::{Key, KeyError, Range, Scenario};

/// A key to tune and its search interval; `log` searches it on a logarithmic scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TuneKey {
    pub key: Key,
    pub min: f64,
    pub max: f64,
    pub log: bool,
}

/// A key to tune that names no interval to search; `text` is the entry as given.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TuneKeyError {
    /// Not a numeric key.
    #[error("{0}")]
    Key(KeyError),
    /// A key the protocol sets on every run: every trial would share one score.
    #[error(
        "{key}: the protocol owns it (it sets the plant, sensors, motor, disturbances, start and step of every run), so every trial would share one score; tune the controller's keys: {keys}",
        key = .0,
        keys = tunable_keys()
    )]
    ProtocolOwns(Key),
    /// The key holds no number.
    #[error("{0} is not a number")]
    NotANumber(Key),
    /// Neither `KEY` nor `KEY:MIN:MAX`.
    #[error("{text}: expected KEY or KEY:MIN:MAX, for example gains.ke:1:40")]
    Syntax {
        /// The entry.
        text: String,
    },
    /// A bound that is not a finite number.
    #[error("{text}: '{bound}' is not a finite number")]
    NotFinite {
        /// The entry.
        text: String,
        /// The bound, as given.
        bound: String,
    },
    /// `MIN` is not below `MAX`.
    #[error("{text}: the interval {min}..{max} is empty; MIN must be below MAX")]
    Empty {
        /// The entry.
        text: String,
        /// The lower bound.
        min: f64,
        /// The upper bound.
        max: f64,
    },
    /// A bound outside the key's range.
    #[error("{text}: {value} is outside {key}'s range {range}")]
    OutOfRange {
        /// The entry.
        text: String,
        /// The bound.
        value: f64,
        /// The key.
        key: Key,
        /// The key's range.
        range: Range,
    },
}

impl TuneKey {
    /// `KEY` or `KEY:MIN:MAX`. Without bounds: the key's range, or where that spans more
    /// than two decades from a positive minimum (the gains' (0, 1e6]), a decade either
    /// side of the scenario's value, on a log scale.
    pub fn parse(text: &str, scenario: &Scenario) -> Result<TuneKey, TuneKeyError> {
        let parts: Vec<&str> = text.split(':').map(str::trim).collect();
        let key = Key::number_from_name(parts[0]).map_err(TuneKeyError::Key)?;
        if super::engine::protocol_owns(key) {
            return Err(TuneKeyError::ProtocolOwns(key));
        }
        let range = key.range().ok_or(TuneKeyError::NotANumber(key))?;
        let (min, max) = match parts[..] {
            [_] => {
                let value = key.number(scenario).unwrap_or(range.max);
                if range.max / range.min.max(f64::MIN_POSITIVE) > 100.0 && value > 0.0 {
                    ((value / 10.0).max(range.min), (value * 10.0).min(range.max))
                } else {
                    (range.min, range.max)
                }
            }
            [_, min, max] => {
                let number = |s: &str| {
                    s.parse::<f64>()
                        .ok()
                        .filter(|v| v.is_finite())
                        .ok_or_else(|| TuneKeyError::NotFinite {
                            text: text.to_string(),
                            bound: s.to_string(),
                        })
                };
                (number(min)?, number(max)?)
            }
            _ => return Err(TuneKeyError::Syntax { text: text.to_string() }),
        };
        if min >= max {
            return Err(TuneKeyError::Empty {
                text: text.to_string(),
                min,
                max,
            });
        }
        for value in [min, max] {
            if !range.contains(value) {
                return Err(TuneKeyError::OutOfRange {
                    text: text.to_string(),
                    value,
                    key,
                    range,
                });
            }
        }
        // A positive interval over two decades or more: search it in logarithms.
        let log = min > 0.0 && max / min >= 100.0;
        Ok(TuneKey { key, min, max, log })
    }

    /// The key's value at `z` in [0, 1] (clamped) of its interval.
    pub fn value(&self, z: f64) -> f64 {
        let z = z.clamp(0.0, 1.0);
        if self.log {
            (self.min.ln() + z * (self.max.ln() - self.min.ln())).exp()
        } else {
            self.min + z * (self.max - self.min)
        }
    }

    /// Where `value` lies in the interval, in [0, 1].
    pub(crate) fn position(&self, value: f64) -> f64 {
        let z = if self.log {
            (value.ln() - self.min.ln()) / (self.max.ln() - self.min.ln())
        } else {
            (value - self.min) / (self.max - self.min)
        };
        if z.is_finite() { z.clamp(0.0, 1.0) } else { 0.5 }
    }
}

/// One evaluation: the keys' values and the overall score (None: the scenario was
/// refused there, e.g. no stabilizing LQR).
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    pub values: Vec<f64>,
    pub score: Option<f64>,
}

/// What a tune found.
#[derive(Debug, Clone)]
pub struct Tuned {
    pub best: Trial,
    pub scenario: Scenario,
    pub evaluations: usize,
    pub generations: usize,
    /// Why the first refused scenario was refused (None: none was).
    pub first_refusal: Option<String>,
}

/// The scenario with `keys` set to `values`.
fn with_values(scenario: &Scenario, keys: &[TuneKey], values: &[f64]) -> Result<Scenario, RobustnessError> {
    let mut s = scenario.clone();
    for (k, v) in keys.iter().zip(values) {
        s.set_number(k.key, *v)
            .map_err(|e| RobustnessError::Tune(format!("{} = {v}: {e}", k.key)))?;
    }
    Ok(s)
}

/// The protocol's score of `scenario` with `values` (the overall robustness score, or
/// the nominal run's performance score), or why it is refused there.
fn score_of(
    protocol: &Protocol,
    scenario: &Scenario,
    keys: &[TuneKey],
    values: &[f64],
    seed: u32,
) -> Result<Result<f64, String>, RobustnessError> {
    let s = with_values(scenario, keys, values)?;
    if let Err(e) = s.setup() {
        return Ok(Err(e.to_string()));
    }
    let engine = match Engine::new(protocol.clone(), &s, seed) {
        Ok(engine) => engine,
        Err(RobustnessError::Interrupted(e)) => return Err(RobustnessError::Interrupted(e)),
        Err(e) => return Ok(Err(e.to_string())),
    };
    if let Some(rule) = protocol.performance() {
        return match performance(&engine, rule) {
            Ok(p) => Ok(Ok(p.score)),
            Err(RobustnessError::Interrupted(e)) => Err(RobustnessError::Interrupted(e)),
            Err(e) => Ok(Err(e.to_string())),
        };
    }
    match engine.run_cpu(&mut |_| Ok(())) {
        Ok(records) => Ok(Ok(scores(protocol, &records).overall)),
        Err(RobustnessError::Interrupted(e)) => Err(RobustnessError::Interrupted(e)),
        Err(e) => Ok(Err(e.to_string())),
    }
}

/// Searches `keys` for the highest overall score of `protocol` within `budget`
/// evaluations (each one whole protocol run; whole generations of CMA-ES's default
/// population only), from the scenario's own values;
/// `progress` hears of every generation (its number, evaluations so far, the best
/// trial so far). The same seed gives the same search and the same result.
pub fn tune(
    protocol: &Protocol,
    scenario: &Scenario,
    keys: &[TuneKey],
    budget: usize,
    seed: u32,
    progress: &mut dyn FnMut(usize, usize, &Trial),
) -> Result<Tuned, RobustnessError> {
    if keys.is_empty() {
        return Err(RobustnessError::Tune("give at least one key to tune".to_string()));
    }
    let first_refusal: RefCell<Option<String>> = RefCell::new(None);
    let scored = |result: Result<f64, String>| -> Option<f64> {
        match result {
            Ok(score) => Some(score),
            Err(why) => {
                first_refusal.borrow_mut().get_or_insert(why);
                None
            }
        }
    };
    let start: Vec<f64> = keys
        .iter()
        .map(|k| k.position(k.key.number(scenario).unwrap_or(k.value(0.5))))
        .collect();
    let values_at = |z: &[f64]| -> Vec<f64> { keys.iter().zip(z).map(|(k, z)| k.value(*z)).collect() };
    let first = values_at(&start);
    let mut best = Trial {
        score: scored(score_of(protocol, scenario, keys, &first, seed)?),
        values: first,
    };
    progress(0, 1, &best);
    // The objective records its trials here, for the progress between generations.
    let trials: RefCell<Vec<Trial>> = RefCell::new(Vec::new());
    let failure: RefCell<Option<RobustnessError>> = RefCell::new(None);
    let objective = |z: &DVector<f64>| -> f64 {
        if failure.borrow().is_some() {
            return 0.0;
        }
        let values = values_at(z.as_slice());
        match score_of(protocol, scenario, keys, &values, seed) {
            Ok(result) => {
                let score = scored(result);
                trials.borrow_mut().push(Trial { values, score });
                // CMA-ES minimizes; a refused point is worse than any score.
                score.map_or(1.0, |s| -s)
            }
            Err(e) => {
                *failure.borrow_mut() = Some(e);
                0.0
            }
        }
    };
    // CMA-ES's default population, 4 + 3 ln n, set so that the budget is kept whole:
    // a generation starts only if all of it fits.
    let population = 4 + (3.0 * (keys.len() as f64).ln()).floor() as usize;
    let mut cmaes = CMAESOptions::new(start.clone(), 0.2)
        .seed(u64::from(seed))
        .population_size(population)
        .build(objective)
        .map_err(|e| RobustnessError::Tune(format!("CMA-ES: {e:?}")))?;
    let mut generations = 0;
    while 1 + cmaes.function_evals() + population <= budget {
        let done = cmaes.next();
        generations += 1;
        if let Some(e) = failure.borrow_mut().take() {
            return Err(e);
        }
        for trial in trials.borrow_mut().drain(..) {
            if trial.score.unwrap_or(-1.0) > best.score.unwrap_or(-1.0) {
                best = trial;
            }
        }
        progress(generations, 1 + cmaes.function_evals(), &best);
        if done.is_some() {
            break;
        }
    }
    let evaluations = 1 + cmaes.function_evals();
    drop(cmaes);
    Ok(Tuned {
        scenario: with_values(scenario, keys, &best.values)?,
        best,
        evaluations,
        generations,
        first_refusal: first_refusal.into_inner(),
    })
}

/// The numeric keys a protocol leaves to the controller, for the message.
fn tunable_keys() -> String {
    let keys: Vec<&str> = Key::numeric()
        .filter(|k| !super::engine::protocol_owns(*k))
        .map(Key::name)
        .collect();
    keys.join(", ")
}
