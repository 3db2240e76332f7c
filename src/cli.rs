//! The command line: `pendubot [app] | simulate | scenarios | ...`.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};

use crate::export::{CSV_HEADER, csv_row, write_atomic, write_png};
use crate::headless::{ClipTarget, FrameMaker, FrameSpec, GifWriter, Recording, check_time, frame_times, parse_size};
use crate::render::PendingFrame;
use crate::scenario::{DEFAULT_PRESET, PRESETS, Scenario};
use crate::summary;
use crate::ui::ViewMode;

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
    Basin(crate::batch::cli::BasinArgs),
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
    pub fn load(&self) -> Result<Scenario> {
        let mut scenario = Scenario::load(&self.scenario)?;
        for assignment in &self.set {
            scenario.set(assignment)?;
        }
        Ok(scenario)
    }
}

#[derive(Debug, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Simulated time in seconds (default: the scenario's sim.duration).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Integration step in seconds (default: the scenario's sim.dt).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub dt: Option<f64>,
    /// Write the trace as CSV to FILE, or to standard output with -.
    #[arg(long, value_name = "FILE|-")]
    pub csv: Option<PathBuf>,
    /// Write a CSV row every N steps.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub every: u64,
}

#[derive(Debug, Args)]
pub struct AppArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Simulated seconds per wall second at the start (0.1 to 100).
    #[arg(long, value_name = "X", default_value_t = 10.0, allow_negative_numbers = true)]
    pub time_scale: f64,
    /// Measure: log the real-time factor and memory every 10 s, and close the
    /// window after this many seconds.
    #[arg(long, value_name = "S")]
    pub bench_seconds: Option<f64>,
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
    fn spec(&self) -> Result<FrameSpec> {
        Ok(FrameSpec {
            size: parse_size(&self.size)?,
            scale: self.scale,
            view: self.view.into(),
            dark: !self.light,
        })
    }
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Simulated time of the frame, seconds (the traces show everything up to it).
    #[arg(long, value_name = "SECONDS", default_value_t = 0.0, allow_negative_numbers = true)]
    pub at: f64,
    #[command(flatten)]
    pub frame: FrameArgs,
    /// The PNG to write.
    #[arg(long, value_name = "FILE.png")]
    pub out: PathBuf,
}

#[derive(Debug, Args)]
pub struct ExportArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Simulated time of the first frame, seconds.
    #[arg(long, value_name = "S", default_value_t = 0.0, allow_negative_numbers = true)]
    pub from: f64,
    /// Simulated time of the last frame (default: the scenario's duration).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub to: Option<f64>,
    /// Frames per second of the clip.
    #[arg(long, value_name = "N", default_value_t = 30.0, allow_negative_numbers = true)]
    pub fps: f64,
    /// Simulated seconds per second of clip (time-lapse above 1).
    #[arg(long, value_name = "X", default_value_t = 1.0, allow_negative_numbers = true)]
    pub speed: f64,
    #[command(flatten)]
    pub frame: FrameArgs,
    /// A folder for frame_00000.png, ... (created if needed), or FILE.gif.
    #[arg(long, value_name = "DIR|FILE.gif")]
    pub out: PathBuf,
}

/// An error that is the user's to fix: printed, exit code 2.
pub const EXIT_USAGE: i32 = 2;
/// The simulation ran but diverged.
pub const EXIT_DIVERGED: i32 = 1;

pub fn run(cli: Cli) -> Result<i32> {
    match cli.command {
        None => app(AppArgs {
            scenario: ScenarioArgs {
                scenario: DEFAULT_PRESET.to_string(),
                set: Vec::new(),
            },
            time_scale: 10.0,
            bench_seconds: None,
        }),
        Some(Command::App(args)) => app(args),
        Some(Command::Render(args)) => render(args),
        Some(Command::Export(args)) => export(args),
        Some(Command::Scenarios) => {
            for (name, _) in PRESETS {
                let s = Scenario::preset(name)?;
                println!("{name:<18} {}", s.description);
            }
            Ok(0)
        }
        Some(Command::Simulate(args)) => simulate(args),
        Some(Command::Basin(args)) => crate::batch::cli::run(args),
    }
}

