//! The command line: `pendubot [app] | simulate | render | export | basin | basin-merge | figure |
//! robustness | tune | leaderboard | replay | identify | scenarios`.
//! One file per subcommand; this one holds what they share: the scenario and frame
//! arguments, the exit codes and the dispatch.

#[cfg(feature = "window")]
mod app;
pub mod basin;
#[cfg(feature = "render")]
mod export;
#[cfg(feature = "render")]
pub mod figure;
mod identify;
mod leaderboard;
mod performance;
mod pictures;
#[cfg(feature = "render")]
mod render;
mod replay;
pub mod robustness;
mod shard;
mod shell;
mod signals;
mod simulate;
mod tune;

use std::io::Write;
use std::path::Path;

use anyhow::{Context as _, Result};
use clap::{Args, Parser, Subcommand};
use thiserror::Error;

#[cfg(feature = "window")]
pub use app::AppArgs;
pub use basin::BasinArgs;
#[cfg(feature = "render")]
pub use export::ExportArgs;
#[cfg(feature = "render")]
pub use figure::FigureArgs;
#[cfg(feature = "render")]
pub use render::RenderArgs;
pub use robustness::RobustnessArgs;
pub use simulate::SimulateArgs;

#[cfg(feature = "render")]
use pendubot_app::headless::{FrameSpec, parse_size};
#[cfg(feature = "render")]
use pendubot_app::ui::ViewMode;
use pendubot_batch::BatchError;
use pendubot_core::cancel::{self, Interrupted};
#[cfg(feature = "render")]
use pendubot_core::scenario::ScenarioError;
use pendubot_core::scenario::{DEFAULT_PRESET, PRESETS, Scenario};
#[cfg(feature = "gpu")]
use pendubot_gpu::GpuError;
#[cfg(feature = "render")]
use pendubot_render::video::VideoError;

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
    #[cfg(feature = "window")]
    App(AppArgs),
    /// Render one frame of the app, offscreen, to a PNG (no display needed).
    #[cfg(feature = "render")]
    Render(RenderArgs),
    /// Render a clip: numbered PNG frames into a folder, an animated GIF, or an MP4 or WebM video (ffmpeg).
    #[cfg(feature = "render")]
    Export(ExportArgs),
    /// Run a scenario without a window and print a summary (optionally a CSV trace).
    Simulate(SimulateArgs),
    /// List the built-in scenarios.
    Scenarios,
    /// Map which starts or gains swing up: many simulations at once, on the GPU or CPU.
    Basin(BasinArgs),
    /// Put the parts of a map computed in shards (basin --shard I/N --part FILE) together.
    BasinMerge(shard::MergeArgs),
    /// Redraw the book's figure 5.2, 5.3 or 5.4 (or all) from a run, to PNG.
    #[cfg(feature = "render")]
    Figure(FigureArgs),
    /// Score the scenario's controller on a robustness protocol (the DFKI pendubot benchmark).
    Robustness(RobustnessArgs),
    /// Replay the scenario's plant from every measured state of a robot's record, against what the robot did.
    Replay(replay::ReplayArgs),
    /// Identify the plant's parameters from records by least squares, and write them as a scenario.
    Identify(identify::IdentifyArgs),
    /// Search scenario keys for the highest robustness score (CMA-ES) and write the best scenario.
    Tune(tune::TuneArgs),
    /// The DFKI pendubot boards: their published rows with ours computed now, ranked, as Markdown.
    Leaderboard(leaderboard::LeaderboardArgs),
    /// Print the completions of a shell (bash, zsh, fish, elvish, powershell) for this command line.
    Completions(shell::CompletionsArgs),
    /// Print the man page (roff): `pendubot man > pendubot.1`.
    Man,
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

/// A second scenario run beside the first, in lockstep (`app`, `render`, `export`).
#[cfg(feature = "render")]
#[derive(Debug, Clone, Default, Args)]
pub struct CompareArgs {
    /// Run a second scenario beside the first, on the same clock: a preset name or a
    /// scenario TOML file (loaded as --scenario is).
    #[arg(long, value_name = "NAME|FILE")]
    pub compare: Option<String>,
    /// Change one key of the compared scenario (repeatable); without --compare, the
    /// compared scenario is the main one with these changes.
    #[arg(long = "compare-set", value_name = "KEY=VALUE")]
    pub compare_set: Vec<String>,
}

