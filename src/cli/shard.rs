//! Maps beyond one machine: `basin --shard I/N --part FILE` computes the rows of one
//! shard of a map and writes them with a header that names the map;
//! `pendubot basin-merge PARTS...` checks that the parts are one map's, each shard
//! exactly once, and writes the map's CSV and picture byte for byte as one machine
//! would have.

use std::io::Write as _;
use std::ops::Range;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::cli::basin::{BACKEND_LABELS, MapOutputs, image_size, parse_grid, write_csv, write_csv_rows};
use crate::cli::pictures::Painter;
use crate::cli::{MAX_STEPS, Stdout, check_steps, is_stdout};
use pendubot_batch::{Axis, Map, MapSpec, Outcome};
use pendubot_core::control::Mode;
use pendubot_core::output::{commit, number, stage_png, write_atomic, write_staged};
use pendubot_core::scenario::Scenario;

/// The first line of every part, and the format's version.
const FORMAT: &str = "pendubot basin part 1";

/// Shard `index` of `count`, as `--shard I/N` gives it (I from 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// `I/N` with `0 <= I < N` and `N` at most the map's rows.
    pub fn parse(text: &str, rows: usize) -> Result<Shard> {
        let parsed = text
            .split_once('/')
            .and_then(|(i, n)| Some((i.trim().parse::<usize>().ok()?, n.trim().parse::<usize>().ok()?)));
        match parsed {
            Some((index, count)) if count >= 1 && index < count && count <= rows => Ok(Shard { index, count }),
            Some((_, count)) if count > rows => bail!(
                "--shard {text}: {count} shards of a map of {rows} rows; a shard is whole rows, so give at most {rows}"
            ),
            _ => bail!(
                "--shard {text}: expected I/N with 0 <= I < N, for example --shard 3/64 (the fourth of 64; a Slurm array's $SLURM_ARRAY_TASK_ID/64)"
            ),
        }
    }

    /// The rows of the map this shard computes: an even split, in order.
    pub fn rows(&self, height: usize) -> Range<usize> {
        (self.index * height / self.count)..((self.index + 1) * height / self.count)
    }

    /// The cells (row-major indices) of those rows.
    pub fn cells(&self, spec: &MapSpec) -> Range<usize> {
        let rows = self.rows(spec.height);
        (rows.start * spec.width)..(rows.end * spec.width)
    }
}

/// A part file: the map it belongs to, the shard, and its cells' CSV rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Part {
    pub format: String,
    /// The program's version that computed it.
    pub version: String,
    /// The scenario, every `--set` and `--duration` applied, as a file's text.
    pub scenario: String,
    pub x: String,
    pub y: String,
    pub grid: String,
    pub duration: f64,
    pub backend: String,
    pub shard: usize,
    pub shards: usize,
    /// The CSV rows of the shard's cells, as the map's CSV has them.
    pub cells: String,
}

/// An axis as the part names it, `KEY:MIN:MAX` with the numbers that read back exactly.
fn axis_text(a: &Axis) -> String {
    format!("{}:{}:{}", a.key, number(a.min), number(a.max))
}

/// Writes the part of `shard` of the map (`outcomes` are the shard's cells, in order).
pub fn write_part(
    path: &Path,
    scenario: &Scenario,
    spec: &MapSpec,
    backend: &str,
    shard: Shard,
    outcomes: &[Outcome],
) -> Result<()> {
    let first = shard.cells(spec).start;
    let mut rows = Vec::new();
    write_csv_rows(&mut rows, spec, first, outcomes)?;
    let part = Part {
        format: FORMAT.to_string(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        scenario: scenario.to_toml().context("the scenario as TOML")?,
        x: axis_text(&spec.x),
        y: axis_text(&spec.y),
        grid: format!("{}x{}", spec.width, spec.height),
        duration: spec.duration,
        backend: backend.to_string(),
        shard: shard.index,
        shards: shard.count,
        cells: String::from_utf8(rows).context("the CSV rows")?,
    };
    let text = toml::to_string(&part).context("the part as TOML")?;
    if is_stdout(path) {
        Stdout::print(text).context("--part -")?;
        return Ok(());
    }
    write_atomic(path, |w| Ok(w.write_all(text.as_bytes())?)).with_context(|| format!("--part {}", path.display()))?;
    Ok(())
}

#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The part files of one map, from `basin --shard I/N --part FILE`, in any order.
    #[arg(required = true, value_name = "PART")]
    pub parts: Vec<PathBuf>,
    #[command(flatten)]
    pub output: MapOutputs,
    /// The GPU adapter that draws the picture, by (part of) its name.
    #[arg(long, value_name = "NAME")]
    pub adapter: Option<String>,
}

