//! Lessons: a title and a list of steps, each a scenario (a preset, a file, or changes
//! to the previous step's), a time range or a time scale, and a caption. A lesson is
//! validated whole when it is loaded (every step's scenario built), so a bad step is
//! refused before any window opens.
//!
//! ```toml
//! title = "The swing-up"
//! [[step]]
//! scenario = "book-sim"
//! from = 0
//! to = 60
//! time_scale = 5
//! caption = "E - E_top rises to zero while V falls."
//! [[step]]
//! set = ["gains.ke=32"]
//! caption = "A larger kE."
//! ```

use std::path::Path;

use serde::Deserialize;
use thiserror::Error;
use toml::Spanned;

use super::{PRESETS, Scenario, ScenarioError};

/// The built-in lessons: (name, TOML text), the files under `assets/lessons/`.
pub const LESSONS: [(&str, &str); 1] = [("chapter5", include_str!("../../../../assets/lessons/chapter5.toml"))];

/// The most steps a step's `from` may ask the simulation to run at once (it is run
/// in one go when the step starts, every sample kept for the traces).
pub(crate) const MAX_FAST_FORWARD_STEPS: f64 = 1e6;
/// The most lines a caption may have: it is read from the back of a room.
pub(crate) const MAX_CAPTION_LINES: usize = 8;
/// The time scales the app runs at: its slider, `app --time-scale` and a lesson step.
pub const TIME_SCALES: (f64, f64) = (0.1, 100.0);

/// The names of the built-in lessons.
pub fn lesson_names() -> Vec<&'static str> {
    LESSONS.iter().map(|(n, _)| *n).collect()
}

/// A lesson, every step's scenario built and checked.
#[derive(Debug, Clone, PartialEq)]
pub struct Lesson {
    /// The lesson's title.
    pub title: String,
    /// Where it came from (`built-in lesson chapter5` or the file), for messages.
    pub origin: String,
    /// The steps, in order.
    pub steps: Vec<LessonStep>,
}

/// One step: what runs, from when to when, how fast, and what the caption says.
#[derive(Debug, Clone, PartialEq)]
pub struct LessonStep {
    /// The scenario the step runs, validated.
    pub scenario: Scenario,
    /// Where the step starts: the simulation runs there at once (s).
    pub from: f64,
    /// Where it pauses (s); None: it plays on.
    pub to: Option<f64>,
    /// The time scale it plays at; None: the one in use.
    pub time_scale: Option<f64>,
    /// What the step says, a few lines at most.
    pub caption: String,
    /// The line of its `[[step]]` header in the file.
    pub line: usize,
}

