//! `pendubot basin`: a start map or a gain map, as a PNG heatmap and a CSV.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};

use super::pictures::Painter;
use crate::cli::shard::{Shard, write_part};
use crate::cli::{
    LARGE_STEPS, MAX_STEPS, Reports, ScenarioArgs, Stdout, StdoutError, check_distinct, check_output, check_steps,
    is_stdout, stdout_output,
};
use pendubot_batch::{
    Axis, BatchError, CellSetups, Counts, CpuLanes, Map, MapSpec, Outcome, OutcomeClass, Precision, Sink,
    agreement_of_classes, run_cpu_cells_with,
};
#[cfg(feature = "gpu")]
use pendubot_batch::{GpuBatchOptions, run_gpu_cells_told};
use pendubot_core::cancel::Stop;
use pendubot_core::output::{commit, number, write_staged};
use pendubot_core::scenario::{Key, Scenario};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Backend {
    /// wgpu compute, f32 (a software adapter first, as for every headless command).
    Gpu,
    /// The core simulator, f64, on all cores.
    Cpu,
}

impl Backend {
    /// A map's backend unless one is asked for: the GPU where this binary has it.
    pub const DEFAULT: Backend = if cfg!(feature = "gpu") {
        Backend::Gpu
    } else {
        Backend::Cpu
    };

    /// `--backend gpu` in a binary built without the GPU batch.
    #[cfg(not(feature = "gpu"))]
    pub(crate) fn not_built() -> anyhow::Error {
        anyhow::anyhow!(
            "--backend gpu: this pendubot was built without the GPU batch (the feature `gpu`); use --backend cpu, or build it with the default features"
        )
    }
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
    #[arg(long, value_enum, default_value_t = Backend::DEFAULT)]
    pub backend: Backend,
    /// The CPU batch's vector lanes (default: the widest this CPU has). Every kind gives
    /// the same outcomes, bit for bit; scalar is there to compare and to time.
    #[arg(long, value_enum, value_name = "KIND")]
    pub lanes: Option<CpuLanes>,
    /// Run both backends and print how far their outcomes agree (outputs: --backend's map).
    #[arg(long)]
    pub compare: bool,
    /// The GPU adapter, by (part of) its name.
    #[arg(long, value_name = "NAME")]
    pub adapter: Option<String>,
    /// The GPU batch's float type (default f32): f64 where the adapter has double
    /// precision in shaders (SHADER_F64). The CPU batch is always f64.
    #[arg(long, value_enum, value_name = "TYPE")]
    pub precision: Option<Precision>,
    #[command(flatten)]
    pub output: MapOutputs,
    /// Compute only shard I of N (whole rows, an even split) and write it to --part;
    /// `pendubot basin-merge` puts the parts together.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// The part file a --shard writes.
    #[arg(long, value_name = "FILE")]
    pub part: Option<PathBuf>,
}

impl BasinArgs {
    /// The GPU batch's float type: `--precision`, f32 unless given.
    fn gpu_precision(&self) -> Precision {
        self.precision.unwrap_or_default()
    }
}