#[cfg(feature = "render")]
impl CompareArgs {
    /// The compared scenario, validated, and the legend's names of the two runs
    /// (None when nothing is compared). It must step at the main run's `sim.dt`.
    pub fn load(&self, main: &ScenarioArgs, scenario: &Scenario) -> Result<Option<(Scenario, [String; 2])>> {
        use pendubot_app::ui::compare::with_sets;
        let named = |s: &Scenario, arg: &str| {
            if s.name.is_empty() {
                arg.to_string()
            } else {
                s.name.clone()
            }
        };
        let first = with_sets(&named(scenario, &main.scenario), &main.set);
        let (mut other, base) = match &self.compare {
            Some(arg) => {
                let other = Scenario::load(arg).context("--compare")?;
                let base = named(&other, arg);
                (other, base)
            }
            None if self.compare_set.is_empty() => return Ok(None),
            None => (scenario.clone(), first.clone()),
        };
        for assignment in &self.compare_set {
            // The setter's message names --set; this flag is another.
            other.set(assignment).map_err(|e| match e {
                ScenarioError::Set { error, .. } => anyhow::anyhow!("--compare-set {assignment}: {error}"),
                ScenarioError::SetSyntax(_) => {
                    anyhow::anyhow!(
                        "--compare-set {assignment}: expected KEY=VALUE, for example --compare-set swing.law=pfl"
                    )
                }
                e => anyhow::Error::from(e).context("--compare-set"),
            })?;
        }
        pendubot_app::compare::check_pair(scenario.sim.dt, &other).context("--compare")?;
        let mut second = with_sets(&base, &self.compare_set);
        if second == first {
            second += " (compared)";
        }
        Ok(Some((other, [first, second])))
    }
}

#[cfg(feature = "render")]
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ViewArg {
    Full,
    Arm,
    Phase,
    Traces,
}

#[cfg(feature = "render")]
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
#[cfg(feature = "render")]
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

#[cfg(feature = "render")]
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

/// The simulation ran but diverged.
pub const EXIT_DIVERGED: i32 = 1;
/// An error that is the user's to fix: printed, exit code 2.
pub const EXIT_USAGE: i32 = 2;
/// A failure of the machine, not of the input: no GPU adapter, a lost device, a
/// failed readback.
pub const EXIT_MACHINE: i32 = 3;

/// The whole program after logging is set up: parses the command line, runs the
/// command, and returns the exit code (see docs/reliability.md).
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            if let Some(message) = left_out_command() {
                report(&message);
                return EXIT_USAGE;
            }
            // `--help` and `--version` print to standard output and exit 0, unless
            // that output cannot be written; usage errors print to stderr, exit 2.
            let code = e.exit_code();
            return match e.print() {
                Ok(()) => code,
                Err(io) if io.kind() == std::io::ErrorKind::BrokenPipe => 0,
                Err(io) => {
                    report(&format!("cannot write to standard output: {io}"));
                    EXIT_USAGE
                }
            };
        }
    };
    // The window and the scenario list do not poll the stop flag: a signal ends them at
    // once. The other commands stop at their next poll (a map: between two batches of
    // cells) and clean up.
    let window = match cli.command {
        None => true,
        #[cfg(feature = "window")]
        Some(Command::App(_)) => true,
        _ => false,
    };
    let polls = !window
        && !matches!(
            cli.command,
            Some(Command::Scenarios | Command::Completions(_) | Command::Man)
        );
    if !window {
        ensure_runtime_dir();
    }
    // Before any thread is started: the allocator's tuning is read without a lock.
    #[cfg(feature = "render")]
    if matches!(cli.command, Some(Command::Export(_))) && !export::keep_freed_memory() {
        log::debug!("the C library's allocator keeps its defaults: frames fault their working memory in again");
    }
    if let Err(e) = signals::install(polls) {
        report(&message(&e));
        return EXIT_MACHINE;
    }
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            for left in cancel::in_progress().remove_all() {
                report(&left.to_string());
            }
            let code = exit_code(&e);
            match e.chain().find_map(|c| c.downcast_ref::<Interrupted>()) {
                // What it was doing when stopped is not the news.
                Some(i) => report(&i.to_string()),
                None if code != 0 => report(&message(&e)),
                None => {}
            }
            code
        }
    }
}

/// One error line on stderr, through [`say`].
fn report(line: &str) {
    say(format_args!("error: {line}\n"));
}

