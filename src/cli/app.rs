//! `pendubot app` (and `pendubot` alone): the window.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use pendubot_app::ui::reference::Reference;
use pendubot_core::model::State;
use pendubot_core::record::Record;

use super::{CompareArgs, ScenarioArgs};
use pendubot_core::scenario::lesson::{Lesson, lesson_names};

#[derive(Debug, Args)]
pub struct AppArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub compare: CompareArgs,
    /// Simulated seconds per wall second at the start (0.1 to 100).
    #[arg(long, value_name = "X", default_value_t = 10.0, allow_negative_numbers = true)]
    pub time_scale: f64,
    /// Measure: log the real-time factor and memory every 10 s, and close the
    /// window after this many seconds.
    #[arg(long, value_name = "S")]
    pub bench_seconds: Option<f64>,
    #[arg(long, value_name = "NAME|FILE", help = lesson_help(), conflicts_with_all = ["scenario", "set", "compare", "compare_set"])]
    pub lesson: Option<String>,
    /// Play a robot's record beside the run (the DFKI platform's measured-data CSV or a
    /// `pendubot simulate --csv` trace, plain or gzip-compressed): a ghost arm at the
    /// measured angles and a trace of the error to them. The run starts from the
    /// record's first measured state.
    #[arg(long, value_name = "RECORD", conflicts_with = "lesson")]
    pub record: Option<PathBuf>,
}

/// `--lesson`'s help, naming the built-in lessons.
fn lesson_help() -> String {
    format!(
        "Give a lesson: a lesson TOML file or a built-in lesson ({}); Page Down / Page Up step through it",
        lesson_names().join(", ")
    )
}

pub(crate) fn run(args: AppArgs) -> Result<i32> {
    // A lesson is checked whole (every step's scenario built) before the window opens.
    let lesson = args.lesson.as_deref().map(Lesson::load).transpose()?;
    let mut scenario = match lesson.as_ref().and_then(|l| l.steps.first()) {
        Some(step) => step.scenario.clone(),
        None => args.scenario.load()?,
    };
    let record = args.record.as_deref().map(load_record).transpose()?;
    if let Some((start, _)) = &record {
        let initial = &mut scenario.initial;
        (initial.q1, initial.dq1, initial.q2, initial.dq2) = (start.q1, start.dq1, start.q2, start.dq2);
        scenario
            .setup()
            .context("--record: the scenario from the record's first state")?;
    }
    let compare = args.compare.load(&args.scenario, &scenario)?;
    let (low, high) = pendubot_core::scenario::lesson::TIME_SCALES;
    if !(args.time_scale.is_finite() && (low..=high).contains(&args.time_scale)) {
        anyhow::bail!("--time-scale {}: give a factor from {low} to {high}", args.time_scale);
    }
    if let Some(s) = args.bench_seconds
        && !(s.is_finite() && s > 0.0)
    {
        anyhow::bail!("--bench-seconds {s}: give a positive number of seconds");
    }
    pendubot_app::ui::window::run(pendubot_app::ui::window::Options {
        scenario,
        compare,
        time_scale: args.time_scale,
        bench_seconds: args.bench_seconds,
        lesson,
        record: record.map(|(_, reference)| reference),
    })?;
    Ok(0)
}

/// `--record`'s run: its first measured state and the run to show beside the arm.
fn load_record(path: &Path) -> Result<(State, Reference)> {
    let record = Record::load(path)?;
    let first = record
        .samples
        .first()
        .map(|s| s.state)
        .context("--record: the record has no samples")?;
    let name = path
        .file_name()
        .map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned());
    Ok((first, Reference::of_record(&record, format!("record {name}"))))
}
