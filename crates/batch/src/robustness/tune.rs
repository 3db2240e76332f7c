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

/// One evaluation: the keys' values, the objective's score and each protocol's
/// (None: the scenario was refused there, e.g. no stabilizing LQR).
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    pub values: Vec<f64>,
    /// The weighted sum of `scores`.
    pub score: Option<f64>,
    /// Each protocol's score, in the order of the objective.
    pub scores: Option<Vec<f64>>,
    /// The search it belongs to (0 for the first; each restart counts one up).
    pub search: usize,
}

/// What a tune searches for: the weighted sum of protocols' scores (each the overall
/// robustness score, or a performance protocol's score).
#[derive(Debug, Clone)]
pub struct Objective {
    /// The protocols and their weights.
    pub terms: Vec<(Protocol, f64)>,
}

impl Objective {
    /// One protocol's score, weight 1.
    pub fn single(protocol: Protocol) -> Objective {
        Objective {
            terms: vec![(protocol, 1.0)],
        }
    }
}

/// How a tune searches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Search {
    /// Protocol runs (evaluations of the objective) at most, over every search.
    pub budget: usize,
    /// The seed of the searches and of every noise draw.
    pub seed: u32,
    /// Searches, each with its share of the budget: the first from the scenario's
    /// values, each further one from a point drawn in the keys' box from its own
    /// seed (seed + 1, seed + 2, ...).
    pub searches: usize,
}

impl Search {
    /// The evaluations one search gets: its share of the budget.
    pub fn share(&self) -> usize {
        self.budget / self.searches.max(1)
    }
}

/// CMA-ES's default population for `keys` keys, 4 + 3 ln n.
pub fn population(keys: usize) -> usize {
    4 + (3.0 * (keys.max(1) as f64).ln()).floor() as usize
}

/// What a tune found.
#[derive(Debug, Clone)]
pub struct Tuned {
    pub best: Trial,
    pub scenario: Scenario,
    pub evaluations: usize,
    pub generations: usize,
    /// Every trial, in the order they were made.
    pub trials: Vec<Trial>,
    /// Why the first refused scenario was refused (None: none was).
    pub first_refusal: Option<String>,
}

impl Tuned {
    /// The keys whose best value lies within 1% of its interval from a bound: the
    /// search would have gone further there. Each with the bound it touches.
    pub fn binding(&self, keys: &[TuneKey]) -> Vec<(TuneKey, f64)> {
        keys.iter()
            .zip(&self.best.values)
            .filter_map(|(k, &v)| {
                let z = k.position(v);
                if z <= 0.01 {
                    Some((*k, k.min))
                } else if z >= 0.99 {
                    Some((*k, k.max))
                } else {
                    None
                }
            })
            .collect()
    }

