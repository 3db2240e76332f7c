//! `pendubot app` (and `pendubot` alone): the window.

use anyhow::Result;
use clap::Args;

use super::{CompareArgs, ScenarioArgs};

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
}

pub(crate) fn run(args: AppArgs) -> Result<i32> {
    let scenario = args.scenario.load()?;
    let compare = args.compare.load(&args.scenario, &scenario)?;
    if !(args.time_scale.is_finite() && (0.1..=100.0).contains(&args.time_scale)) {
        anyhow::bail!("--time-scale {}: give a factor from 0.1 to 100", args.time_scale);
    }
    if let Some(s) = args.bench_seconds
        && !(s.is_finite() && s > 0.0)
    {
        anyhow::bail!("--bench-seconds {s}: give a positive number of seconds");
    }
    crate::ui::window::run(crate::ui::window::Options {
        scenario,
        compare,
        time_scale: args.time_scale,
        bench_seconds: args.bench_seconds,
    })?;
    Ok(0)
}
