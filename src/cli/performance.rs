//! `pendubot robustness` on a performance protocol (`dfki-perf-v1`, `dfki-perf-v2`):
//! the nominal run's measures and score printed as the board's row, the run written
//! row by row as CSV, the measures and score as JSON.

use std::io::Write;
use std::time::Instant;

use anyhow::{Context, Result, bail};

use super::robustness::RobustnessArgs;
use super::{Reports, Stdout, is_stdout};
use pendubot_batch::robustness::Engine;
use pendubot_batch::robustness::performance::{Performance, PerformanceRule, Trajectory, link_lengths, nominal_run};
use pendubot_core::output::{Staged, commit, number, write_staged};

/// The CSV header of [`write_csv`]: one row per step, our angles (q1 from the
/// horizontal, q2 relative), the torque held over the step that ended there.
pub const CSV_HEADER: &str = "time,q1,q2,dq1,dq2,tau";

pub fn write_csv(w: &mut dyn Write, trajectory: &Trajectory) -> std::io::Result<()> {
    writeln!(w, "{CSV_HEADER}")?;
    for ((t, x), tau) in trajectory.t.iter().zip(&trajectory.x).zip(&trajectory.tau) {
        writeln!(
            w,
            "{},{},{},{},{},{}",
            number(*t),
            number(x.q1),
            number(x.q2),
            number(x.dq1),
            number(x.dq2),
            number(*tau)
        )?;
    }
    Ok(())
}

/// `{"success": .., "swing_up_time": .., ..., "score": ..}`: the measures with a weight,
/// in the board's order (a swing-up time that never came is null).
pub fn json(rule: &PerformanceRule, p: &Performance) -> String {
    let mut parts = vec![format!("\"success\": {}", p.success)];
    for term in rule.weighted() {
        let v = p.value(term.measure).unwrap_or(f64::INFINITY);
        let shown = if v.is_finite() {
            number(v).to_string()
        } else {
            "null".to_string()
        };
        parts.push(format!("\"{}\": {shown}", term.measure.name()));
    }
    parts.push(format!("\"score\": {}", number(p.score)));
    format!("{{{}}}\n", parts.join(", "))
}

/// The board's row: success, the weighted measures, the score.
pub fn table(rule: &PerformanceRule, p: &Performance) -> String {
    let mut titles = vec!["Success".to_string()];
    let mut cells = vec![if p.success { "1/1" } else { "0/1" }.to_string()];
    for term in rule.weighted() {
        titles.push(term.measure.title().to_string());
        let v = p.value(term.measure).unwrap_or(f64::INFINITY);
        cells.push(if v.is_finite() {
            format!("{v:.3}")
        } else {
            "inf".to_string()
        });
    }
    titles.push("Score".to_string());
    cells.push(format!("{:.3}", p.score));
    let cells: Vec<String> = titles
        .iter()
        .zip(&cells)
        .map(|(t, c)| format!("{c:>w$}", w = t.chars().count()))
        .collect();
    format!("| {} |\n| {} |\n", titles.join(" | "), cells.join(" | "))
}

/// Runs and reports a performance protocol (the outputs are checked already).
pub(crate) fn run(args: &RobustnessArgs, engine: &Engine, rule: &PerformanceRule, name: &str) -> Result<i32> {
    if args.out.is_some() {
        bail!(
            "--out draws a robustness protocol's criteria; {} scores one run: write it with --csv, or draw the board with `pendubot leaderboard --board {} --out FILE.png`",
            engine.protocol().name,
            engine.protocol().name
        );
    }
    if args.backend != super::basin::Backend::Cpu {
        bail!(
            "--backend gpu runs a robustness protocol's many runs; {} scores one run, on the CPU: leave --backend out",
            engine.protocol().name
        );
    }
    let protocol = engine.protocol();
    let (l1, l2) = link_lengths(engine)?;
    let start = Instant::now();
    let trajectory = nominal_run(engine)?;
    let p = rule.evaluate(&trajectory, l1, l2, protocol.horizon);
    let seconds = start.elapsed().as_secs_f64();
    let reports = Reports {
        to_stderr: [&args.csv, &args.json].into_iter().flatten().any(|p| is_stdout(p)),
    };
    reports.print(format_args!(
        "{} on {name}: the nominal run, {} steps, CPU f64, {seconds:.2} s\n{}",
        protocol.name,
        trajectory.len(),
        table(rule, &p)
    ))?;
    let mut staged: Vec<Staged> = Vec::new();
    if let Some(path) = &args.csv {
        if is_stdout(path) {
            let mut out = Stdout::new();
            write_csv(&mut out, &trajectory).context("--csv -: cannot write to standard output")?;
            out.finish()?;
        } else {
            staged.push(write_staged(path, |w| Ok(write_csv(w, &trajectory)?)).context("--csv")?);
        }
    }
    if let Some(path) = &args.json {
        super::stage_text("--json", path, &json(rule, &p), &mut staged)?;
    }
    commit(staged)?;
    super::report_written(reports, &[args.csv.as_ref(), args.json.as_ref()])?;
    Ok(0)
}
