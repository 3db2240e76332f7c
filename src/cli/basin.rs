//! `pendubot basin`: a start map or a gain map, as a PNG heatmap and a CSV.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};

use crate::batch::{Axis, BatchError, Map, MapSpec, agreement, cell_scenario, heatmap_rgba, run_cpu, run_gpu};
use crate::cli::ScenarioArgs;
use crate::export::{number, write_atomic};
use crate::scenario::Scenario;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Backend {
    /// wgpu compute, f32 (a software adapter first, as for every headless command).
    Gpu,
    /// The core simulator, f64, on all cores.
    Cpu,
}

#[derive(Debug, Args)]
pub struct BasinArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// The swept key and range on the x axis, e.g. initial.q1:-3.1416:3.1416 or gains.ke:1:40.
    #[arg(long, value_name = "KEY:MIN:MAX", allow_hyphen_values = true)]
    pub x: String,
    /// The swept key and range on the y axis, e.g. initial.q2:-3.1416:3.1416 or gains.kd:0.1:2.
    #[arg(long, value_name = "KEY:MIN:MAX", allow_hyphen_values = true)]
    pub y: String,
    /// Cells: N for N x N, or WxH.
    #[arg(long, value_name = "N|WxH", default_value = "64")]
    pub grid: String,
    /// Simulated seconds per run (default: the scenario's sim.duration).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    #[arg(long, value_enum, default_value_t = Backend::Gpu)]
    pub backend: Backend,
    /// Run both backends and print how far their outcomes agree (outputs: --backend's map).
    #[arg(long)]
    pub compare: bool,
    /// The GPU adapter, by (part of) its name.
    #[arg(long, value_name = "NAME")]
    pub adapter: Option<String>,
    /// Write the heatmap PNG here.
    #[arg(long, value_name = "FILE.png")]
    pub out: Option<PathBuf>,
    /// The PNG's size in pixels.
    #[arg(long, value_name = "WxH", default_value = "960x720")]
    pub size: String,
    /// Write one CSV row per cell here.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
}

/// `N` or `WxH`, both positive.
pub fn parse_grid(text: &str) -> Result<(usize, usize), BatchError> {
    let number = |s: &str| s.trim().parse::<usize>().ok();
    let (w, h) = match text.split_once(['x', 'X']) {
        Some((w, h)) => (number(w), number(h)),
        None => (number(text), number(text)),
    };
    match (w, h) {
        (Some(w), Some(h)) if w > 0 && h > 0 => Ok((w, h)),
        (Some(w), Some(h)) => Err(BatchError::ZeroGrid { width: w, height: h }),
        _ => Err(BatchError::GridSyntax(text.to_string())),
    }
}

fn image_size(text: &str) -> Result<(u32, u32)> {
    let parsed = text
        .split_once(['x', 'X'])
        .and_then(|(w, h)| Some((w.trim().parse::<u32>().ok()?, h.trim().parse::<u32>().ok()?)));
    match parsed {
        Some((w, h)) if (64..=8192).contains(&w) && (64..=8192).contains(&h) => Ok((w, h)),
        _ => anyhow::bail!("--size {text}: expected WxH in pixels, each from 64 to 8192"),
    }
}

/// The CSV of a map: `X_KEY,Y_KEY,switch_time,balanced,diverged_in,peak_tau,min_denominator`
/// (`diverged_in`: `swing`, `balance` or empty; numbers as [`number`] prints them).
pub fn write_csv(w: &mut dyn Write, map: &Map) -> std::io::Result<()> {
    let s = &map.spec;
    writeln!(
        w,
        "{},{},switch_time,balanced,diverged_in,peak_tau,min_denominator",
        s.x.key, s.y.key
    )?;
    for (i, o) in map.cells.iter().enumerate() {
        let (ix, iy) = s.cell_xy(i);
        let t = o.switch_time.map(|t| number(t).to_string()).unwrap_or_default();
        writeln!(
            w,
            "{},{},{t},{},{},{},{}",
            number(s.x.value(ix, s.width)),
            number(s.y.value(iy, s.height)),
            o.balanced,
            o.diverged_in_str(),
            number(o.peak_tau),
            number(o.min_denominator)
        )?;
    }
    Ok(())
}