    /// The trials no other trial beats on every protocol of the objective (each
    /// scored on all), in the order of the first protocol's score, best first.
    pub fn pareto(&self) -> Vec<&Trial> {
        let scored: Vec<(&Trial, &Vec<f64>)> = self
            .trials
            .iter()
            .filter_map(|t| Some((t, t.scores.as_ref()?)))
            .collect();
        let dominated = |a: &[f64]| {
            scored
                .iter()
                .any(|(_, b)| b.iter().zip(a).all(|(x, y)| x >= y) && b.iter().zip(a).any(|(x, y)| x > y))
        };
        let mut front: Vec<&Trial> = scored.iter().filter(|(_, s)| !dominated(s)).map(|(t, _)| *t).collect();
        let first = |t: &Trial| {
            t.scores
                .as_ref()
                .and_then(|s| s.first().copied())
                .unwrap_or(f64::NEG_INFINITY)
        };
        front.sort_by(|a, b| first(b).total_cmp(&first(a)));
        // One trial for each point of the front.
        front.dedup_by(|a, b| a.scores == b.scores);
        front
    }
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
fn score_of(protocol: &Protocol, scenario: &Scenario, seed: u32) -> Result<Result<f64, String>, RobustnessError> {
    if let Err(e) = scenario.setup() {
        return Ok(Err(e.to_string()));
    }
    let engine = match Engine::new(protocol.clone(), scenario, seed) {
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

/// Every protocol's score of `scenario` with `values`, or why it is refused.
fn scores_of(
    objective: &Objective,
    scenario: &Scenario,
    keys: &[TuneKey],
    values: &[f64],
    seed: u32,
) -> Result<Result<Vec<f64>, String>, RobustnessError> {
    let s = with_values(scenario, keys, values)?;
    let mut out = Vec::with_capacity(objective.terms.len());
    for (protocol, _) in &objective.terms {
        match score_of(protocol, &s, seed)? {
            Ok(score) => out.push(score),
            Err(why) => return Ok(Err(why)),
        }
    }
    Ok(Ok(out))
}

/// `made` becomes the best where there is none yet or it scores higher (a refused
/// trial scores below every score).
fn keep_best(best: &mut Option<Trial>, made: &Trial) {
    let score = |t: &Trial| t.score.unwrap_or(-1.0);
    if best.as_ref().is_none_or(|b| score(made) > score(b)) {
        *best = Some(made.clone());
    }
}

/// A point in the unit box drawn from `seed` (SplitMix64: small, and the same on
/// every machine).
fn drawn_start(n: usize, seed: u64) -> Vec<f64> {
    let mut state = seed;
    (0..n)
        .map(|_| {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 53) as f64
        })
        .collect()
}

/// Searches `keys` for the highest score of `objective` within `search.budget`
/// evaluations (each one run of every protocol of the objective; whole generations of
/// CMA-ES's default population only), in `search.searches` searches;
/// `progress` hears of every generation (the search, its generation, evaluations so
/// far in all, the best trial so far). The same seed gives the same search and the
/// same result.
pub fn tune(
    objective: &Objective,
    scenario: &Scenario,
    keys: &[TuneKey],
    search: Search,
    progress: &mut dyn FnMut(usize, usize, usize, &Trial),
) -> Result<Tuned, RobustnessError> {
    if keys.is_empty() {
        return Err(RobustnessError::Tune("give at least one key to tune".to_string()));
    }
    if objective.terms.is_empty() {
        return Err(RobustnessError::Tune("give at least one protocol to score".to_string()));
    }
    let first_refusal: RefCell<Option<String>> = RefCell::new(None);
    let seed = search.seed;
    let weighted = |scores: &[f64]| -> f64 { objective.terms.iter().zip(scores).map(|((_, w), s)| w * s).sum() };
    let values_at = |z: &[f64]| -> Vec<f64> { keys.iter().zip(z).map(|(k, z)| k.value(*z)).collect() };
    let trial = |values: Vec<f64>, result: Result<Vec<f64>, String>, search: usize| -> Trial {
        match result {
            Ok(scores) => Trial {
                values,
                score: Some(weighted(&scores)),
                scores: Some(scores),
                search,
            },
            Err(why) => {
                first_refusal.borrow_mut().get_or_insert(why);
                Trial {
                    values,
                    score: None,
                    scores: None,
                    search,
                }
            }
        }
    };
    let own: Vec<f64> = keys
        .iter()
        .map(|k| k.position(k.key.number(scenario).unwrap_or(k.value(0.5))))
        .collect();
    let population = population(keys.len());
    let share = search.share();
    let mut all: Vec<Trial> = Vec::new();
    let mut best: Option<Trial> = None;
    let mut generations = 0;
    for index in 0..search.searches.max(1) {
        let start = if index == 0 {
            own.clone()
        } else {
            drawn_start(keys.len(), u64::from(seed) + index as u64)
        };
        let first = values_at(&start);
        let result = scores_of(objective, scenario, keys, &first, seed)?;
        let made = trial(first, result, index);
        keep_best(&mut best, &made);
        all.push(made);
        if let Some(b) = &best {
            progress(index, 0, all.len(), b);
        }
        // The objective records its trials here, for the progress between generations.
        let trials: RefCell<Vec<Trial>> = RefCell::new(Vec::new());
        let failure: RefCell<Option<RobustnessError>> = RefCell::new(None);
        let evaluate = |z: &DVector<f64>| -> f64 {
            if failure.borrow().is_some() {
                return 0.0;
            }
            let values = values_at(z.as_slice());
            match scores_of(objective, scenario, keys, &values, seed) {
                Ok(result) => {
                    let made = trial(values, result, index);
                    let score = made.score;
                    trials.borrow_mut().push(made);
                    // CMA-ES minimizes; a refused point is worse than any score.
                    score.map_or(1.0, |s| -s)
                }
                Err(e) => {
                    *failure.borrow_mut() = Some(e);
                    0.0
                }
            }
        };
        let mut cmaes = CMAESOptions::new(start.clone(), 0.2)
            .seed(u64::from(seed) + index as u64)
            .population_size(population)
            .build(evaluate)
            .map_err(|e| RobustnessError::Tune(format!("CMA-ES: {e:?}")))?;
        let mut generation = 0;
        // A generation starts only if all of it fits in this search's share.
        while 1 + cmaes.function_evals() + population <= share {
            let done = cmaes.next();
            generation += 1;
            generations += 1;
            if let Some(e) = failure.borrow_mut().take() {
                return Err(e);
            }
            for made in trials.borrow_mut().drain(..) {
                keep_best(&mut best, &made);
                all.push(made);
            }
            if let Some(b) = &best {
                progress(index, generation, all.len(), b);
            }
            if done.is_some() {
                break;
            }
        }
    }
    let best = best.ok_or_else(|| RobustnessError::Tune("no trial was made".to_string()))?;
    Ok(Tuned {
        scenario: with_values(scenario, keys, &best.values)?,
        best,
        evaluations: all.len(),
        generations,
        trials: all,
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