/// A lesson that cannot be loaded, with where it is wrong.
#[derive(Debug, Error)]
pub enum LessonError {
    /// The name is neither a built-in lesson nor a file.
    #[error("unknown lesson '{name}': not a built-in lesson ({}) and no such file", lesson_names().join(", "))]
    Unknown {
        /// The name, as given.
        name: String,
    },
    /// The file exists but cannot be read.
    #[error("cannot read lesson file {path}: {source}")]
    Io {
        /// The file, as given.
        path: String,
        /// Why it cannot be read.
        #[source]
        source: std::io::Error,
    },
    /// Something wrong with the lesson as a whole (no title, no steps, not TOML).
    #[error("lesson {origin}{}: {message}", line.map(|l| format!(" (line {l})")).unwrap_or_default())]
    Lesson {
        /// The lesson, for the message.
        origin: String,
        /// The line in the file, where one is known.
        line: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// Something wrong in one step: its number (from 1) and the line in the file.
    #[error("lesson {origin}, step {step} (line {line}): {message}")]
    Step {
        /// The lesson, for the message.
        origin: String,
        /// The step's number, from 1.
        step: usize,
        /// The line in the file.
        line: usize,
        /// What is wrong.
        message: String,
    },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLesson {
    #[serde(default)]
    title: String,
    #[serde(default)]
    step: Vec<RawStep>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStep {
    scenario: Option<Spanned<String>>,
    #[serde(default)]
    set: Vec<Spanned<String>>,
    from: Option<Spanned<f64>>,
    to: Option<Spanned<f64>>,
    time_scale: Option<Spanned<f64>>,
    caption: Option<Spanned<String>>,
}

impl Lesson {
    /// A built-in lesson by name, or a lesson file by path (its scenario files are
    /// found relative to it).
    pub fn load(name_or_path: &str) -> Result<Lesson, LessonError> {
        if let Some((name, text)) = LESSONS.iter().find(|(n, _)| *n == name_or_path) {
            return Lesson::from_toml(text, &format!("built-in {name}"), None);
        }
        let path = Path::new(name_or_path);
        if !path.exists() {
            return Err(LessonError::Unknown {
                name: name_or_path.to_string(),
            });
        }
        let text = std::fs::read_to_string(path).map_err(|source| LessonError::Io {
            path: name_or_path.to_string(),
            source,
        })?;
        Lesson::from_toml(&text, name_or_path, path.parent())
    }

    /// Parses and checks a lesson; `origin` names it in errors, `dir` is where its
    /// scenario files are (None: as given, from the current folder).
    pub fn from_toml(text: &str, origin: &str, dir: Option<&Path>) -> Result<Lesson, LessonError> {
        let headers = step_lines(text);
        let raw: RawLesson = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| line_of(text, s.start));
            let message = e.message().trim_end().to_string();
            // The step the error lies in: the last header before its line.
            let step = line.and_then(|l| headers.iter().rposition(|&h| h <= l));
            match (step, line) {
                (Some(i), Some(line)) => LessonError::Step {
                    origin: origin.to_string(),
                    step: i + 1,
                    line,
                    message,
                },
                _ => LessonError::Lesson {
                    origin: origin.to_string(),
                    line,
                    message,
                },
            }
        })?;
        let whole = |message: String| LessonError::Lesson {
            origin: origin.to_string(),
            line: None,
            message,
        };
        if raw.title.trim().is_empty() {
            return Err(whole("no title: give one, e.g. title = \"The swing-up\"".into()));
        }
        if raw.step.is_empty() {
            return Err(whole(
                "no steps: give at least one [[step]] with a scenario and a caption".into(),
            ));
        }
        let mut steps: Vec<LessonStep> = Vec::with_capacity(raw.step.len());
        for (i, step) in raw.step.into_iter().enumerate() {
            let header = headers.get(i).copied().unwrap_or(1);
            let fail = |line: usize, message: String| LessonError::Step {
                origin: origin.to_string(),
                step: i + 1,
                line,
                message,
            };
            let at = |span: std::ops::Range<usize>| line_of(text, span.start);
            let previous = steps.last().map(|s| s.scenario.clone());
            let mut scenario = match (&step.scenario, previous) {
                (Some(name), _) => {
                    resolve(name.get_ref(), dir).map_err(|e| fail(at(name.span()), format!("scenario: {e}")))?
                }
                (None, Some(previous)) => previous,
                (None, None) => {
                    return Err(fail(
                        header,
                        "no scenario: the first step needs one, e.g. scenario = \"book-sim\" (a preset or a file); later steps may give only set = [\"KEY=VALUE\", ...]".into(),
                    ));
                }
            };
            for assignment in &step.set {
                scenario
                    .set(assignment.get_ref())
                    .map_err(|e| fail(at(assignment.span()), set_message(assignment.get_ref(), e)))?;
            }
            scenario.setup().map_err(|e| {
                // The step's scenario was valid before its `set`s: the fault is on the
                // line of the one naming the key the error names, else of the last.
                let named = invalid_key(&e);
                let line = step
                    .set
                    .iter()
                    .find(|a| named.as_deref().is_some_and(|k| set_key(a.get_ref()) == k))
                    .or(step.set.last())
                    .map_or(header, |a| at(a.span()));
                fail(line, format!("the step's scenario is invalid: {e}"))
            })?;
            let (from, to) = time_range(&step, scenario.sim.dt).map_err(|(span, m)| fail(at(span), m))?;
            let time_scale = match &step.time_scale {
                Some(s) => {
                    let v = *s.get_ref();
                    if !(v.is_finite() && (TIME_SCALES.0..=TIME_SCALES.1).contains(&v)) {
                        return Err(fail(
                            at(s.span()),
                            format!(
                                "time_scale = {v}: give a factor from {} to {}",
                                TIME_SCALES.0, TIME_SCALES.1
                            ),
                        ));
                    }
                    Some(v)
                }
                None => None,
            };
            let caption_line = step.caption.as_ref().map_or(header, |c| at(c.span()));
            let caption = step
                .caption
                .as_ref()
                .map(|c| c.get_ref().trim())
                .unwrap_or_default()
                .to_string();
            if caption.is_empty() {
                return Err(fail(
                    caption_line,
                    "no caption: give caption = \"...\" (a few lines, what the class should see)".into(),
                ));
            }
            let lines = caption.lines().count();
            if lines > MAX_CAPTION_LINES {
                return Err(fail(
                    caption_line,
                    format!(
                        "the caption has {lines} lines; keep it to {MAX_CAPTION_LINES} at most, so the back row can read it"
                    ),
                ));
            }
            steps.push(LessonStep {
                scenario,
                from,
                to,
                time_scale,
                caption,
                line: header,
            });
        }
        Ok(Lesson {
            title: raw.title.trim().to_string(),
            origin: origin.to_string(),
            steps,
        })
    }
}

