//! `pendubot replay`: the scenario's plant replayed from every measured state of a
//! record under the recorded torque, against what the robot did: the errors as a
//! function of the horizon, the whole run overlaid, one number to quote.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;

use super::pictures::{Painter, parse_size};
use super::{Reports, ScenarioArgs, Stdout, check_distinct, check_output, is_stdout, stdout_output};
use pendubot_core::output::{Staged, commit, number, stage_png, write_staged};
use pendubot_core::record::{Record, ReplayOptions, ReplayReport, TorqueSource, replay};

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The record: the DFKI platform's measured-data CSV or a `pendubot simulate --csv`
    /// trace, plain or gzip-compressed.
    #[arg(value_name = "RECORD")]
    pub record: PathBuf,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// How long each replay runs, s (errors every 0.05 s up to it).
    #[arg(long, value_name = "S", default_value_t = 1.0, allow_negative_numbers = true)]
    pub horizon: f64,
    /// Replay from every N-th sample.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub every: u64,
    /// The recorded torque that drives the plant.
    #[arg(long, value_name = "WHICH", default_value = "measured", value_parser = TorqueSource::NAMES)]
    pub torque: String,
    /// The angle error, rad, whose crossing the report quotes.
    #[arg(long, value_name = "RAD", default_value_t = 0.1)]
    pub threshold: f64,
    /// Write the picture (the errors against the horizon, the whole run overlaid) here.
    #[arg(long, value_name = "FILE.png")]
    pub out: Option<PathBuf>,
    /// The picture's size in pixels.
    #[arg(long, value_name = "WxH", default_value = "1440x900")]
    pub size: String,
    /// The adapter the picture is drawn on, by (part of) its name.
    #[arg(long, value_name = "NAME")]
    pub adapter: Option<String>,
    /// Write the errors at each horizon as CSV here, or to standard output with -.
    #[arg(long, value_name = "FILE|-")]
    pub csv: Option<PathBuf>,
    /// Write the report as JSON here, or to standard output with -.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<PathBuf>,
}

/// The CSV header of [`write_csv`].
pub const CSV_HEADER: &str = "horizon,replays,rms_q1,rms_dq1,rms_q2,rms_dq2,worst_q1,worst_dq1,worst_q2,worst_dq2";

/// One row per horizon: the replays that reached it, the RMS and worst errors of
/// `(q1, dq1, q2, dq2)`.
pub fn write_csv(w: &mut dyn Write, report: &ReplayReport) -> std::io::Result<()> {
    writeln!(w, "{CSV_HEADER}")?;
    for h in &report.horizons {
        write!(w, "{},{}", number(h.horizon), h.count)?;
        for v in h.rms.iter().chain(&h.worst) {
            write!(w, ",{}", number(*v))?;
        }
        writeln!(w)?;
    }
    Ok(())
}

/// The report as JSON: the quoted horizon (null: not within the longest), the
/// replays, and the errors at each horizon.
pub fn json(report: &ReplayReport, threshold: f64) -> String {
    let quoted = report
        .angle_horizon
        .map_or("null".to_string(), |h| number(h).to_string());
    let rows: Vec<String> = report
        .horizons
        .iter()
        .map(|h| {
            let list = |v: &[f64; 4]| v.iter().map(|x| number(*x).to_string()).collect::<Vec<_>>().join(", ");
            format!(
                "{{\"horizon\": {}, \"replays\": {}, \"rms\": [{}], \"worst\": [{}]}}",
                number(h.horizon),
                h.count,
                list(&h.rms),
                list(&h.worst)
            )
        })
        .collect();
    format!(
        "{{\"threshold\": {}, \"angle_horizon\": {quoted}, \"replays\": {}, \"diverged\": {}, \"columns\": [\"q1\", \"dq1\", \"q2\", \"dq2\"], \"horizons\": [{}]}}\n",
        number(threshold),
        report.starts,
        report.diverged,
        rows.join(", ")
    )
}

/// The one sentence a user can quote.
fn quote(report: &ReplayReport, threshold: f64, horizon: f64) -> String {
    match report.angle_horizon {
        Some(h) => format!("the RMS angle error passes {threshold} rad at a horizon of {h:.3} s"),
        None => format!("the RMS angle error stays under {threshold} rad up to the horizon of {horizon} s"),
    }
}