/// A message on stderr (`eprint!` would panic on a closed stderr). If stderr itself
/// cannot be written there is nowhere left to say so, and the exit code still tells.
pub(crate) fn say(text: impl std::fmt::Display) {
    #[expect(
        clippy::let_underscore_must_use,
        reason = "stderr is the last place left to report to"
    )]
    let _ = write!(std::io::stderr(), "{text}");
}

/// The error's chain as one message, each cause once: a cause whose text the message
/// already holds (a wrapper that prints its source) is not repeated.
pub fn message(e: &anyhow::Error) -> String {
    let mut parts: Vec<String> = Vec::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if !parts.iter().any(|p| p.contains(&text)) {
            parts.push(text);
        }
    }
    parts.join(": ")
}

/// The commands a build without a feature leaves out, with the feature that brings
/// each back: asked for one, the binary says so instead of "unrecognized subcommand".
const LEFT_OUT: [(&str, &str, bool); 4] = [
    ("app", "window", cfg!(feature = "window")),
    ("render", "render", cfg!(feature = "render")),
    ("export", "render", cfg!(feature = "render")),
    ("figure", "render", cfg!(feature = "render")),
];

/// Why the command line's command is not in this binary, if it is one it left out.
fn left_out_command() -> Option<String> {
    let name = std::env::args_os().nth(1)?.into_string().ok()?;
    let (_, feature, _) = LEFT_OUT.iter().find(|(command, _, built)| *command == name && !built)?;
    Some(format!(
        "`pendubot {name}` is not in this pendubot: it was built without the feature `{feature}`; build it with the default features (`cargo build --release`) for it"
    ))
}

/// The exit code of an error, by its type: 0 for a closed standard output (as `head`
/// expects of a writer), 128 + n for signal n, 3 for the machine's failures, else 2.
pub fn exit_code(e: &anyhow::Error) -> i32 {
    for cause in e.chain() {
        if let Some(code) = cause.downcast_ref::<Interrupted>().and_then(Interrupted::exit_code) {
            return code;
        }
        if let Some(io) = cause.downcast_ref::<std::io::Error>()
            && io.kind() == std::io::ErrorKind::BrokenPipe
        {
            return 0;
        }
        #[cfg(feature = "gpu")]
        if let Some(g) = cause.downcast_ref::<GpuError>() {
            return gpu_exit_code(g);
        }
        #[cfg(feature = "render")]
        if let Some(v) = cause.downcast_ref::<VideoError>()
            && v.is_machine()
        {
            return EXIT_MACHINE;
        }
        #[cfg(feature = "gpu")]
        if let Some(BatchError::Gpu(g)) = cause.downcast_ref::<BatchError>() {
            return gpu_exit_code(g);
        }
        if let Some(BatchError::Device(_)) = cause.downcast_ref::<BatchError>() {
            return EXIT_MACHINE;
        }
    }
    EXIT_USAGE
}

#[cfg(feature = "gpu")]
fn gpu_exit_code(e: &GpuError) -> i32 {
    match e {
        // A name or a setting the user gave.
        // A size the user asked for that this adapter cannot draw.
        GpuError::NoSuchAdapter { .. } | GpuError::BadBackendVariable { .. } | GpuError::Size(_) => EXIT_USAGE,
        GpuError::NoAdapter { .. } | GpuError::Device { .. } | GpuError::Readback(_) | GpuError::FramesInFlight(_) => {
            EXIT_MACHINE
        }
    }
}

/// Gives the headless commands a private `XDG_RUNTIME_DIR` when the environment has
/// none (or one that is not a folder): Mesa's drivers complain on every run otherwise.
/// Call before any thread is started: it changes the process's environment.
fn ensure_runtime_dir() {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
    if std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| Path::new(&d).is_dir()) {
        return;
    }
    let uid = std::fs::metadata("/proc/self").map(|m| m.uid()).unwrap_or(0);
    let dir = std::env::temp_dir().join(format!("pendubot-runtime-{uid}"));
    match std::fs::DirBuilder::new().mode(0o700).create(&dir) {
        // One there already may do: it is checked below.
        Err(e) if e.kind() != std::io::ErrorKind::AlreadyExists => {
            // The environment stays as it was: Mesa only complains.
            log::debug!("no private runtime folder {}: {e}", dir.display());
            return;
        }
        _ => {}
    }
    // Only a folder of ours that nobody else can read will do, as the spec asks.
    let private = std::fs::symlink_metadata(&dir)
        .is_ok_and(|m| m.is_dir() && m.uid() == uid && m.permissions().mode() & 0o777 == 0o700);
    if private {
        // SAFETY: called from `cli::main` before any other thread exists, so nothing
        // reads the environment concurrently.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
    }
}