/// A step's `from` and `to`, checked: from >= 0, to > from, and `from` not so far that
/// running there at once would take long.
fn time_range(step: &RawStep, dt: f64) -> Result<(f64, Option<f64>), (std::ops::Range<usize>, String)> {
    let from = match &step.from {
        Some(f) => {
            let v = *f.get_ref();
            if !(v.is_finite() && v >= 0.0) {
                return Err((f.span(), format!("from = {v}: give a time of 0 s or more")));
            }
            if v / dt > MAX_FAST_FORWARD_STEPS {
                return Err((
                    f.span(),
                    format!(
                        "from = {v} s is {:.0} steps of dt = {dt} s, more than the {MAX_FAST_FORWARD_STEPS:.0} a step may run at once: start nearer",
                        v / dt
                    ),
                ));
            }
            v
        }
        None => 0.0,
    };
    let to = match &step.to {
        Some(t) => {
            let v = *t.get_ref();
            if !(v.is_finite() && v > from) {
                return Err((
                    t.span(),
                    format!("to = {v}: give a time after from = {from} s (the step pauses there)"),
                ));
            }
            Some(v)
        }
        None => None,
    };
    Ok((from, to))
}

/// The key of a `set` entry, `KEY=VALUE`.
fn set_key(assignment: &str) -> &str {
    assignment.split_once('=').map_or(assignment, |(k, _)| k).trim()
}

/// The key an invalid scenario's error names, if it names one.
fn invalid_key(e: &ScenarioError) -> Option<String> {
    match e {
        ScenarioError::Invalid { key, .. } => Some(key.clone()),
        ScenarioError::Value { key, .. } => Some(key.name().to_string()),
        _ => None,
    }
}

/// A `set` entry's error in the lesson's words (not `--set`'s).
fn set_message(assignment: &str, e: ScenarioError) -> String {
    match e {
        ScenarioError::Set { error, .. } => format!("set \"{assignment}\": {error}"),
        ScenarioError::SetSyntax(_) => {
            format!("set \"{assignment}\": expected KEY=VALUE, for example \"gains.ke=32\"")
        }
        other => format!("set \"{assignment}\": {other}"),
    }
}

/// A preset by name, or a scenario file relative to `dir` (as `Scenario::load` reads
/// one).
fn resolve(name: &str, dir: Option<&Path>) -> Result<Scenario, ScenarioError> {
    if PRESETS.iter().any(|(n, _)| *n == name) {
        return Scenario::preset(name);
    }
    match dir {
        Some(d) => Scenario::load(&d.join(name).to_string_lossy()),
        None => Scenario::load(name),
    }
}

/// The line (from 1) of byte `offset` of `text`.
fn line_of(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    text.as_bytes()[..end].iter().filter(|&&b| b == b'\n').count() + 1
}

/// The lines (from 1) of the `[[step]]` headers, in order.
fn step_lines(text: &str) -> Vec<usize> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| {
            let l = l.trim_start();
            l.strip_prefix("[[")
                .and_then(|r| r.split_once("]]"))
                .is_some_and(|(name, _)| name.trim() == "step")
        })
        .map(|(i, _)| i + 1)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::{Lesson, LessonError, line_of, step_lines};

    #[test]
    fn lines_and_step_headers_are_counted_from_one() {
        let text = "title = \"t\"\n\n[[step]]\nscenario = \"book-sim\"\n  [[ step ]] # two\n";
        assert_eq!(step_lines(text), vec![3, 5]);
        assert_eq!(line_of(text, 0), 1);
        assert_eq!(line_of(text, text.find("scenario").unwrap_or(0)), 4);
    }

    #[test]
    fn a_later_step_without_scenario_continues_the_previous_one() {
        let text = "title = \"t\"\n[[step]]\nscenario = \"book-sim\"\ncaption = \"a\"\n[[step]]\nset = [\"gains.ke=32\"]\nfrom = 10\ncaption = \"b\"\n";
        let lesson = Lesson::from_toml(text, "test", None).expect("lesson");
        assert_eq!(lesson.steps[0].scenario.gains.ke, 5.0);
        assert_eq!(lesson.steps[1].scenario.gains.ke, 32.0);
        assert_eq!(lesson.steps[1].scenario.gains.kp, lesson.steps[0].scenario.gains.kp);
        assert_eq!((lesson.steps[1].from, lesson.steps[1].line), (10.0, 5));
    }

    #[test]
    fn no_title_or_no_steps_is_refused() {
        let e = Lesson::from_toml("[[step]]\nscenario = \"book-sim\"\ncaption = \"a\"\n", "x", None);
        assert!(matches!(e, Err(LessonError::Lesson { .. })), "{e:?}");
        let e = Lesson::from_toml("title = \"t\"\n", "x", None);
        assert!(e.is_err_and(|e| e.to_string().contains("no steps")));
    }
}
