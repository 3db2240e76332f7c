//! `pendubot identify`: the plant's parameters from records, by least squares on the
//! dynamics (linear in them), with their standard errors and the fit's residual; the
//! identified plant written as a scenario that `simulate`, `replay` and `robustness`
//! take.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;

use super::{ScenarioArgs, Stdout, check_distinct, check_output};
use pendubot_core::output::write_atomic;
use pendubot_core::record::{
    IDENTIFIABLE, Identified, IdentifyError, IdentifyOptions, Record, Smoother, Speeds, TorqueSource, identify,
    scenario_with_plant,
};
use pendubot_core::scenario::{Key, Scenario};

#[derive(Debug, Args)]
pub struct IdentifyArgs {
    /// The records: DFKI platform measured-data CSVs or `pendubot simulate --csv`
    /// traces, plain or gzip-compressed.
    #[arg(value_name = "RECORD", required = true)]
    pub records: Vec<PathBuf>,
    /// The scenario whose plant gives g, the gear ratio, the Coulomb steepness and the
    /// parameters not estimated (and the rest of the written scenario).
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// The parameters to estimate, as scenario keys, comma-separated (default: all ten
    /// the dynamics are linear in).
    #[arg(long, value_name = "KEY,..", value_delimiter = ',')]
    pub keys: Vec<String>,
    /// The recorded torque the robot applied.
    #[arg(long, value_name = "WHICH", default_value = "measured", value_parser = TorqueSource::NAMES)]
    pub torque: String,
    /// Where the speeds come from: the measured ones, or the filtered derivative of
    /// the measured angles.
    #[arg(long, value_name = "FROM", default_value = "measured", value_parser = Speeds::NAMES)]
    pub speeds: String,
    /// The half-width of the local quadratic filter's window, s.
    #[arg(long, value_name = "S", default_value_t = 0.003, conflicts_with = "cutoff")]
    pub window: f64,
    /// Filter with a fourth-order Butterworth low-pass at this frequency instead,
    /// forward and backward (for a robot whose torque chatters faster than its arm
    /// follows: 4 Hz for the DFKI pendubot's records).
    #[arg(long, value_name = "HZ", allow_negative_numbers = true)]
    pub cutoff: Option<f64>,
    /// The largest condition number of the scaled regressor that counts as excited.
    #[arg(long, value_name = "N", default_value_t = 1e3)]
    pub condition_limit: f64,
    /// Write the scenario with the identified plant here (TOML).
    #[arg(long, value_name = "FILE.toml")]
    pub out: Option<PathBuf>,
}

/// The table of estimates beside the base plant's values.
pub fn table(found: &Identified) -> String {
    let mut text = format!(
        "{:<28} {:>14} {:>12} {:>14}\n",
        "parameter", "estimate", "std error", "scenario's"
    );
    for e in &found.estimates {
        let unit = e.key.unit().unwrap_or("");
        text += &format!(
            "{:<28} {:>14.6e} {:>12.2e} {:>14.6e}  {unit}\n",
            e.key.name(),
            e.value,
            e.std_error,
            e.base
        );
    }
    text += &format!(
        "residual: RMS {:.4} N m at the shoulder ({:.1}% of the RMS torque {:.3} N m), {:.4} N m at the elbow; {} samples; condition number {:.1}\n",
        found.residual[0],
        100.0 * found.residual[0] / found.torque_rms,
        found.torque_rms,
        found.residual[1],
        found.samples,
        found.condition
    );
    text
}

