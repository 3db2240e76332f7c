//! The command line: `pendubot [app] | simulate | render | export | basin | scenarios`.
//! One file per subcommand; this one holds what they share: the scenario and frame
//! arguments, the exit codes and the dispatch.

mod app;
pub mod basin;
mod export;
pub mod headless;
mod render;
mod simulate;

use anyhow::Result;
use clap::{Args, Parser, Subcommand};

pub use app::AppArgs;
pub use basin::BasinArgs;
pub use export::ExportArgs;
pub use render::RenderArgs;
pub use simulate::SimulateArgs;

use crate::scenario::{DEFAULT_PRESET, PRESETS, Scenario};
use crate::ui::ViewMode;
use headless::{FrameSpec, parse_size};

#[derive(Debug, Parser)]
#[command(
    name = "pendubot",
    version,
    about = "Pendubot Lab: energy-based swing-up of the pendubot (Fantoni and Lozano 2002, ch. 5)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Open the window on a scenario and run it (the default).
    App(AppArgs),
    /// Render one frame of the app, offscreen, to a PNG (no display needed).
    Render(RenderArgs),
    /// Render a clip: numbered PNG frames into a folder, or an animated GIF.
    Export(ExportArgs),
    /// Run a scenario without a window and print a summary (optionally a CSV trace).
    Simulate(SimulateArgs),
    /// List the built-in scenarios.
    Scenarios,
    /// Map which starts or gains swing up: many simulations at once, on the GPU or CPU.
    Basin(BasinArgs),
}

/// Which scenario, and changes to it.
#[derive(Debug, Clone, Args)]
pub struct ScenarioArgs {
    /// A preset name (see `pendubot scenarios`) or a scenario TOML file.
    #[arg(long, value_name = "NAME|FILE", default_value = DEFAULT_PRESET)]
    pub scenario: String,
    /// Change one key of the scenario, e.g. --set gains.ke=32 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl ScenarioArgs {
    /// The scenario with every `--set` applied, then validated once as a whole (so
    /// that the order of the changes does not matter).
    pub fn load(&self) -> Result<Scenario> {
        let scenario = self.load_unvalidated()?;
        scenario.setup()?;
        Ok(scenario)
    }

    /// The scenario with every `--set` applied, each value checked against its key's
    /// range only: for a command that changes more keys (`--dt`, `--duration`) and
    /// then validates the whole with `Scenario::setup`.
    pub fn load_unvalidated(&self) -> Result<Scenario> {
        let mut scenario = Scenario::load(&self.scenario)?;
        for assignment in &self.set {
            scenario.set(assignment)?;
        }
        Ok(scenario)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ViewArg {
    Full,
    Arm,
    Phase,
    Traces,
}

impl From<ViewArg> for ViewMode {
    fn from(v: ViewArg) -> Self {
        match v {
            ViewArg::Full => ViewMode::Full,
            ViewArg::Arm => ViewMode::Arm,
            ViewArg::Phase => ViewMode::Phase,
            ViewArg::Traces => ViewMode::Traces,
        }
    }
}

/// How a frame looks.
#[derive(Debug, Clone, Args)]
pub struct FrameArgs {
    /// Frame size in pixels.
    #[arg(long, value_name = "WxH", default_value = "1280x720")]
    pub size: String,
    /// What to draw: the whole window, or one part of it.
    #[arg(long, value_enum, default_value = "full")]
    pub view: ViewArg,
    /// UI scale (pixels per point), e.g. 2 for HiDPI or a projector.
    #[arg(long, value_name = "F", default_value_t = 1.0, allow_negative_numbers = true)]
    pub scale: f32,
    /// Light theme instead of dark.
    #[arg(long)]
    pub light: bool,
    /// Use the adapter whose name contains this (default: a software adapter first).
    #[arg(long, value_name = "NAME")]
    pub adapter: Option<String>,
}

impl FrameArgs {
    pub(crate) fn spec(&self) -> Result<FrameSpec> {
        Ok(FrameSpec {
            size: parse_size(&self.size)?,
            scale: self.scale,
            view: self.view.into(),
            dark: !self.light,
        })
    }
}

/// An error that is the user's to fix: printed, exit code 2.
pub const EXIT_USAGE: i32 = 2;
/// The simulation ran but diverged.
pub const EXIT_DIVERGED: i32 = 1;

pub fn run(cli: Cli) -> Result<i32> {
    match cli.command {
        None => app::run(AppArgs {
            scenario: ScenarioArgs {
                scenario: DEFAULT_PRESET.to_string(),
                set: Vec::new(),
            },
            time_scale: 10.0,
            bench_seconds: None,
        }),
        Some(Command::App(args)) => app::run(args),
        Some(Command::Render(args)) => render::run(args),
        Some(Command::Export(args)) => export::run(args),
        Some(Command::Scenarios) => {
            for (name, _) in PRESETS {
                let s = Scenario::preset(name)?;
                println!("{name:<18} {}", s.description);
            }
            Ok(0)
        }
        Some(Command::Simulate(args)) => simulate::run(args),
        Some(Command::Basin(args)) => basin::run(args),
    }
}

/// Fails early, before any work, when the output's folder does not exist.
pub(crate) fn check_parent(flag: &str, path: &std::path::Path) -> Result<()> {
    if let Some(parent) = path.parent()
        && !parent.as_os_str().is_empty()
        && !parent.is_dir()
    {
        anyhow::bail!(
            "{flag} {}: the folder {} does not exist",
            path.display(),
            parent.display()
        );
    }
    Ok(())
}