struct Run {
    map: Map,
    label: String,
    seconds: f64,
}

fn compute(backend: Backend, args: &BasinArgs, scenario: &Scenario, spec: &MapSpec) -> Result<Run> {
    let start = Instant::now();
    let (map, label) = match backend {
        Backend::Cpu => (
            run_cpu(scenario, spec)?,
            format!("CPU f64, {} threads", rayon::current_num_threads()),
        ),
        Backend::Gpu => {
            let gpu = crate::gpu::headless(args.adapter.as_deref())?;
            let name = crate::gpu::describe(&gpu.adapter.get_info());
            (run_gpu(&gpu, scenario, spec)?, format!("GPU f32, {name}"))
        }
    };
    Ok(Run {
        map,
        label,
        seconds: start.elapsed().as_secs_f64(),
    })
}

fn summary(run: &Run, steps_per_run: f64) {
    let c = run.map.counts();
    let cells = run.map.cells.len();
    let rate = cells as f64 * steps_per_run / run.seconds.max(1e-9);
    println!(
        "{} cells on {} in {:.2} s ({rate:.3e} pendubot-steps/s): swung up and balanced {}, caught then lost {}, never {}, diverged {}",
        cells, run.label, run.seconds, c.balanced, c.lost, c.never, c.diverged
    );
}

pub(crate) fn run(args: BasinArgs) -> Result<i32> {
    let mut scenario = args.scenario.load()?;
    let x = Axis::parse(&args.x).context("--x")?;
    let y = Axis::parse(&args.y).context("--y")?;
    let (width, height) = parse_grid(&args.grid)?;
    let duration = match args.duration {
        Some(d) if !(d.is_finite() && d > 0.0) => {
            anyhow::bail!("--duration {d}: must be a positive number of seconds")
        }
        Some(d) => d,
        None => scenario.sim.duration,
    };
    let (png_w, png_h) = image_size(&args.size)?;
    let spec = MapSpec {
        x,
        y,
        width,
        height,
        duration,
    };
    spec.validate()?;
    if args.duration.is_some() {
        scenario
            .set_number("sim.duration", duration)
            .map_err(|m| anyhow::anyhow!("--duration {duration}: {m}"))?;
    }
    // Every cell's scenario must be valid before anything runs (e.g. gains > 0).
    for (ix, iy) in [(0, 0), (width - 1, height - 1), (0, height - 1), (width - 1, 0)] {
        cell_scenario(&scenario, &spec, ix, iy)?;
    }
    let steps_per_run = (duration / scenario.sim.dt).round();
    let main = compute(args.backend, &args, &scenario, &spec)?;
    summary(&main, steps_per_run);
    if args.compare {
        let other_backend = match args.backend {
            Backend::Gpu => Backend::Cpu,
            Backend::Cpu => Backend::Gpu,
        };
        let other = compute(other_backend, &args, &scenario, &spec)?;
        summary(&other, steps_per_run);
        let a = agreement(&main.map, &other.map);
        println!(
            "agreement: {:.2}% ({} of {} cells); {} differ, {} of them next to a boundary between outcomes",
            100.0 * a.fraction(),
            a.same,
            a.cells,
            a.differing.len(),
            a.differing_at_boundary
        );
    }
    if let Some(path) = &args.csv {
        write_atomic(path, |w| Ok(write_csv(w, &main.map)?)).context("--csv")?;
        println!("wrote {}", path.display());
    }
    if let Some(path) = &args.out {
        let backend = match args.backend {
            Backend::Gpu => "GPU f32",
            Backend::Cpu => "CPU f64",
        };
        let (rgba, w, h) = heatmap_rgba(&main.map, &scenario, backend, png_w, png_h);
        crate::export::write_png(path, w, h, &rgba).context("--out")?;
        println!("wrote {}", path.display());
    }
    Ok(0)
}