fn simulate(args: SimulateArgs) -> Result<i32> {
    let mut scenario = args.scenario.load()?;
    if let Some(d) = args.duration {
        scenario
            .set_number("sim.duration", d)
            .map_err(|m| anyhow::anyhow!("--duration {d}: {m}"))?;
    }
    if let Some(dt) = args.dt {
        scenario
            .set_number("sim.dt", dt)
            .map_err(|m| anyhow::anyhow!("--dt {dt}: {m}"))?;
    }
    let setup = scenario.setup()?;
    let mut sim = setup.simulation();
    let duration = setup.duration;
    let every = args.every;
    let mut run_with = |out: &mut dyn Write| -> Result<()> {
        writeln!(out, "{CSV_HEADER}")?;
        csv_row(out, &sim.sample())?;
        let mut io_error = None;
        let result = sim.run_until(duration, |sim, _| {
            if io_error.is_none()
                && sim.steps().is_multiple_of(every)
                && let Err(e) = csv_row(out, &sim.sample())
            {
                io_error = Some(e);
            }
        });
        if let Some(e) = io_error {
            return Err(e.into());
        }
        // A divergence ends the trace where it happened; the report says so.
        let _ = result;
        Ok(())
    };
    let to_stdout = args.csv.as_deref().is_some_and(|p| p.as_os_str() == "-");
    match &args.csv {
        Some(_) if to_stdout => {
            let stdout = std::io::stdout();
            let mut lock = std::io::BufWriter::new(stdout.lock());
            run_with(&mut lock)?;
            lock.flush()?;
        }
        Some(path) => write_atomic(path, |w| run_with(w)).context("--csv")?,
        None => {
            let _ = sim.run_until(duration, |_, _| {});
        }
    }
    let report = summary::report(&scenario, &setup, &sim);
    if to_stdout {
        eprint!("{report}");
    } else {
        print!("{report}");
    }
    Ok(if sim.diverged().is_some() { EXIT_DIVERGED } else { 0 })
}

fn app(args: AppArgs) -> Result<i32> {
    let scenario = args.scenario.load()?;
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
        time_scale: args.time_scale,
        bench_seconds: args.bench_seconds,
    })?;
    Ok(0)
}

fn render(args: RenderArgs) -> Result<i32> {
    let scenario = args.scenario.load()?;
    check_time("--at", args.at, scenario.sim.duration)?;
    let spec = args.frame.spec()?;
    if !args.out.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")) {
        anyhow::bail!("--out {}: give a file name ending in .png", args.out.display());
    }
    check_parent("--out", &args.out)?;
    let mut maker = FrameMaker::new(args.frame.adapter.as_deref())?;
    maker.check(&spec)?;
    let mut recording = Recording::new(scenario)?;
    recording.advance_to(args.at);
    let rgba = maker.render(&mut recording.app, &spec)?;
    write_png(&args.out, spec.size[0], spec.size[1], &rgba).context("--out")?;
    eprintln!(
        "wrote {} ({}x{}, t = {} s, {})",
        args.out.display(),
        spec.size[0],
        spec.size[1],
        recording.sim.time(),
        maker.adapter_name()
    );
    Ok(0)
}