/// The most bytes a part's text may take beyond its cells' rows: its header, the
/// scenario's text the largest part of it.
const MAX_HEADER_BYTES: u64 = 1 << 20;
/// The most bytes one cell's CSV row may take: seven fields of at most 24 characters.
const MAX_ROW_BYTES: u64 = 7 * 25;

/// Reads a part of at most `max_bytes` (its size checked before it is read).
fn read_part(path: &Path, max_bytes: u64) -> Result<Part> {
    let size = std::fs::metadata(path)
        .with_context(|| format!("cannot read part {}", path.display()))?
        .len();
    if size > max_bytes {
        bail!(
            "{}: {size} bytes, more than the {max_bytes} a part of this map may take (a header and at most {MAX_ROW_BYTES} bytes a cell); make parts with basin --shard I/N --part FILE",
            path.display()
        );
    }
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read part {}", path.display()))?;
    if !text.starts_with("format = ") || !text.contains(FORMAT) {
        bail!(
            "{} is not a basin part (its first line is not format = \"{FORMAT}\"); make parts with basin --shard I/N --part FILE",
            path.display()
        );
    }
    let part: Part = toml::from_str(&text)
        .map_err(|e| anyhow::anyhow!("malformed part {}: {}", path.display(), e.to_string().trim_end()))?;
    if part.format != FORMAT {
        bail!(
            "{}: format {:?}, this program reads {FORMAT:?}",
            path.display(),
            part.format
        );
    }
    Ok(part)
}

/// What names a map: every header field but the shard and the cells.
fn same_map(a: &Part, b: &Part) -> Option<&'static str> {
    // The axes, grid and duration first: they are in the scenario's text too, and
    // naming them says more.
    if a.version != b.version {
        Some("the program's version")
    } else if a.x != b.x {
        Some("the x axis")
    } else if a.y != b.y {
        Some("the y axis")
    } else if a.grid != b.grid {
        Some("the grid")
    } else if a.duration.to_bits() != b.duration.to_bits() {
        Some("the duration")
    } else if a.backend != b.backend {
        Some("the backend")
    } else if a.shards != b.shards {
        Some("the number of shards")
    } else if a.scenario != b.scenario {
        Some("the scenario")
    } else {
        None
    }
}