pub fn run(cli: Cli) -> Result<i32> {
    match cli.command {
        #[cfg(feature = "window")]
        None => app::run(AppArgs {
            scenario: ScenarioArgs {
                scenario: DEFAULT_PRESET.to_string(),
                set: Vec::new(),
            },
            compare: CompareArgs::default(),
            time_scale: 10.0,
            bench_seconds: None,
            lesson: None,
            record: None,
        }),
        #[cfg(not(feature = "window"))]
        None => anyhow::bail!(
            "this pendubot was built without the window (the feature `window`); give a command (see `pendubot --help`), or build it with the default features for the window"
        ),
        #[cfg(feature = "window")]
        Some(Command::App(args)) => app::run(args),
        #[cfg(feature = "render")]
        Some(Command::Render(args)) => render::run(args),
        #[cfg(feature = "render")]
        Some(Command::Export(args)) => export::run(args),
        Some(Command::Scenarios) => {
            let mut list = String::new();
            // One column of names, as wide as the longest.
            let width = PRESETS.iter().map(|(n, _)| n.len()).max().unwrap_or(0);
            for (name, _) in PRESETS {
                let s = Scenario::preset(name)?;
                list += &format!("{name:<width$} {}\n", s.description);
            }
            Stdout::print(list)?;
            Ok(0)
        }
        Some(Command::Simulate(args)) => simulate::run(args),
        Some(Command::Basin(args)) => basin::run(args),
        Some(Command::BasinMerge(args)) => shard::run_merge(args),
        #[cfg(feature = "render")]
        Some(Command::Figure(args)) => figure::run(args),
        Some(Command::Robustness(args)) => robustness::run(args),
        Some(Command::Replay(args)) => replay::run(args),
        Some(Command::Identify(args)) => identify::run(args),
        Some(Command::Tune(args)) => tune::run(args),
        Some(Command::Leaderboard(args)) => leaderboard::run(args),
        Some(Command::Completions(args)) => shell::completions(args),
        Some(Command::Man) => shell::man(),
    }
}