/// `N` or `WxH`, both positive.
pub(crate) fn parse_grid(text: &str) -> Result<(usize, usize), BatchError> {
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

pub(crate) fn image_size(text: &str) -> Result<(u32, u32)> {
    let parsed = text
        .split_once(['x', 'X'])
        .and_then(|(w, h)| Some((w.trim().parse::<u32>().ok()?, h.trim().parse::<u32>().ok()?)));
    match parsed {
        Some((w, h)) if (64..=8192).contains(&w) && (64..=8192).contains(&h) => Ok((w, h)),
        _ => anyhow::bail!("--size {text}: expected WxH in pixels, each from 64 to 8192"),
    }
}

/// The CSV's header: `X_KEY,Y_KEY,switch_time,balanced,diverged_in,peak_tau,min_denominator`
/// (`diverged_in`: `swing`, `balance` or empty; numbers as [`number`] prints them).
pub fn write_csv_header(w: &mut dyn Write, spec: &MapSpec) -> std::io::Result<()> {
    writeln!(
        w,
        "{},{},switch_time,balanced,diverged_in,peak_tau,min_denominator",
        spec.x.key, spec.y.key
    )
}

/// The CSV rows of the cells from index `first` on, one per cell.
pub fn write_csv_rows(w: &mut dyn Write, spec: &MapSpec, first: usize, outcomes: &[Outcome]) -> std::io::Result<()> {
    for (i, o) in outcomes.iter().enumerate() {
        let (ix, iy) = spec.cell_xy(first + i);
        let t = o.switch_time.map(|t| number(t).to_string()).unwrap_or_default();
        writeln!(
            w,
            "{},{},{t},{},{},{},{}",
            number(spec.x.value(ix, spec.width)),
            number(spec.y.value(iy, spec.height)),
            o.balanced,
            o.diverged_in_str(),
            number(o.peak_tau),
            number(o.min_denominator)
        )?;
    }
    Ok(())
}

/// The CSV of a whole map.
pub fn write_csv(w: &mut dyn Write, map: &Map) -> std::io::Result<()> {
    write_csv_header(w, &map.spec)?;
    write_csv_rows(w, &map.spec, 0, &map.cells)
}

/// The PNG's (and a part's) label of a backend: the GPU batch in `precision`, or the
/// CPU batch, always f64.
pub(crate) const fn backend_label(backend: Backend, precision: Precision) -> &'static str {
    match (backend, precision) {
        (Backend::Gpu, Precision::F32) => "GPU f32",
        (Backend::Gpu, Precision::F64) => "GPU f64",
        (Backend::Cpu, _) => "CPU f64",
    }
}

/// Every backend's label.
pub(crate) const BACKEND_LABELS: [&str; 3] = [
    backend_label(Backend::Gpu, Precision::F32),
    backend_label(Backend::Gpu, Precision::F64),
    backend_label(Backend::Cpu, Precision::F64),
];

/// `--precision` is the GPU batch's: refused where no GPU batch runs. `compare`: the
/// command's `--compare`, if it has one.
pub(crate) fn check_precision(
    precision: Option<Precision>,
    backend: Backend,
    compare: Option<bool>,
) -> Result<Precision> {
    match precision {
        Some(p) if backend == Backend::Cpu && compare != Some(true) => anyhow::bail!(
            "--precision {}: it chooses the GPU batch's float type; use it with --backend gpu{} (the CPU batch is always f64)",
            p.name(),
            if compare.is_some() { " or --compare" } else { "" }
        ),
        p => Ok(p.unwrap_or_default()),
    }
}

/// `basin --shard I/N --part FILE`: only the shard's rows, into the part.
fn run_shard(
    args: &BasinArgs,
    scenario: &Scenario,
    spec: &MapSpec,
    shard: &str,
    part: &std::path::Path,
) -> Result<i32> {
    if args.output.out.is_some() || args.output.csv.is_some() || args.compare {
        anyhow::bail!(
            "--shard writes only its --part; drop --out, --csv and --compare here and give them to pendubot basin-merge"
        );
    }
    let shard = Shard::parse(shard, spec.height)?;
    check_output("--part", part)?;
    let reports = Reports {
        to_stderr: is_stdout(part),
    };
    check_distinct(
        ("--part", part),
        ("--scenario", std::path::Path::new(&args.scenario.scenario)),
    )?;
    let cells = shard.cells(spec);
    check_basin_steps(cells.len(), spec.duration, scenario.sim.dt)?;
    let mut outcomes: Vec<Outcome> = Vec::with_capacity(cells.len());
    let run = compute(args.backend, args, scenario, spec, cells, &mut |_, batch| {
        outcomes.extend_from_slice(batch);
        Ok(())
    })?;
    summary(
        reports,
        &run,
        Counts::of(outcomes.iter().map(Outcome::class)),
        (spec.duration / scenario.sim.dt).round(),
    )?;
    let precision = args.gpu_precision();
    write_part(
        part,
        scenario,
        spec,
        backend_label(args.backend, precision),
        shard,
        &outcomes,
    )?;
    reports.print(format_args!(
        "wrote {} (shard {} of {}: rows {}..{})\n",
        if reports.to_stderr {
            "standard output".to_string()
        } else {
            part.display().to_string()
        },
        shard.index,
        shard.count,
        shard.rows(spec.height).start,
        shard.rows(spec.height).end
    ))?;
    Ok(0)
}

