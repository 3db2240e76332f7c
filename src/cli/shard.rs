//! Maps beyond one machine: `basin --shard I/N --part FILE` computes the rows of one
//! shard of a map and writes them with a header that names the map;
//! `pendubot basin-merge PARTS...` checks that the parts are one map's, each shard
//! exactly once, and writes the map's CSV and picture byte for byte as one machine
//! would have.

use std::fmt::Write as _;
use std::io::Write as _;
use std::ops::Range;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::cli::Stdout;
use crate::cli::basin::{MapOutputs, image_size, parse_grid, write_csv, write_csv_rows};
use crate::cli::pictures::Painter;
use pendubot_batch::{Axis, Map, MapSpec, Outcome};
use pendubot_core::control::Mode;
use pendubot_core::output::{number, write_atomic};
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

fn read_part(path: &Path) -> Result<Part> {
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
    #[error("'{0}' is not a number")]
    NotANumber(String),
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
    let float = |s: &str| s.parse::<f64>().map_err(|_| RowError::NotANumber(s.to_string()));
    Ok(Outcome {
        switch_time: if switch.is_empty() { None } else { Some(float(switch)?) },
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
        peak_tau: float(peak)?,
        min_denominator: float(denominator)?,
    })
}

pub(crate) fn run_merge(args: MergeArgs) -> Result<i32> {
    let (png_w, png_h) = image_size(&args.output.size)?;
    let inputs: Vec<(&str, &Path)> = args.parts.iter().map(|p| ("a part", p.as_path())).collect();
    args.output.check(&inputs)?;
    let parts = args
        .parts
        .iter()
        .map(|p| read_part(p).map(|part| (p, part)))
        .collect::<Result<Vec<_>>>()?;
    let (first_path, first) = &parts[0];
    let mut by_shard: Vec<Option<&Path>> = vec![None; first.shards];
    for (path, part) in &parts {
        if let Some(what) = same_map(first, part) {
            bail!(
                "{} belongs to another map than {}: {what} differs",
                path.display(),
                first_path.display()
            );
        }
        let slot = by_shard.get_mut(part.shard).with_context(|| {
            format!(
                "{}: shard {} of {} does not exist",
                path.display(),
                part.shard,
                part.shards
            )
        })?;
        if let Some(other) = slot {
            bail!(
                "shard {} of {} is given twice: {} and {}",
                part.shard,
                part.shards,
                other.display(),
                path.display()
            );
        }
        *slot = Some(path.as_path());
    }
    let missing: Vec<String> = (0..first.shards)
        .filter(|i| by_shard[*i].is_none())
        .map(|i| i.to_string())
        .collect();
    if !missing.is_empty() {
        bail!(
            "the map has {} shards and these are missing: {} (each is basin --shard I/{} --part FILE)",
            first.shards,
            missing.join(", "),
            first.shards
        );
    }
    let scenario = Scenario::from_toml(&first.scenario, &format!("the scenario of {}", first_path.display()))?;
    let (width, height) = parse_grid(&first.grid)?;
    let spec = MapSpec {
        x: Axis::parse(&first.x)?,
        y: Axis::parse(&first.y)?,
        width,
        height,
        duration: first.duration,
    };
    spec.validate()?;
    let mut ordered: Vec<&(&PathBuf, Part)> = parts.iter().collect();
    ordered.sort_by_key(|(_, p)| p.shard);
    let mut cells = Vec::with_capacity(spec.cells());
    for (path, part) in ordered {
        let shard = Shard {
            index: part.shard,
            count: part.shards,
        };
        let range = shard.cells(&spec);
        let lines: Vec<&str> = part.cells.lines().collect();
        if lines.len() != range.len() {
            bail!(
                "{}: shard {} of {} holds {} cells, its rows need {}",
                path.display(),
                part.shard,
                part.shards,
                lines.len(),
                range.len()
            );
        }
        for (line, i) in lines.iter().zip(range) {
            cells.push(parse_row(line, &spec, i).with_context(|| path.display().to_string())?);
        }
    }
    let map = Map { spec, cells };
    let c = map.counts();
    let mut line = String::new();
    let _ = writeln!(
        line,
        "{} cells from {} parts ({}): swung up and balanced {}, caught then lost {}, never {}, diverged {}",
        map.cells.len(),
        parts.len(),
        first.backend,
        c.balanced,
        c.lost,
        c.never,
        c.diverged
    );
    Stdout::print(line)?;
    if let Some(path) = &args.output.csv {
        write_atomic(path, |w| Ok(write_csv(w, &map)?)).with_context(|| format!("--csv {}", path.display()))?;
        Stdout::print(format_args!("wrote {}\n", path.display()))?;
    }
    if let Some(path) = &args.output.out {
        let mut frames = Painter::new(args.adapter.as_deref(), "map")?;
        let rgba = frames
            .map(&map, &scenario, &first.backend, [png_w, png_h])
            .context("--out")?;
        pendubot_core::output::write_png(path, png_w, png_h, &rgba).context("--out")?;
        Stdout::print(format_args!("wrote {}\n", path.display()))?;
    }
    Ok(0)
}
