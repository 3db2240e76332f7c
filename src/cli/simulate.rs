//! `pendubot simulate`: a run without a window, its summary, optionally a CSV trace.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use super::{EXIT_DIVERGED, ScenarioArgs};
use crate::export::{CSV_HEADER, csv_row, write_atomic};
use crate::scenario::Key;
use crate::summary;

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

pub(crate) fn run(args: SimulateArgs) -> Result<i32> {
    let mut scenario = args.scenario.load_unvalidated()?;
    if let Some(d) = args.duration {
        scenario
            .set_number(Key::SimDuration, d)
            .map_err(|m| anyhow::anyhow!("--duration {d}: {m}"))?;
    }
    if let Some(dt) = args.dt {
        scenario
            .set_number(Key::SimDt, dt)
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
