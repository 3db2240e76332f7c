//! `pendubot robustness`: a scenario's controller scored on a robustness protocol
//! (the DFKI pendubot benchmark, v1 or v2, or a protocol file), printed as the
//! leaderboard's row, with one CSV row per run, the scores as JSON, and a picture of
//! success against level per criterion.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;

use super::basin::{Backend, backend_label, check_precision};
use super::pictures::{Painter, parse_size};
use super::{LARGE_STEPS, Reports, ScenarioArgs, Stdout, check_distinct, check_output, is_stdout, stdout_output};
use pendubot_batch::Precision;
use pendubot_batch::robustness::{Engine, Protocol, RobustnessError, RunRecord, Scores, scores};
use pendubot_core::cancel::Stop;
use pendubot_core::output::{Staged, commit, number, stage_png, write_staged};

#[derive(Debug, Args)]
pub struct RobustnessArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// The protocol: dfki-v1, dfki-v2 (robustness), dfki-perf-v1, dfki-perf-v2
    /// (performance), book, or a protocol TOML file.
    #[arg(long, value_name = "NAME|FILE", default_value = "dfki-v1")]
    pub protocol: String,
    #[arg(long, value_enum, default_value_t = Backend::Cpu)]
    pub backend: Backend,
    /// The seed of every noise and pulse draw: the same seed, the same score.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub seed: u32,
    /// Write the picture (one panel per criterion: success against level) here.
    #[arg(long, value_name = "FILE.png")]
    pub out: Option<PathBuf>,
    /// The picture's size in pixels.
    #[arg(long, value_name = "WxH", default_value = "1440x900")]
    pub size: String,
    /// Write one CSV row per run here, or to standard output with -.
    #[arg(long, value_name = "FILE|-")]
    pub csv: Option<PathBuf>,
    /// Write the scores as fractions, as JSON, here, or to standard output with -.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<PathBuf>,
    /// The adapter the runs (--backend gpu) and the picture go on, by (part of) its name.
    #[arg(long, value_name = "NAME")]
    pub adapter: Option<String>,
    /// The GPU batch's float type (default f32): f64 where the adapter has double
    /// precision in shaders (SHADER_F64). The CPU runs are always f64.
    #[arg(long, value_enum, value_name = "TYPE")]
    pub precision: Option<Precision>,
}

/// The CSV header of [`write_csv`].
pub const CSV_HEADER: &str = "criterion,parameter,level,value,repetition,success,swing_up_time,peak_torque";

/// One row per run: its criterion, swept parameter (`pulses` for the pulses), level
/// (from 0), the level's value, repetition (from 0), success, first time in the
/// success box (empty if never) and peak |torque| until the run was judged.
pub fn write_csv(w: &mut dyn Write, protocol: &Protocol, records: &[RunRecord]) -> std::io::Result<()> {
    writeln!(w, "{CSV_HEADER}")?;
    // The csv crate quotes a field only where it must (a comma, a quote, a line
    // break), as RFC 4180 reads it back.
    let mut csv = csv::WriterBuilder::new()
        .has_headers(false)
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(w);
    let io = |e: csv::Error| match e.into_kind() {
        csv::ErrorKind::Io(io) => io,
        other => std::io::Error::other(format!("{other:?}")),
    };
    for r in records {
        let criterion = &protocol.criteria[r.spec.criterion];
        let parameter = criterion
            .sweeps()
            .get(r.spec.sweep)
            .map_or("pulses", |s| s.label.as_str());
        let t = r.swing_up_time.map(|t| number(t).to_string()).unwrap_or_default();
        csv.write_record([
            criterion.name.as_str(),
            parameter,
            &r.spec.level.to_string(),
            &number(r.spec.value).to_string(),
            &r.spec.repetition.to_string(),
            &r.success.to_string(),
            &t,
            &number(r.peak_torque).to_string(),
        ])
        .map_err(io)?;
    }
    csv.flush()
}

/// The scores as fractions: `{"model": .., ..., "overall": ..}`, keyed by the
/// criteria's names.
pub fn json(scores: &Scores) -> String {
    let mut parts: Vec<String> = scores
        .criteria
        .iter()
        .map(|c| format!("{}: {}", serde_json::Value::from(c.name.as_str()), number(c.score)))
        .collect();
    parts.push(format!("\"overall\": {}", number(scores.overall)));
    format!("{{{}}}\n", parts.join(", "))
}

