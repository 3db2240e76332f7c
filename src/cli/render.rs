//! `pendubot render`: one frame of the app, offscreen, to a PNG.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use super::{CompareArgs, FrameArgs, ScenarioArgs, check_output, check_steps, step_progress};
use pendubot_app::headless::{FrameMaker, Recording, check_time};
use pendubot_core::output::write_png;

#[derive(Debug, Args)]
pub struct RenderArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub compare: CompareArgs,
    /// Simulated time of the frame, seconds (the traces show everything up to it).
    #[arg(long, value_name = "SECONDS", default_value_t = 0.0, allow_negative_numbers = true)]
    pub at: f64,
    #[command(flatten)]
    pub frame: FrameArgs,
    /// The PNG to write.
    #[arg(long, value_name = "FILE.png")]
    pub out: PathBuf,
}

pub(crate) fn run(args: RenderArgs) -> Result<i32> {
    let scenario = args.scenario.load()?;
    let compare = args.compare.load(&args.scenario, &scenario)?;
    check_time("--at", args.at, scenario.sim.duration)?;
    let spec = args.frame.spec()?;
    if !args.out.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")) {
        anyhow::bail!("--out {}: give a file name ending in .png", args.out.display());
    }
    check_output("--out", &args.out)?;
    let steps = check_steps("--at", args.at, scenario.sim.dt)?;
    let mut maker = FrameMaker::new(args.frame.adapter.as_deref())?;
    maker.check(&spec)?;
    let mut recording = Recording::new(scenario)?;
    if let Some((other, names)) = compare {
        recording = recording.with_compare(other, names)?;
    }
    let progress = step_progress("render", steps);
    recording.advance_polling(args.at, &progress)?;
    progress.finish_and_clear();
    let rgba = maker.render(&mut recording.app, &spec)?;
    write_png(&args.out, spec.size[0], spec.size[1], &rgba).context("--out")?;
    super::say(format_args!(
        "wrote {} ({}x{}, t = {} s, {})\n",
        args.out.display(),
        spec.size[0],
        spec.size[1],
        recording.sim.time(),
        maker.adapter_name()
    ));
    Ok(0)
}
