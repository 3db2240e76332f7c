//! `pendubot tune`: the keys of a scenario that give the highest score on a protocol
//! (robustness, or a performance protocol's score), searched by CMA-ES, written as a
//! scenario file.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;

use super::{Reports, ScenarioArgs, Stdout, check_distinct, check_output, is_stdout};
use pendubot_batch::robustness::{Protocol, TuneKey, tune};
use pendubot_core::output::write_atomic;

#[derive(Debug, Args)]
pub struct TuneArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// The protocol scored: dfki-v1, dfki-v2 (robustness), dfki-perf-v1, dfki-perf-v2
    /// (performance), book, or a protocol TOML file.
    #[arg(long, value_name = "NAME|FILE", default_value = "dfki-v1")]
    pub protocol: String,
    /// The keys searched, comma-separated, each KEY or KEY:MIN:MAX, e.g.
    /// gains.kp,gains.kd,gains.ke:0.01:10.
    #[arg(long, value_name = "KEY[:MIN:MAX],...", allow_hyphen_values = true)]
    pub keys: String,
    /// Protocol runs (evaluations of the score) at most.
    #[arg(long, value_name = "N", default_value_t = 60)]
    pub budget: usize,
    /// The seed of the search and of every noise draw: the same seed, the same result.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub seed: u32,
    /// Write the best scenario found here (a scenario TOML file), or to standard
    /// output with -.
    #[arg(long, value_name = "FILE.toml|-")]
    pub out: Option<PathBuf>,
}

pub(crate) fn run(args: TuneArgs) -> Result<i32> {
    let scenario = args.scenario.load()?;
    let protocol = Protocol::load(&args.protocol)?;
    let keys = args
        .keys
        .split(',')
        .map(|k| TuneKey::parse(k, &scenario).map_err(|e| anyhow::anyhow!("--keys {e}")))
        .collect::<Result<Vec<_>>>()?;
    for (i, k) in keys.iter().enumerate() {
        if keys[..i].iter().any(|other| other.key == k.key) {
            bail!("--keys {}: {} is given twice; give each key once", args.keys, k.key);
        }
    }
    // The scenario as it is, then at least one whole generation of CMA-ES.
    let population = 4 + (3.0 * (keys.len() as f64).ln()).floor() as usize;
    if args.budget < 1 + population {
        bail!(
            "--budget {}: give at least {} runs for {} key(s): the scenario as it is, and one generation of {population}",
            args.budget,
            1 + population,
            keys.len()
        );
    }
    if let Some(out) = &args.out {
        if !is_stdout(out) && !out.extension().is_some_and(|e| e.eq_ignore_ascii_case("toml")) {
            bail!(
                "--out {}: the best scenario is a TOML file; give a name ending in .toml, or - for standard output",
                out.display()
            );
        }
        check_output("--out", out)?;
        for input in [&args.scenario.scenario, &args.protocol] {
            check_distinct(("--out", out), ("an input", Path::new(input)))?;
        }
    }
    let names: Vec<String> = keys
        .iter()
        .map(|k| {
            format!(
                "{} in [{}, {}]{}",
                k.key,
                k.min,
                k.max,
                if k.log { " (log)" } else { "" }
            )
        })
        .collect();
    // The scenario on standard output keeps it to itself: the reports go to stderr.
    let reports = Reports {
        to_stderr: args.out.as_deref().is_some_and(is_stdout),
    };
    reports.print(format_args!(
        "tune on {} by CMA-ES, at most {} protocol runs, seed {}: {}\n",
        protocol.name,
        args.budget,
        args.seed,
        names.join(", ")
    ))?;
    // A robustness score in percent, as the leaderboards give it; a performance score
    // as the fraction its board prints.
    let performance = protocol.performance().is_some();
    let shown = |s: f64| {
        if performance {
            format!("{s:.4}")
        } else {
            format!("{:.1} %", 100.0 * s)
        }
    };
    let start = Instant::now();
    let mut report = Ok(());
    let tuned = tune(
        &protocol,
        &scenario,
        &keys,
        args.budget,
        args.seed,
        &mut |generation, evals, best| {
            if report.is_err() {
                return;
            }
            let values: Vec<String> = keys
                .iter()
                .zip(&best.values)
                .map(|(k, v)| format!("{} = {v:.6}", k.key))
                .collect();
            let score = best.score.map_or("refused".to_string(), shown);
            report = reports.print(format_args!(
                "generation {generation:3}, {evals:4} runs, {:6.1} s: best {score} at {}\n",
                start.elapsed().as_secs_f64(),
                values.join(", ")
            ));
        },
    )?;
    report?;
    let Some(score) = tuned.best.score else {
        bail!(
            "no valid scenario: all {} scenarios tried were refused, so there is no best to write; the first was refused with: {}",
            tuned.evaluations,
            tuned.first_refusal.as_deref().unwrap_or("no reason given")
        );
    };
    reports.print(format_args!(
        "best {} {} after {} runs in {} generations\n",
        if performance { "score" } else { "overall" },
        shown(score),
        tuned.evaluations,
        tuned.generations
    ))?;
    match &args.out {
        Some(path) if is_stdout(path) => {
            let text = tuned.scenario.to_toml().context("the best scenario as TOML")?;
            Stdout::print(text).context("--out -")?;
        }
        Some(path) => {
            let text = tuned.scenario.to_toml().context("the best scenario as TOML")?;
            write_atomic(path, |w| Ok(std::io::Write::write_all(w, text.as_bytes())?))
                .with_context(|| format!("--out {}", path.display()))?;
            reports.print(format_args!("wrote {}\n", path.display()))?;
        }
        None => {
            let sets: Vec<String> = keys
                .iter()
                .zip(&tuned.best.values)
                .map(|(k, v)| format!("--set {}={v}", k.key))
                .collect();
            Stdout::print(format_args!("{}\n", sets.join(" ")))?;
        }
    }
    Ok(0)
}