/// Standard output through a buffer whose every error is returned, never a panic
/// (`println!` panics on a closed or full stdout). A closed pipe ends the run quietly
/// with 0 (see [`exit_code`]); any other error is the user's: exit 2 with the reason.
pub(crate) struct Stdout(std::io::BufWriter<std::io::StdoutLock<'static>>);

/// A failed write to standard output.
#[derive(Debug, Error)]
#[error("cannot write to standard output: {0}")]
pub struct StdoutError(#[source] pub std::io::Error);

impl Stdout {
    pub(crate) fn new() -> Self {
        Self(std::io::BufWriter::new(std::io::stdout().lock()))
    }

    /// Writes `text` and flushes it: for reports, printed as they are made.
    pub(crate) fn print(text: impl std::fmt::Display) -> Result<(), StdoutError> {
        let mut out = Self::new();
        write!(out, "{text}").map_err(StdoutError)?;
        out.finish()
    }

    /// Flushes what is buffered.
    pub(crate) fn finish(mut self) -> Result<(), StdoutError> {
        self.0.flush().map_err(StdoutError)
    }
}

impl Write for Stdout {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }
}

/// The steps one run may take: 2^40, some ten hours on one core.
pub const MAX_STEPS: f64 = (1u64 << 40) as f64;
/// Above this many steps a command says how many before it starts (a couple of
/// seconds of work), and shows a progress bar when stderr is a terminal.
pub const LARGE_STEPS: f64 = 5e7;
/// The smallest integration step a command accepts, seconds.
pub const MIN_DT: f64 = 1e-9;

/// Refuses a run of `seconds` at `dt` that could not end: more than [`MAX_STEPS`]
/// steps, or a step below [`MIN_DT`]. Returns the number of steps.
pub(crate) fn check_steps(what: &str, seconds: f64, dt: f64) -> Result<u64> {
    if dt.is_nan() || dt < MIN_DT {
        anyhow::bail!(
            "dt = {} s is below the smallest step of {MIN_DT:e} s; give a larger --dt or sim.dt",
            figure(dt)
        );
    }
    let steps = (seconds / dt).round();
    if steps.is_nan() || steps > MAX_STEPS {
        anyhow::bail!(
            "{what} of {} s at dt = {} s is {steps:.3e} steps, more than the {MAX_STEPS:.3e} (2^40) a run may take; shorten it or raise dt",
            figure(seconds),
            figure(dt)
        );
    }
    Ok(steps as u64)
}

/// A number for a message: with an exponent where plain digits would be long.
pub(crate) fn figure(x: f64) -> String {
    let plain = format!("{x}");
    let exp = format!("{x:e}");
    if plain.len() > exp.len() + 2 { exp } else { plain }
}

/// A progress bar on stderr for `total` steps: drawn only when stderr is a terminal
/// and the run is long; the run's size is stated first when it is large.
pub(crate) fn step_progress(what: &str, total: u64) -> indicatif::ProgressBar {
    if (total as f64) < LARGE_STEPS {
        return indicatif::ProgressBar::hidden();
    }
    say(format_args!(
        "{what}: {total} steps ({:.1e}); Ctrl+C stops it\n",
        total as f64
    ));
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {percent}% of {len} steps, eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

/// Whether a file option names standard output: `-`.
/// `text` for the output `flag` (e.g. `--json`): printed at once where `path` is
/// standard output, else written in full to a staged file, put in place by the
/// command's `commit` with the others.
pub(crate) fn stage_text(
    flag: &str,
    path: &Path,
    text: &str,
    staged: &mut Vec<pendubot_core::output::Staged>,
) -> Result<()> {
    use std::io::Write;
    if is_stdout(path) {
        Stdout::print(text).with_context(|| format!("{flag} -"))?;
    } else {
        let file = pendubot_core::output::write_staged(path, |w| Ok(w.write_all(text.as_bytes())?));
        staged.push(file.with_context(|| flag.to_string())?);
    }
    Ok(())
}

/// Says which of `paths` were written to files (standard output says nothing).
pub(crate) fn report_written(reports: Reports, paths: &[Option<&std::path::PathBuf>]) -> Result<()> {
    for path in paths.iter().flatten() {
        if !is_stdout(path) {
            reports.print(format_args!("wrote {}\n", path.display()))?;
        }
    }
    Ok(())
}

pub(crate) fn is_stdout(path: &Path) -> bool {
    path.as_os_str() == "-"
}

/// At most one of `outputs` (flag, path) is `-`, standard output; returns whether
/// one is. The command's reports then go to standard error.
pub(crate) fn stdout_output(outputs: &[(&str, Option<&Path>)]) -> Result<bool> {
    let dashes: Vec<&str> = outputs
        .iter()
        .filter(|(_, p)| p.is_some_and(is_stdout))
        .map(|(flag, _)| *flag)
        .collect();
    if let [first, second, ..] = dashes[..] {
        anyhow::bail!("{first} - and {second} - both name standard output; give one of them a file");
    }
    Ok(!dashes.is_empty())
}

/// Where a command's reports go: standard output, or standard error while one of
/// its outputs is standard output (`--csv -`), so that the output stays clean.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Reports {
    pub(crate) to_stderr: bool,
}

impl Reports {
    /// Prints `text` where reports go; standard error cannot fail a command.
    pub(crate) fn print(self, text: impl std::fmt::Display) -> Result<(), StdoutError> {
        if self.to_stderr {
            say(text);
            Ok(())
        } else {
            Stdout::print(text)
        }
    }
}

/// Refuses two outputs, or an output and an input, that are one file.
pub(crate) fn check_distinct(a: (&str, &Path), b: (&str, &Path)) -> Result<()> {
    // Standard output is no file of either.
    if is_stdout(a.1) || is_stdout(b.1) {
        return Ok(());
    }
    if pendubot_core::output::same_file(a.1, b.1) {
        anyhow::bail!(
            "{} {} and {} {} are the same file; give each its own",
            a.0,
            a.1.display(),
            b.0,
            b.1.display()
        );
    }
    Ok(())
}

/// Fails early, before any work, when an output cannot be written (its folder is
/// missing, or it is a folder or a socket).
pub(crate) fn check_output(flag: &str, path: &Path) -> Result<()> {
    if is_stdout(path) {
        return Ok(());
    }
    pendubot_core::output::destination(path).map_err(|e| anyhow::anyhow!("{flag} {e}"))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_layers_below_keep_the_commands_limits_and_codes() {
        assert_eq!(pendubot_batch::robustness::MAX_STEPS, MAX_STEPS);
        assert_eq!(pendubot_app::ui::x11::EXIT_DISPLAY_LOST, EXIT_MACHINE);
    }
}