/// The leaderboard's row: a header of the criteria's titles and their scores in
/// percent.
pub fn table(scores: &Scores) -> String {
    // A bar in a title would end its cell: escaped, as GitHub's tables read it.
    let mut titles: Vec<String> = scores.criteria.iter().map(|c| c.title.replace('|', "\\|")).collect();
    titles.push("Overall".to_string());
    let mut values: Vec<f64> = scores.criteria.iter().map(|c| c.score).collect();
    values.push(scores.overall);
    let cells: Vec<String> = titles
        .iter()
        .zip(&values)
        .map(|(t, v)| format!("{:>w$.1}", 100.0 * v, w = t.len()))
        .collect();
    format!("| {} |\n| {} |\n", titles.join(" | "), cells.join(" | "))
}

/// The outputs can be written and are different files, and the picture is a PNG.
fn check_outputs(args: &RobustnessArgs) -> Result<()> {
    if let Some(out) = &args.out
        && !out.extension().is_some_and(|e| e.eq_ignore_ascii_case("png"))
    {
        bail!("--out {}: give a file name ending in .png", out.display());
    }
    stdout_output(&[
        ("--out", args.out.as_deref()),
        ("--csv", args.csv.as_deref()),
        ("--json", args.json.as_deref()),
    ])?;
    let outputs: Vec<(&str, &Path)> = [("--out", &args.out), ("--csv", &args.csv), ("--json", &args.json)]
        .into_iter()
        .filter_map(|(flag, p)| p.as_deref().map(|p| (flag, p)))
        .collect();
    for (i, &(flag, path)) in outputs.iter().enumerate() {
        check_output(flag, path)?;
        for &other in &outputs[i + 1..] {
            check_distinct((flag, path), other)?;
        }
        for input in [&args.scenario.scenario, &args.protocol] {
            check_distinct((flag, path), ("an input", Path::new(input)))?;
        }
    }
    Ok(())
}

