//! `pendubot tune`: the keys of a scenario that give the highest score on a protocol
//! (robustness, or a performance protocol's score) or a weighted sum of several,
//! searched by CMA-ES from one start or several, written as a scenario file; every
//! trial as CSV, and the Pareto front of two protocols as a picture.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;

use super::pictures::{Painter, parse_size};
use super::{Reports, ScenarioArgs, Stdout, check_distinct, check_output, is_stdout};
use pendubot_batch::robustness::{Objective, Protocol, Search, TuneKey, Tuned, population, tune};
use pendubot_core::output::{Staged, commit, number, stage_png};

#[derive(Debug, Args)]
pub struct TuneArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// The protocol scored: dfki-v1, dfki-v2 (robustness), dfki-perf-v1, dfki-perf-v2
    /// (performance), book, or a protocol TOML file. Given more than once, the
    /// objective is the weighted sum of their scores (see --weights).
    #[arg(long, value_name = "NAME|FILE", default_value = "dfki-v1")]
    pub protocol: Vec<String>,
    /// The weight of each --protocol's score in the objective, comma-separated, in
    /// their order (default: 1 each).
    #[arg(long, value_name = "W,...", value_delimiter = ',', allow_negative_numbers = true)]
    pub weights: Vec<f64>,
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
    /// Searches after the first, each from a point drawn in the keys' box from its
    /// own seed (seed + 1, ...); the budget is shared between all of them.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub restarts: usize,
    /// Write every trial here as CSV: its search, the keys' values, each protocol's
    /// score and the objective's.
    #[arg(long, value_name = "FILE.csv")]
    pub trials: Option<PathBuf>,
    /// Draw the trials of two protocols against each other here, their Pareto front
    /// (the trials no other beats on both) marked.
    #[arg(long, value_name = "FILE.png")]
    pub pareto: Option<PathBuf>,
    /// The picture's size in pixels.
    #[arg(long, value_name = "WxH", default_value = "1200x900")]
    pub size: String,
    /// The adapter the picture is drawn on, by (part of) its name.
    #[arg(long, value_name = "NAME")]
    pub adapter: Option<String>,
    /// Write the best scenario found here (a scenario TOML file), or to standard
    /// output with -.
    #[arg(long, value_name = "FILE.toml|-")]
    pub out: Option<PathBuf>,
}