pub(crate) fn run(args: IdentifyArgs) -> Result<i32> {
    let scenario = args.scenario.load()?;
    let base = scenario.model()?;
    let keys = if args.keys.is_empty() {
        IDENTIFIABLE.to_vec()
    } else {
        args.keys
            .iter()
            .map(|k| Key::from_name(k.trim()).map_err(|e| anyhow::anyhow!("--keys: {e}")))
            .collect::<Result<Vec<_>>>()?
    };
    if !(args.window.is_finite() && args.window > 0.0 && args.window <= 1.0) {
        bail!(
            "--window {}: give a half-width from 0 to 1 s",
            super::figure(args.window)
        );
    }
    if let Some(hz) = args.cutoff
        && !(hz.is_finite() && hz > 0.0)
    {
        bail!("--cutoff {}: give a positive frequency in Hz", super::figure(hz));
    }
    if !(args.condition_limit.is_finite() && args.condition_limit >= 1.0) {
        bail!(
            "--condition-limit {}: give a number of at least 1",
            super::figure(args.condition_limit)
        );
    }
    if let Some(out) = &args.out {
        check_output("--out", out)?;
        for r in &args.records {
            check_distinct(("--out", out), ("RECORD", r))?;
        }
    }
    let start = Instant::now();
    let records = args
        .records
        .iter()
        .map(|p| Record::load(p))
        .collect::<Result<Vec<_>, _>>()?;
    let smoother = match args.cutoff {
        Some(cutoff) => {
            for (path, r) in args.records.iter().zip(&records) {
                let nyquist = 0.5 * r.rate();
                if cutoff >= nyquist {
                    bail!(
                        "--cutoff {}: {} is sampled at {:.0} Hz; give a cut-off under half that, {nyquist:.0} Hz",
                        super::figure(cutoff),
                        path.display(),
                        r.rate()
                    );
                }
            }
            Smoother::Butterworth { cutoff }
        }
        None => Smoother::Quadratic {
            half_width: args.window,
        },
    };
    let options = IdentifyOptions {
        keys,
        smoother,
        torque: TorqueSource::from_name(&args.torque).unwrap_or_default(),
        condition_limit: args.condition_limit,
        speeds: Speeds::from_name(&args.speeds).unwrap_or_default(),
    };
    let found = match identify(&records, &base, &options) {
        Ok(found) => found,
        // Sample by sample, a torque that chatters faster than the arm follows as a
        // rigid body (a bang-bang balancer) makes no plant: say what does.
        Err(e @ IdentifyError::Invalid(_)) if args.cutoff.is_none() => bail!(
            "identify: {e}; if the robot's torque chatters faster than its arm follows, fit below it with a low-pass: --cutoff HZ (4 for the DFKI pendubot's records)"
        ),
        Err(e) => return Err(anyhow::Error::new(e).context("identify")),
    };
    let seconds = start.elapsed().as_secs_f64();
    let mut text = format!(
        "{} records, {} torque, {} speeds, filter: {}; {seconds:.2} s\n",
        records.len(),
        args.torque,
        args.speeds,
        smoother.describe()
    );
    text += &table(&found);
    Stdout::print(text)?;
    if let Some(path) = &args.out {
        let mut written = scenario_with_plant(&scenario, &found.model);
        // Named for what it is, so that reports on it do not pass for the base's.
        let base_name = if scenario.name.is_empty() {
            args.scenario.scenario.clone()
        } else {
            scenario.name.clone()
        };
        written.name = format!("{base_name}-identified");
        written.description = format!("{base_name}'s controller on the plant identified from records");
        let toml = written.to_toml().context("--out: cannot write the scenario as TOML")?;
        // What the loader reads back is what was identified, or nothing is written.
        let back = Scenario::from_toml(&toml, &path.display().to_string())?;
        if back.model()? != found.model {
            bail!("--out: the written plant would not read back as the identified one");
        }
        let header = format!(
            "# The plant identified by `pendubot identify` from {}; the rest is {}.\n",
            args.records
                .iter()
                .map(|p| p
                    .file_name()
                    .map_or_else(|| p.display().to_string(), |f| f.to_string_lossy().into_owned()))
                .collect::<Vec<_>>()
                .join(", "),
            args.scenario.scenario
        );
        write_atomic(path, |w| {
            use std::io::Write;
            w.write_all(header.as_bytes())?;
            w.write_all(toml.as_bytes())?;
            Ok(())
        })
        .context("--out")?;
        Stdout::print(format_args!("wrote {}\n", path.display()))?;
    }
    Ok(0)
}