/// A cell's row of a part that does not read back into its outcome.
#[derive(Debug, Clone, PartialEq, Error)]
enum RowError {
    #[error("expected 7 fields, got {0}")]
    Fields(usize),
    /// The row's place is not the cell's on the map's grid.
    #[error("cell ({ix}, {iy}) should be at ({want_x}, {want_y}), the row says ({x}, {y})")]
    Place {
        ix: usize,
        iy: usize,
        want_x: String,
        want_y: String,
        x: String,
        y: String,
    },
    #[error("{name} '{text}' is not a number")]
    NotANumber { name: &'static str, text: String },
    #[error("{name} '{text}' is not written as the map's CSV writes it ({written})")]
    NotAsWritten {
        name: &'static str,
        text: String,
        written: String,
    },
    #[error("{name} = {text}: must be {range}")]
    OutOfRange {
        name: &'static str,
        text: String,
        range: &'static str,
    },
    #[error("balanced is '{0}', not true or false")]
    Balanced(String),
    #[error("diverged_in is '{0}', not swing, balance or empty")]
    DivergedIn(String),
}

/// One CSV row of a cell back into its outcome, checking its place on the grid.
fn parse_row(line: &str, spec: &MapSpec, i: usize) -> Result<Outcome, RowError> {
    let fields: Vec<&str> = line.split(',').collect();
    let [x, y, switch, balanced, diverged, peak, denominator] = fields[..] else {
        return Err(RowError::Fields(fields.len()));
    };
    let (ix, iy) = spec.cell_xy(i);
    let want_x = number(spec.x.value(ix, spec.width)).to_string();
    let want_y = number(spec.y.value(iy, spec.height)).to_string();
    if (x, y) != (want_x.as_str(), want_y.as_str()) {
        return Err(RowError::Place {
            ix,
            iy,
            want_x,
            want_y,
            x: x.to_string(),
            y: y.to_string(),
        });
    }
    // Each number as the map's CSV prints it (so that the merged CSV is the same
    // text), and in its range.
    let float = |name: &'static str, s: &str, range: &'static str, ok: &dyn Fn(f64) -> bool| {
        let v: f64 = s.parse().map_err(|_| RowError::NotANumber {
            name,
            text: s.to_string(),
        })?;
        if number(v).to_string() != s {
            return Err(RowError::NotAsWritten {
                name,
                text: s.to_string(),
                written: number(v).to_string(),
            });
        }
        if !ok(v) {
            return Err(RowError::OutOfRange {
                name,
                text: s.to_string(),
                range,
            });
        }
        Ok(v)
    };
    let duration = spec.duration;
    Ok(Outcome {
        switch_time: if switch.is_empty() {
            None
        } else {
            Some(float(
                "switch_time",
                switch,
                "a time from 0 to the map's duration",
                &|v| (0.0..=duration).contains(&v),
            )?)
        },
        balanced: match balanced {
            "true" => true,
            "false" => false,
            other => return Err(RowError::Balanced(other.to_string())),
        },
        diverged_in: match diverged {
            "" => None,
            "swing" => Some(Mode::Swing),
            "balance" => Some(Mode::Balance),
            other => return Err(RowError::DivergedIn(other.to_string())),
        },
        peak_tau: float("peak_tau", peak, "0 or more", &|v| v >= 0.0)?,
        min_denominator: float("min_denominator", denominator, "a number", &|v| !v.is_nan())?,
    })
}

/// The map a part names, its header checked as strictly as `basin` checks the same
/// values on its command line (the grid, the axes, the duration, the backend, the
/// shard, the scenario), before anything is allocated for it.
fn map_of(path: &Path, part: &Part) -> Result<(Scenario, MapSpec)> {
    let at = |what: &str| format!("{}: {what}", path.display());
    let scenario = Scenario::from_toml(&part.scenario, &format!("the scenario of {}", path.display()))?;
    let (width, height) = parse_grid(&part.grid).with_context(|| at("grid"))?;
    if part.grid != format!("{width}x{height}") {
        bail!(
            "{}",
            at(&format!("grid = {:?}: a part names its grid as WxH", part.grid))
        );
    }
    let spec = MapSpec {
        x: Axis::parse(&part.x).with_context(|| at("x"))?,
        y: Axis::parse(&part.y).with_context(|| at("y"))?,
        width,
        height,
        duration: part.duration,
    };
    spec.validate().with_context(|| at("the map"))?;
    for (name, axis, text) in [("x", &spec.x, &part.x), ("y", &spec.y, &part.y)] {
        if axis_text(axis) != *text {
            bail!(
                "{}",
                at(&format!(
                    "{name} = {text:?}: not as basin writes it ({})",
                    axis_text(axis)
                ))
            );
        }
    }
    if part.duration.to_bits() != scenario.sim.duration.to_bits() {
        bail!(
            "{}",
            at(&format!(
                "duration = {}: its scenario's sim.duration is {}; a part's are the same",
                number(part.duration),
                number(scenario.sim.duration)
            ))
        );
    }
    let per_run = check_steps("duration", spec.duration, scenario.sim.dt).with_context(|| at("the map"))?;
    let total = spec.cells() as f64 * per_run as f64;
    if total > MAX_STEPS {
        bail!(
            "{}",
            at(&format!(
                "{} cells of {per_run} steps is {total:.3e} steps, more than the {MAX_STEPS:.3e} (2^40) a map may take",
                spec.cells()
            ))
        );
    }
    let backends = BACKEND_LABELS;
    if !backends.contains(&part.backend.as_str()) {
        bail!(
            "{}",
            at(&format!(
                "backend = {:?}: a part's backend is one of {}",
                part.backend,
                backends.map(|b| format!("{b:?}")).join(", ")
            ))
        );
    }
    if part.shards == 0 || part.shards > height {
        bail!(
            "{}",
            at(&format!(
                "shards = {}: a map of {height} rows has 1 to {height} shards (a shard is whole rows)",
                part.shards
            ))
        );
    }
    Ok((scenario, spec))
}

/// The missing shards, the first few named.
fn missing_text(missing: &[usize], count: usize) -> String {
    const NAMED: usize = 16;
    debug_assert!(missing.len() <= NAMED);
    let mut text = missing
        .iter()
        .take(NAMED)
        .map(usize::to_string)
        .collect::<Vec<_>>()
        .join(", ");
    if count > NAMED {
        text += &format!(" and {} more", count - NAMED);
    }
    text
}

pub(crate) fn run_merge(args: MergeArgs) -> Result<i32> {
    let (png_w, png_h) = image_size(&args.output.size)?;
    let inputs: Vec<(&str, &Path)> = args.parts.iter().map(|p| ("a part", p.as_path())).collect();
    args.output.check(&inputs)?;
    let reports = args.output.reports();
    // The first part names the map; every other must be of its size, checked before
    // it is read.
    let first_path = args.parts[0].as_path();
    let largest = MAX_HEADER_BYTES + pendubot_batch::MAX_CELLS as u64 * MAX_ROW_BYTES;
    let first = read_part(first_path, largest)?;
    let (scenario, spec) = map_of(first_path, &first)?;
    let (shards, backend) = (first.shards, first.backend.clone());
    // Which shard a part is, is known once it is read: the largest shard's bound.
    let part_bytes = MAX_HEADER_BYTES + (spec.height.div_ceil(shards) * spec.width) as u64 * MAX_ROW_BYTES;
    let mut parts: Vec<(&Path, Part)> = Vec::with_capacity(args.parts.len().min(shards));
    let mut by_shard: std::collections::BTreeMap<usize, &Path> = std::collections::BTreeMap::new();
    let mut next = Some(first);
    for path in &args.parts {
        let part = match next.take() {
            Some(first) => first,
            None => read_part(path, part_bytes)?,
        };
        if let Some(what) = parts.first().and_then(|(_, first)| same_map(first, &part)) {
            bail!(
                "{} belongs to another map than {}: {what} differs",
                path.display(),
                first_path.display()
            );
        }
        if part.shard >= part.shards {
            bail!(
                "{}: shard {} of {} does not exist",
                path.display(),
                part.shard,
                part.shards
            );
        }
        if let Some(other) = by_shard.insert(part.shard, path) {
            bail!(
                "shard {} of {} is given twice: {} and {}",
                part.shard,
                part.shards,
                other.display(),
                path.display()
            );
        }
        parts.push((path, part));
    }
    let missing_count = shards - by_shard.len();
    if missing_count > 0 {
        let missing: Vec<usize> = (0..shards).filter(|i| !by_shard.contains_key(i)).take(16).collect();
        bail!(
            "the map has {shards} shards and these are missing: {} (each is basin --shard I/{shards} --part FILE)",
            missing_text(&missing, missing_count),
        );
    }
    parts.sort_by_key(|(_, p)| p.shard);
    let mut cells = Vec::with_capacity(spec.cells());
    for (path, part) in &parts {
        let shard = Shard {
            index: part.shard,
            count: part.shards,
        };
        let range = shard.cells(&spec);
        let rows = part.cells.lines().count();
        if rows != range.len() {
            bail!(
                "{}: shard {} of {} holds {} cells, its rows need {}",
                path.display(),
                part.shard,
                part.shards,
                rows,
                range.len()
            );
        }
        for (line, i) in part.cells.lines().zip(range) {
            cells.push(parse_row(line, &spec, i).with_context(|| path.display().to_string())?);
        }
    }
    let map = Map { spec, cells };
    let c = map.counts();
    reports.print(format_args!(
        "{} cells from {} parts ({}): swung up and balanced {}, caught then lost {}, never {}, diverged {}\n",
        map.cells.len(),
        parts.len(),
        backend,
        c.balanced,
        c.lost,
        c.never,
        c.diverged
    ))?;
    // Every output is made in full before any is put in place: a failure or a Ctrl+C
    // while the picture is drawn leaves the CSV as it was too.
    let mut staged = Vec::new();
    if let Some(path) = &args.output.csv {
        if is_stdout(path) {
            let mut out = Stdout::new();
            write_csv(&mut out, &map).context("--csv -: cannot write to standard output")?;
            out.finish()?;
        } else {
            staged.push(
                write_staged(path, |w| Ok(write_csv(w, &map)?)).with_context(|| format!("--csv {}", path.display()))?,
            );
        }
    }
    if let Some(path) = &args.output.out {
        let mut frames = Painter::new(args.adapter.as_deref(), "map")?;
        let rgba = frames.map(&map, &scenario, &backend, [png_w, png_h]).context("--out")?;
        staged.push(stage_png(path, png_w, png_h, &rgba).context("--out")?);
    }
    commit(staged)?;
    for path in [&args.output.csv, &args.output.out].into_iter().flatten() {
        if !is_stdout(path) {
            reports.print(format_args!("wrote {}\n", path.display()))?;
        }
    }
    Ok(0)
}