pub(crate) fn run(args: TuneArgs) -> Result<i32> {
    let scenario = args.scenario.load()?;
    let protocols = args
        .protocol
        .iter()
        .map(|p| Protocol::load(p))
        .collect::<Result<Vec<_>, _>>()?;
    let weights = if args.weights.is_empty() {
        vec![1.0; protocols.len()]
    } else {
        args.weights.clone()
    };
    if weights.len() != protocols.len() {
        bail!(
            "--weights: {} weight(s) for {} protocol(s); give one for each --protocol, in their order",
            weights.len(),
            protocols.len()
        );
    }
    if let Some(w) = weights.iter().find(|w| !(w.is_finite() && **w > 0.0)) {
        bail!("--weights: {}: give positive weights", super::figure(*w));
    }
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
    // Each search: the start, then at least one whole generation of CMA-ES.
    let population = population(keys.len());
    let searches = args.restarts.saturating_add(1);
    let search = Search {
        budget: args.budget,
        seed: args.seed,
        searches,
    };
    if search.share() < 1 + population {
        if searches == 1 {
            bail!(
                "--budget {}: give at least {} runs for {} key(s): the scenario as it is, and one generation of {population}",
                args.budget,
                1 + population,
                keys.len()
            );
        }
        bail!(
            "--budget {}: give at least {} runs for {} key(s) and {searches} searches: each its start and one generation of {population}",
            args.budget,
            searches * (1 + population),
            keys.len()
        );
    }
    if args.pareto.is_some() && protocols.len() != 2 {
        bail!(
            "--pareto draws two protocols' scores against each other; give --protocol twice (here {})",
            protocols.len()
        );
    }
    check_outputs(&args)?;
    let size = parse_size(&args.size)?;
    // The adapter is found, and the size checked, before any run.
    let mut painter = match &args.pareto {
        Some(_) => Some(Painter::for_size(args.adapter.as_deref(), "Pareto front", size)?),
        None => None,
    };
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
    let objective_words = if protocols.len() == 1 {
        protocols[0].name.clone()
    } else {
        protocols
            .iter()
            .zip(&weights)
            .map(|(p, w)| format!("{w} x {}", p.name))
            .collect::<Vec<_>>()
            .join(" + ")
    };
    reports.print(format_args!(
        "tune on {objective_words} by CMA-ES, at most {} protocol runs{}, seed {}: {}\n",
        args.budget,
        if searches > 1 {
            format!(" in {searches} searches")
        } else {
            String::new()
        },
        args.seed,
        names.join(", ")
    ))?;
    // A robustness score in percent, as the leaderboards give it; a performance score
    // (or a weighted sum) as the fraction its board prints.
    let in_percent = protocols.len() == 1 && protocols[0].performance().is_none();
    let shown = |s: f64| {
        if in_percent {
            format!("{:.1} %", 100.0 * s)
        } else {
            format!("{s:.4}")
        }
    };
    let objective = Objective {
        terms: protocols.iter().cloned().zip(weights.iter().copied()).collect(),
    };
    let start = Instant::now();
    let mut report = Ok(());
    let tuned = tune(
        &objective,
        &scenario,
        &keys,
        search,
        &mut |index, generation, evals, best| {
            if report.is_err() {
                return;
            }
            let values: Vec<String> = keys
                .iter()
                .zip(&best.values)
                .map(|(k, v)| format!("{} = {v:.6}", k.key))
                .collect();
            let score = best.score.map_or("refused".to_string(), shown);
            let which = if searches > 1 {
                format!("search {}, ", index + 1)
            } else {
                String::new()
            };
            report = reports.print(format_args!(
                "{which}generation {generation:3}, {evals:4} runs, {:6.1} s: best {score} at {}\n",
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
    let each = match (&tuned.best.scores, protocols.len()) {
        (Some(scores), 2..) => format!(
            " ({})",
            protocols
                .iter()
                .zip(scores)
                .map(|(p, s)| format!("{} {s:.4}", p.name))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        _ => String::new(),
    };
    reports.print(format_args!(
        "best {} {}{each} after {} runs in {} generations\n",
        if protocols.len() > 1 {
            "objective"
        } else if in_percent {
            "overall"
        } else {
            "score"
        },
        shown(score),
        tuned.evaluations,
        tuned.generations
    ))?;
    // A bound the best lies on held the search back: say so, and how to widen it.
    for (k, bound) in tuned.binding(&keys) {
        reports.print(format_args!(
            "{} = {} lies at its bound {bound}: the best may lie beyond; widen it (--keys {}:MIN:MAX) where the key's range allows\n",
            k.key,
            tuned.best.values[keys.iter().position(|o| o.key == k.key).unwrap_or(0)],
            k.key
        ))?;
    }
    if protocols.len() == 2 {
        let front = tuned.pareto();
        reports.print(format_args!(
            "Pareto front ({} of {} trials): {}\n",
            front.len(),
            tuned.trials.len(),
            front
                .iter()
                .filter_map(|t| t.scores.as_ref().map(|s| format!("({:.4}, {:.4})", s[0], s[1])))
                .collect::<Vec<_>>()
                .join(" ")
        ))?;
    }
    let mut staged: Vec<Staged> = Vec::new();
    if let Some(path) = &args.trials {
        let text = trials_csv(&keys, &protocols, &tuned)?;
        super::stage_text("--trials", path, &text, &mut staged)?;
    }
    if let (Some(path), Some(painter)) = (&args.pareto, &mut painter) {
        let rgba = painter.pareto(size, &protocols, &tuned).context("--pareto")?;
        staged.push(stage_png(path, size[0], size[1], &rgba).context("--pareto")?);
    }
    match &args.out {
        Some(path) if is_stdout(path) => {
            let text = tuned.scenario.to_toml().context("the best scenario as TOML")?;
            commit(staged)?;
            Stdout::print(text).context("--out -")?;
        }
        Some(path) => {
            let text = tuned.scenario.to_toml().context("the best scenario as TOML")?;
            super::stage_text("--out", path, &text, &mut staged)?;
            commit(staged)?;
        }
        None => {
            commit(staged)?;
            let sets: Vec<String> = keys
                .iter()
                .zip(&tuned.best.values)
                .map(|(k, v)| format!("--set {}={v}", k.key))
                .collect();
            Stdout::print(format_args!("{}\n", sets.join(" ")))?;
        }
    }
    super::report_written(
        reports,
        &[
            args.trials.as_ref(),
            args.pareto.as_ref(),
            args.out.as_ref().filter(|p| !is_stdout(p)),
        ],
    )?;
    Ok(0)
}

/// The outputs can be written, are different files and different from the inputs.
fn check_outputs(args: &TuneArgs) -> Result<()> {
    if let Some(out) = &args.out
        && !is_stdout(out)
        && !out.extension().is_some_and(|e| e.eq_ignore_ascii_case("toml"))
    {
        bail!(
            "--out {}: the best scenario is a TOML file; give a name ending in .toml, or - for standard output",
            out.display()
        );
    }
    if let Some(p) = &args.pareto
        && !p.extension().is_some_and(|e| e.eq_ignore_ascii_case("png"))
    {
        bail!("--pareto {}: give a file name ending in .png", p.display());
    }
    let outputs: Vec<(&str, &Path)> = [
        ("--out", args.out.as_deref().filter(|p| !is_stdout(p))),
        ("--trials", args.trials.as_deref()),
        ("--pareto", args.pareto.as_deref()),
    ]
    .into_iter()
    .filter_map(|(f, p)| p.map(|p| (f, p)))
    .collect();
    for (i, a) in outputs.iter().enumerate() {
        check_output(a.0, a.1)?;
        for input in std::iter::once(&args.scenario.scenario).chain(&args.protocol) {
            check_distinct(*a, ("an input", Path::new(input)))?;
        }
        for b in &outputs[i + 1..] {
            check_distinct(*a, *b)?;
        }
    }
    Ok(())
}

/// Every trial: its search, the keys' values, each protocol's score and the
/// objective's (empty where the scenario was refused); fields quoted where RFC 4180
/// needs it (a protocol's name from its file).
fn trials_csv(keys: &[TuneKey], protocols: &[Protocol], tuned: &Tuned) -> Result<String> {
    let mut csv = csv::Writer::from_writer(Vec::new());
    let mut header = vec!["search".to_string()];
    header.extend(keys.iter().map(|k| k.key.to_string()));
    header.extend(protocols.iter().map(|p| p.name.clone()));
    header.push("objective".to_string());
    csv.write_record(&header)?;
    for t in &tuned.trials {
        let mut row = vec![(t.search + 1).to_string()];
        row.extend(t.values.iter().map(|v| number(*v).to_string()));
        match &t.scores {
            Some(scores) => row.extend(scores.iter().map(|s| number(*s).to_string())),
            None => row.extend(protocols.iter().map(|_| String::new())),
        }
        row.push(t.score.map(|s| number(s).to_string()).unwrap_or_default());
        csv.write_record(&row)?;
    }
    let bytes = csv.into_inner().map_err(|e| anyhow::anyhow!("the trials' CSV: {e}"))?;
    Ok(String::from_utf8(bytes)?)
}