fn export(args: ExportArgs) -> Result<i32> {
    let scenario = args.scenario.load()?;
    let duration = scenario.sim.duration;
    let to = args.to.unwrap_or(duration);
    check_time("--from", args.from, duration)?;
    check_time("--to", to, duration)?;
    if to < args.from {
        anyhow::bail!("--to {to} is before --from {}", args.from);
    }
    if !(args.fps.is_finite() && args.fps > 0.0 && args.fps <= 240.0) {
        anyhow::bail!("--fps {}: give a frame rate from 1 to 240", args.fps);
    }
    if !(args.speed.is_finite() && args.speed > 0.0) {
        anyhow::bail!(
            "--speed {}: give a positive number of simulated seconds per clip second",
            args.speed
        );
    }
    let spec = args.frame.spec()?;
    check_parent("--out", &args.out)?;
    let mut maker = FrameMaker::new(args.frame.adapter.as_deref())?;
    maker.check(&spec)?;
    let times = frame_times(args.from, to, args.fps, args.speed);
    let target = ClipTarget::of(&args.out);
    let progress = indicatif::ProgressBar::new(times.len() as u64);
    progress.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames, {per_sec}, eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut recording = Recording::new(scenario)?;
    let started = std::time::Instant::now();
    let mut sim_time = std::time::Duration::ZERO;
    let mut encode_time = std::time::Duration::ZERO;
    match target {
        ClipTarget::Frames(dir) => {
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("--out: cannot create the folder {}", dir.display()))?;
            // PNG encoding runs on a second thread while the next frames render; the
            // bounded channels keep memory at a few frames whatever the clip's length,
            // and the writer hands each frame's buffer back for reuse.
            let (tx, rx) = std::sync::mpsc::sync_channel::<(usize, Vec<u8>)>(1);
            let (give_back, recycled) = std::sync::mpsc::sync_channel::<Vec<u8>>(2);
            let size = spec.size;
            let bar = progress.clone();
            let writer = std::thread::spawn(move || -> Result<std::time::Duration> {
                let mut busy = std::time::Duration::ZERO;
                for (k, rgba) in rx {
                    let started = std::time::Instant::now();
                    write_png(&dir.join(format!("frame_{k:05}.png")), size[0], size[1], &rgba)?;
                    busy += started.elapsed();
                    bar.inc(1);
                    let _ = give_back.try_send(rgba);
                }
                Ok(busy)
            });
            // Reads frame `k` back and hands it to the writer; false when the writer
            // has stopped (on an error, which its result says).
            let deliver = |maker: &mut FrameMaker, k: usize, frame: PendingFrame| -> Result<bool> {
                let mut rgba = recycled.try_recv().unwrap_or_default();
                maker.finish(frame, &mut rgba)?;
                Ok(tx.send((k, rgba)).is_ok())
            };
            // Frame k is built and submitted before frame k - 1 is read back, so the UI
            // work of one frame overlaps the rasterizing of the one before.
            let rendered: Result<()> = (|| {
                let mut pending: Option<(usize, PendingFrame)> = None;
                for (k, &t) in times.iter().enumerate() {
                    let sim_started = std::time::Instant::now();
                    recording.advance_to(t);
                    sim_time += sim_started.elapsed();
                    let frame = maker.begin(&mut recording.app, &spec)?;
                    if let Some((done, previous)) = pending.replace((k, frame))
                        && !deliver(&mut maker, done, previous)?
                    {
                        return Ok(());
                    }
                }
                if let Some((done, last)) = pending {
                    deliver(&mut maker, done, last)?;
                }
                Ok(())
            })();
            drop(tx);
            let written = writer
                .join()
                .map_err(|_| anyhow::anyhow!("the PNG writer thread crashed"))?;
            rendered?;
            encode_time = written?;
        }
        ClipTarget::Gif(path) => {
            write_atomic(&path, |w| {
                let mut gif = GifWriter::new(w, spec.size, args.fps)?;
                for &t in &times {
                    let sim_started = std::time::Instant::now();
                    recording.advance_to(t);
                    sim_time += sim_started.elapsed();
                    let mut rgba = maker.render(&mut recording.app, &spec)?;
                    let started = std::time::Instant::now();
                    gif.frame(spec.size, &mut rgba)?;
                    encode_time += started.elapsed();
                    progress.inc(1);
                }
                Ok(())
            })
            .context("--out")?;
        }
    }
    progress.finish_and_clear();
    let secs = started.elapsed().as_secs_f64();
    eprintln!(
        "wrote {} frames to {} in {secs:.1} s ({:.1} frames/s, {})",
        times.len(),
        args.out.display(),
        times.len() as f64 / secs.max(1e-9),
        maker.adapter_name()
    );
    eprintln!(
        "time: simulation {:.1} s, UI build {:.1} s, render and readback {:.1} s, encoding {:.1} s{}",
        sim_time.as_secs_f64(),
        maker.timings.ui.as_secs_f64(),
        maker.timings.gpu.as_secs_f64(),
        encode_time.as_secs_f64(),
        if matches!(ClipTarget::of(&args.out), ClipTarget::Frames(_)) {
            " (PNG, on its own thread)"
        } else {
            " (GIF)"
        }
    );
    Ok(0)
}

/// Fails early, before any work, when the output's folder does not exist.
fn check_parent(flag: &str, path: &std::path::Path) -> Result<()> {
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