/// Which backend ran, and how long it took.
struct Run {
    label: String,
    seconds: f64,
}

/// Runs the map on `backend`, handing each batch of outcomes to `sink` as it finishes.
/// Between batches it moves the progress bar on (drawn when stderr is a terminal and
/// the map is long) and stops when a signal asks.
fn compute(
    backend: Backend,
    args: &BasinArgs,
    scenario: &Scenario,
    spec: &MapSpec,
    cells: std::ops::Range<usize>,
    sink: Sink,
) -> Result<Run> {
    let start = Instant::now();
    let bar = cell_progress(cells.len(), spec.duration / scenario.sim.dt);
    // Both backends tell of their cells' progress as they go (the CPU's by group,
    // the GPU's by dispatch), long before a batch reaches the sink.
    let sink: Sink = &mut |first, outcomes| {
        sink(first, outcomes)?;
        Stop::process().check().map_err(BatchError::Interrupted)
    };
    let label = match backend {
        Backend::Cpu => {
            let lanes = args.lanes.unwrap_or_else(CpuLanes::best);
            run_cpu_cells_with(
                lanes,
                scenario,
                spec,
                cells,
                sink,
                &|n| bar.inc(n as u64),
                Stop::process(),
            )?;
            let kind = match lanes {
                CpuLanes::Scalar => "the scalar step".to_string(),
                _ => format!("{} lanes", lanes.as_str()),
            };
            format!(
                "{} ({kind}), {} threads",
                backend_label(Backend::Cpu, Precision::F64),
                rayon::current_num_threads()
            )
        }
        #[cfg(feature = "gpu")]
        Backend::Gpu => {
            let gpu = pendubot_gpu::headless(args.adapter.as_deref())?;
            let name = pendubot_gpu::describe(&gpu.adapter.get_info());
            let options = GpuBatchOptions {
                precision: args.gpu_precision(),
                ..GpuBatchOptions::default()
            };
            let done = &mut |n: usize| bar.inc(n as u64);
            run_gpu_cells_told(&gpu, scenario, spec, options, cells, sink, done, Stop::process())?;
            format!("{}, {name}", backend_label(Backend::Gpu, options.precision))
        }
        #[cfg(not(feature = "gpu"))]
        Backend::Gpu => return Err(Backend::not_built()),
    };
    bar.finish_and_clear();
    Ok(Run {
        label,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// A bar of cells done, their rate and the time left, for a map of more than
/// [`LARGE_STEPS`] pendubot-steps (hidden otherwise; indicatif draws it only on a terminal).
fn cell_progress(cells: usize, steps_per_cell: f64) -> indicatif::ProgressBar {
    if cells as f64 * steps_per_cell < LARGE_STEPS {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(cells as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} cells, {per_sec}, eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

fn summary(reports: Reports, run: &Run, c: Counts, steps_per_run: f64) -> Result<(), StdoutError> {
    let cells = c.balanced + c.lost + c.never + c.diverged;
    let rate = cells as f64 * steps_per_run / run.seconds.max(1e-9);
    reports.print(format_args!(
        "{} cells on {} in {:.2} s ({rate:.3e} pendubot-steps/s): swung up and balanced {}, caught then lost {}, never {}, diverged {}\n",
        cells, run.label, run.seconds, c.balanced, c.lost, c.never, c.diverged
    ))
}

/// The outputs can be written, are two different files, and the picture is a PNG.
fn check_basin_outputs(args: &BasinArgs) -> Result<()> {
    let scenario = std::path::Path::new(&args.scenario.scenario);
    args.output.check(&[("--scenario", scenario)])
}

/// A map's picture and CSV, as `basin` and `basin-merge` write them.
#[derive(Debug, Args)]
pub struct MapOutputs {
    /// Write the heatmap PNG here.
    #[arg(long, value_name = "FILE.png")]
    pub out: Option<PathBuf>,
    /// The PNG's size in pixels.
    #[arg(long, value_name = "WxH", default_value = "960x720")]
    pub size: String,
    /// Write one CSV row per cell here, or to standard output with -.
    #[arg(long, value_name = "FILE|-")]
    pub csv: Option<PathBuf>,
}

impl MapOutputs {
    /// Where the reports go: standard error while the CSV holds standard output.
    pub(crate) fn reports(&self) -> Reports {
        Reports {
            to_stderr: self.csv.as_deref().is_some_and(is_stdout),
        }
    }

    /// Writable, a PNG, two different files, and none of them one of the `inputs`
    /// (flag, path).
    pub(crate) fn check(&self, inputs: &[(&str, &std::path::Path)]) -> Result<()> {
        let (out, csv) = (self.out.as_deref(), self.csv.as_deref());
        stdout_output(&[("--out", out), ("--csv", csv)])?;
        if let Some(out) = out {
            if !out.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")) {
                anyhow::bail!("--out {}: give a file name ending in .png", out.display());
            }
            check_output("--out", out)?;
        }
        if let Some(csv) = csv {
            check_output("--csv", csv)?;
        }
        if let (Some(out), Some(csv)) = (out, csv) {
            check_distinct(("--csv", csv), ("--out", out))?;
        }
        for (flag, path) in [("--out", out), ("--csv", csv)] {
            if let Some(path) = path {
                for &input in inputs {
                    check_distinct((flag, path), input)?;
                }
            }
        }
        Ok(())
    }
}

/// A map's work, refused beyond [`MAX_STEPS`] steps in all and stated when large.
fn check_basin_steps(cells: usize, duration: f64, dt: f64) -> Result<()> {
    let per_run = check_steps("--duration", duration, dt)?;
    let total = cells as f64 * per_run as f64;
    if total > MAX_STEPS {
        anyhow::bail!(
            "{cells} cells of {per_run} steps is {total:.3e} steps, more than the {MAX_STEPS:.3e} (2^40) a map may take; use a smaller --grid or a shorter --duration"
        );
    }
    if total > LARGE_STEPS * 100.0 {
        super::say(format_args!(
            "basin: {cells} cells of {per_run} steps ({total:.1e} steps)\n"
        ));
    }
    Ok(())
}

/// `--lanes` asks for the CPU batch, in lanes this CPU has.
fn check_lanes(args: &BasinArgs) -> Result<()> {
    let Some(lanes) = args.lanes else {
        return Ok(());
    };
    if args.backend == Backend::Gpu && !args.compare {
        anyhow::bail!("--lanes chooses how the CPU batch runs: use it with --backend cpu (or --compare)");
    }
    if !lanes.is_available() {
        let name = lanes
            .to_possible_value()
            .map(|v| v.get_name().to_string())
            .unwrap_or_default();
        let best = CpuLanes::best();
        anyhow::bail!(
            "--lanes {name}: this CPU has no {} (the widest it has: {}); leave --lanes out for that",
            lanes.as_str(),
            best.as_str()
        );
    }
    Ok(())
}

pub(crate) fn run(args: BasinArgs) -> Result<i32> {
    check_lanes(&args)?;
    let precision = check_precision(args.precision, args.backend, Some(args.compare))?;
    let mut scenario = args.scenario.load_unvalidated()?;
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
    let (png_w, png_h) = image_size(&args.output.size)?;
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
            .set_number(Key::SimDuration, duration)
            .map_err(|e| anyhow::anyhow!("--duration {}: {e}", super::figure(duration)))?;
    }
    // The scenario and the corner cells are valid (the swept keys' ranges were checked
    // by the spec) before anything runs or any output is opened.
    CellSetups::new(&scenario, &spec)?;
    match (&args.shard, &args.part) {
        (Some(shard), Some(part)) => return run_shard(&args, &scenario, &spec, shard, part),
        (Some(_), None) => anyhow::bail!("--shard computes a part of the map: give --part FILE for it"),
        (None, Some(_)) => anyhow::bail!("--part is where a --shard I/N writes its cells: give --shard too"),
        (None, None) => {}
    }
    check_basin_outputs(&args)?;
    check_basin_steps(width * height, duration, scenario.sim.dt)?;
    // The picture's adapter before the runs, so that a missing one costs no time.
    let mut frames = match &args.output.out {
        Some(_) => Some(Painter::new(args.adapter.as_deref(), "map")?),
        None => None,
    };
    let steps_per_run = (duration / scenario.sim.dt).round();
    let reports = args.output.reports();
    // The outputs written in full, put in place together at the end: a failure or a
    // Ctrl+C before then (while --compare runs, while the picture is drawn) leaves
    // every one as it was.
    let mut staged = Vec::new();
    // The outcomes the picture and --compare need; the CSV rows are written as each
    // batch of cells finishes.
    let mut cells: Vec<Outcome> = Vec::with_capacity(spec.cells());
    let main = match &args.output.csv {
        Some(path) if is_stdout(path) => {
            let mut out = Stdout::new();
            let csv_error = |e: std::io::Error| BatchError::Output {
                context: "--csv -: cannot write to standard output".to_string(),
                error: e,
            };
            write_csv_header(&mut out, &spec).map_err(csv_error)?;
            let main = compute(
                args.backend,
                &args,
                &scenario,
                &spec,
                0..spec.cells(),
                &mut |first, outcomes| {
                    write_csv_rows(&mut out, &spec, first, outcomes).map_err(csv_error)?;
                    cells.extend_from_slice(outcomes);
                    Ok(())
                },
            )?;
            out.finish()?;
            main
        }
        Some(path) => {
            let mut main = None;
            staged.push(write_staged(path, |w| {
                let csv_error = |e: std::io::Error| BatchError::Output {
                    context: format!("--csv {}", path.display()),
                    error: e,
                };
                write_csv_header(w, &spec).map_err(csv_error)?;
                main = Some(compute(
                    args.backend,
                    &args,
                    &scenario,
                    &spec,
                    0..spec.cells(),
                    &mut |first, outcomes| {
                        write_csv_rows(w, &spec, first, outcomes).map_err(csv_error)?;
                        cells.extend_from_slice(outcomes);
                        Ok(())
                    },
                )?);
                Ok(())
            })?);
            main.context("the map did not run")?
        }
        None => compute(
            args.backend,
            &args,
            &scenario,
            &spec,
            0..spec.cells(),
            &mut |_, outcomes| {
                cells.extend_from_slice(outcomes);
                Ok(())
            },
        )?,
    };
    let map = Map { spec, cells };
    summary(reports, &main, map.counts(), steps_per_run)?;
    if args.compare {
        let other_backend = match args.backend {
            Backend::Gpu => Backend::Cpu,
            Backend::Cpu => Backend::Gpu,
        };
        // Only the classes of the other map: a second map of outcomes would double
        // the memory of the largest grids.
        let mut other: Vec<OutcomeClass> = Vec::with_capacity(map.cells.len());
        let run = compute(
            other_backend,
            &args,
            &scenario,
            &map.spec,
            0..map.spec.cells(),
            &mut |_, outcomes| {
                other.extend(outcomes.iter().map(Outcome::class));
                Ok(())
            },
        )?;
        summary(reports, &run, Counts::of(other.iter().copied()), steps_per_run)?;
        let mine: Vec<OutcomeClass> = map.cells.iter().map(Outcome::class).collect();
        let a = agreement_of_classes(&map.spec, &mine, &other);
        reports.print(format_args!(
            "agreement: {:.2}% ({} of {} cells); {} differ, {} of them next to a boundary between outcomes\n",
            100.0 * a.fraction(),
            a.same,
            a.cells,
            a.differing.len(),
            a.differing_at_boundary
        ))?;
    }
    if let (Some(path), Some(frames)) = (&args.output.out, &mut frames) {
        let rgba = frames
            .map(&map, &scenario, backend_label(args.backend, precision), [png_w, png_h])
            .context("--out")?;
        staged.push(pendubot_core::output::stage_png(path, png_w, png_h, &rgba).context("--out")?);
    }
    commit(staged)?;
    for path in [&args.output.csv, &args.output.out].into_iter().flatten() {
        if !is_stdout(path) {
            reports.print(format_args!("wrote {}\n", path.display()))?;
        }
    }
    Ok(0)
}
