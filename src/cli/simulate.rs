//! `pendubot simulate`: a run without a window, its summary, optionally a CSV trace.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;

use super::{EXIT_DIVERGED, ScenarioArgs, Stdout, check_distinct, check_output, check_steps, step_progress};
use pendubot_core::output::{csv_header, csv_row, write_atomic};
use pendubot_core::scenario::Key;
use pendubot_core::summary;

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
    /// Write a CSV row every N steps (with --csv).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub every: Option<u64>,
}

pub(crate) fn run(args: SimulateArgs) -> Result<i32> {
    if args.every.is_some() && args.csv.is_none() {
        anyhow::bail!(
            "--every sets the rows of the CSV trace, and no --csv was given; add --csv FILE (or --csv -), or drop --every"
        );
    }
    let mut scenario = args.scenario.load_unvalidated()?;
    if let Some(d) = args.duration {
        scenario
            .set_number(Key::SimDuration, d)
            .map_err(|m| anyhow::anyhow!("--duration {}: {m}", super::figure(d)))?;
    }
    if let Some(dt) = args.dt {
        scenario
            .set_number(Key::SimDt, dt)
            .map_err(|m| anyhow::anyhow!("--dt {}: {m}", super::figure(dt)))?;
    }
    // `/dev/stdout` is standard output too: the summary must not land in the trace.
    let to_stdout = args.csv.as_deref().is_some_and(|p| {
        ["-", "/dev/stdout", "/dev/fd/1", "/proc/self/fd/1"]
            .iter()
            .any(|s| p == Path::new(s))
    });
    if let Some(path) = args.csv.as_deref().filter(|_| !to_stdout) {
        check_output("--csv", path)?;
        check_distinct(("--csv", path), ("--scenario", Path::new(&args.scenario.scenario)))?;
    }
    let total = check_steps("the run", scenario.sim.duration, scenario.sim.dt)?;
    let setup = scenario.setup()?;
    let mut sim = setup.simulation();
    let duration = setup.duration;
    let every = args.every.unwrap_or(1);
    let progress = step_progress("simulate", total);
    // The hardware's columns only where there is hardware: the ideal loop's CSV stays
    // byte for byte what it was.
    let hardware = !setup.hardware.is_ideal();
    let mut run_with = |out: &mut dyn Write| -> Result<()> {
        writeln!(out, "{}", csv_header(hardware))?;
        csv_row(out, &sim.sample(), hardware)?;
        let mut io_error = None;
        // A divergence ends the trace where it happened; the report says so.
        sim.run_polling(duration, &mut |n| progress.inc(n), |sim| {
            if io_error.is_none()
                && sim.steps().is_multiple_of(every)
                && let Err(e) = csv_row(out, &sim.sample(), hardware)
            {
                io_error = Some(e);
            }
        })?;
        match io_error {
            Some(e) => Err(e.into()),
            None => Ok(()),
        }
    };
    match &args.csv {
        Some(_) if to_stdout => {
            let mut out = Stdout::new();
            run_with(&mut out).context("--csv -: cannot write to standard output")?;
            out.finish()?;
        }
        Some(path) => write_atomic(path, |w| run_with(w)).context("--csv")?,
        None => sim.run_polling(duration, &mut |n| progress.inc(n), |_| {})?,
    }
    progress.finish_and_clear();
    let report = summary::report(&scenario, &setup, &sim);
    if to_stdout {
        // The trace holds standard output; the report goes where messages go.
        super::say(report);
    } else {
        Stdout::print(report)?;
    }
    Ok(if sim.diverged().is_some() { EXIT_DIVERGED } else { 0 })
}