pub(crate) fn run(args: RobustnessArgs) -> Result<i32> {
    let scenario = args.scenario.load()?;
    let protocol = Protocol::load(&args.protocol)?;
    let size = parse_size(&args.size)?;
    check_outputs(&args)?;
    let engine = Engine::new(protocol, &scenario, args.seed)?;
    if let Some(rule) = engine.protocol().performance() {
        let name = if scenario.name.is_empty() {
            args.scenario.scenario.clone()
        } else {
            scenario.name.clone()
        };
        return super::performance::run(&args, &engine, rule, &name);
    }
    // The picture's adapter before the runs, so that a missing one costs no time.
    let mut maker = match &args.out {
        Some(_) => Some(Painter::for_size(args.adapter.as_deref(), "picture", size)?),
        None => None,
    };
    let protocol = engine.protocol();
    let runs = protocol.runs();
    let steps = protocol.steps();
    let bar = if runs as f64 * steps as f64 >= LARGE_STEPS {
        super::say(format_args!(
            "robustness: {runs} runs of up to {steps} steps; Ctrl+C stops it\n"
        ));
        let bar = indicatif::ProgressBar::new(runs as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {per_sec}, eta {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    } else {
        indicatif::ProgressBar::hidden()
    };
    let precision = check_precision(args.precision, args.backend, None)?;
    // The compute adapter before the runs too, and out of their time.
    let gpu = match args.backend {
        #[cfg(feature = "gpu")]
        Backend::Gpu => Some(pendubot_gpu::headless(args.adapter.as_deref()).context("--backend gpu")?),
        #[cfg(not(feature = "gpu"))]
        Backend::Gpu => return Err(Backend::not_built()),
        Backend::Cpu => None,
    };
    let start = Instant::now();
    let mut progress = |batch: &[RunRecord]| {
        bar.inc(batch.len() as u64);
        Stop::process().check().map_err(RobustnessError::Interrupted)
    };
    #[cfg(not(feature = "gpu"))]
    let gpu: Option<std::convert::Infallible> = gpu;
    let (records, label) = match &gpu {
        #[cfg(feature = "gpu")]
        Some(gpu) => (
            engine.run_gpu(gpu, precision, &mut progress)?,
            format!(
                "{}, {}",
                backend_label(Backend::Gpu, precision),
                pendubot_gpu::describe(&gpu.adapter.get_info())
            ),
        ),
        #[cfg(not(feature = "gpu"))]
        Some(never) => match *never {},
        None => (
            engine.run_cpu(&mut progress)?,
            format!(
                "{}, {} threads",
                backend_label(Backend::Cpu, precision),
                rayon::current_num_threads()
            ),
        ),
    };
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    let scores = scores(protocol, &records);
    let name = if scenario.name.is_empty() {
        args.scenario.scenario.clone()
    } else {
        scenario.name.clone()
    };
    // The picture is made before any file is written: a failed drawing leaves nothing.
    let picture = match &mut maker {
        Some(maker) => Some(
            maker
                .robustness(size, protocol, &name, &records, &scores)
                .context("--out")?,
        ),
        None => None,
    };
    let reports = Reports {
        to_stderr: [&args.csv, &args.json].into_iter().flatten().any(|p| is_stdout(p)),
    };
    reports.print(format_args!(
        "{} on {name} (seed {}): {runs} runs of {steps} steps at most, {label}, {seconds:.2} s\n{}",
        protocol.name,
        args.seed,
        table(&scores)
    ))?;
    // Every file is written in full before any is put in place: a failure or a
    // Ctrl+C meanwhile leaves all of them as they were.
    let mut staged: Vec<Staged> = Vec::new();
    if let Some(path) = &args.csv {
        if is_stdout(path) {
            let mut out = Stdout::new();
            write_csv(&mut out, protocol, &records).context("--csv -: cannot write to standard output")?;
            out.finish()?;
        } else {
            staged.push(write_staged(path, |w| Ok(write_csv(w, protocol, &records)?)).context("--csv")?);
        }
    }
    if let Some(path) = &args.json {
        if is_stdout(path) {
            Stdout::print(json(&scores)).context("--json -")?;
        } else {
            staged.push(write_staged(path, |w| Ok(w.write_all(json(&scores).as_bytes())?)).context("--json")?);
        }
    }
    if let (Some(path), Some(rgba)) = (&args.out, &picture) {
        staged.push(stage_png(path, size[0], size[1], rgba).context("--out")?);
    }
    commit(staged)?;
    for path in [&args.csv, &args.json, &args.out].into_iter().flatten() {
        if !is_stdout(path) {
            reports.print(format_args!("wrote {}\n", path.display()))?;
        }
    }
    Ok(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use pendubot_batch::robustness::CriterionScore;

    fn scores(names: &[(&str, &str, f64)]) -> Scores {
        let criteria: Vec<CriterionScore> = names
            .iter()
            .map(|&(name, title, score)| CriterionScore {
                name: name.to_string(),
                title: title.to_string(),
                score,
                passed: 0,
                of: 0,
            })
            .collect();
        let overall = criteria.iter().map(|c| c.score).sum::<f64>() / criteria.len() as f64;
        Scores { criteria, overall }
    }

    #[test]
    fn the_json_has_the_issues_keys_and_the_table_the_leaderboards_columns() {
        let v2 = Protocol::load("dfki-v2").expect("v2");
        let s = scores(
            &v2.criteria
                .iter()
                .map(|c| (c.name.as_str(), c.title.as_str(), 0.5))
                .collect::<Vec<_>>(),
        );
        assert_eq!(
            json(&s),
            "{\"model\": 0.5, \"velocity_noise\": 0.5, \"torque_noise\": 0.5, \"torque_step_response\": 0.5, \"time_delay\": 0.5, \"perturbations\": 0.5, \"overall\": 0.5}\n"
        );
        let t = table(&s);
        assert_eq!(
            t.lines().next(),
            Some(
                "| Model | Velocity noise | Torque noise | Torque step response | Time delay | Perturbations | Overall |"
            )
        );
        assert!(t.lines().nth(1).is_some_and(|l| l.contains(" 50.0 |")), "{t}");
    }
}
