//! The command line: `pendubot [app] | simulate | scenarios | ...`.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};

use crate::export::{CSV_HEADER, csv_row, write_atomic};
use crate::scenario::{DEFAULT_PRESET, PRESETS, Scenario};
use crate::summary;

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

/// An error that is the user's to fix: printed, exit code 2.
pub const EXIT_USAGE: i32 = 2;
/// The simulation ran but diverged.
pub const EXIT_DIVERGED: i32 = 1;

pub fn run(cli: Cli) -> Result<i32> {
    match cli.command {
        None => anyhow::bail!("the window is not built yet; use `pendubot simulate`"),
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
    Ok(if sim.diverged().is_some() {
        EXIT_DIVERGED
    } else {
        0
    })
}