/// The outputs can be written and are different files, and the picture is a PNG.
fn check_outputs(args: &ReplayArgs) -> Result<()> {
    if let Some(out) = &args.out
        && !out.extension().is_some_and(|e| e.eq_ignore_ascii_case("png"))
    {
        bail!("--out {}: give a file name ending in .png", out.display());
    }
    let outputs = [
        ("--out", args.out.as_deref()),
        ("--csv", args.csv.as_deref()),
        ("--json", args.json.as_deref()),
    ];
    stdout_output(&outputs)?;
    let named: Vec<(&str, &Path)> = outputs.iter().filter_map(|(f, p)| p.map(|p| (*f, p))).collect();
    for (i, a) in named.iter().enumerate() {
        check_output(a.0, a.1)?;
        check_distinct(*a, ("RECORD", &args.record))?;
        for b in &named[i + 1..] {
            check_distinct(*a, *b)?;
        }
    }
    Ok(())
}

pub(crate) fn run(args: ReplayArgs) -> Result<i32> {
    let scenario = args.scenario.load()?;
    let setup = scenario.setup()?;
    if !(args.horizon.is_finite() && args.horizon >= 0.05 && args.horizon <= 10.0) {
        bail!(
            "--horizon {}: give a horizon from 0.05 to 10 seconds",
            super::figure(args.horizon)
        );
    }
    if !(args.threshold.is_finite() && args.threshold > 0.0) {
        bail!(
            "--threshold {}: give a positive angle in radians",
            super::figure(args.threshold)
        );
    }
    check_outputs(&args)?;
    let size = parse_size(&args.size)?;
    // The adapter is found, and the size checked, before any replay runs.
    let mut painter = match &args.out {
        Some(_) => Some(Painter::for_size(args.adapter.as_deref(), "replay's picture", size)?),
        None => None,
    };
    let record = Record::load(&args.record)?;
    let mut options = ReplayOptions::new(args.horizon);
    options.every = usize::try_from(args.every).unwrap_or(usize::MAX);
    options.torque = TorqueSource::from_name(&args.torque).unwrap_or_default();
    options.max_dt = setup.config.dt;
    options.angle_threshold = args.threshold;
    let start = Instant::now();
    let report = replay(&setup.model, &record, &options)?;
    let seconds = start.elapsed().as_secs_f64();
    let name = if scenario.name.is_empty() {
        args.scenario.scenario.clone()
    } else {
        scenario.name.clone()
    };
    let reports = Reports {
        to_stderr: [&args.csv, &args.json].into_iter().flatten().any(|p| is_stdout(p)),
    };
    let mut text = format!(
        "{name} replayed against {} ({} samples, {:.1} s at {:.0} Hz, the {} torque): {} replays of {} s, {seconds:.2} s\n",
        record.origin,
        record.samples.len(),
        record.duration(),
        record.rate(),
        args.torque,
        report.starts,
        args.horizon,
    );
    if report.diverged > 0 {
        text += &format!("{} replays diverged before their horizon\n", report.diverged);
    }
    text += "horizon  rms q1   rms q2   worst q1 worst q2 rms dq1  rms dq2  (rad, rad/s)\n";
    for h in report.horizons.iter().filter(|h| {
        [0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0]
            .iter()
            .any(|x| (h.horizon - x).abs() < 1e-9)
            || (h.horizon - args.horizon).abs() < 1e-9
    }) {
        text += &format!(
            "{:<8.2} {:<8.4} {:<8.4} {:<8.4} {:<8.4} {:<8.3} {:<8.3}\n",
            h.horizon, h.rms[0], h.rms[2], h.worst[0], h.worst[2], h.rms[1], h.rms[3]
        );
    }
    let quoted = quote(&report, args.threshold, args.horizon);
    text += &quoted;
    text += "\n";
    reports.print(text)?;
    let picture = match &mut painter {
        Some(painter) => {
            let file = args.record.file_name().map_or_else(
                || args.record.display().to_string(),
                |f| f.to_string_lossy().into_owned(),
            );
            let caption = format!("{name} replayed against {file} (the {} torque): {quoted}", args.torque);
            Some(
                painter
                    .replay(size, &report, caption, args.threshold)
                    .context("--out")?,
            )
        }
        None => None,
    };
    let mut staged: Vec<Staged> = Vec::new();
    if let Some(path) = &args.csv {
        if is_stdout(path) {
            let mut out = Stdout::new();
            write_csv(&mut out, &report).context("--csv -: cannot write to standard output")?;
            out.finish()?;
        } else {
            staged.push(write_staged(path, |w| Ok(write_csv(w, &report)?)).context("--csv")?);
        }
    }
    if let Some(path) = &args.json {
        super::stage_text("--json", path, &json(&report, args.threshold), &mut staged)?;
    }
    if let (Some(path), Some(rgba)) = (&args.out, &picture) {
        staged.push(stage_png(path, size[0], size[1], rgba).context("--out")?);
    }
    commit(staged)?;
    super::report_written(reports, &[args.csv.as_ref(), args.json.as_ref(), args.out.as_ref()])?;
    Ok(0)
}
