//! Many pendubots at once: basin and gain maps. One model, a grid of runs that differ in
//! two numeric scenario keys (a start map sweeps `initial.*`, a gain map `gains.*`),
//! run to a fixed time on the CPU in f64 across all cores ([`run_cpu`], the reference:
//! exactly the core's [`Simulation`](crate::sim::Simulation)) or in a wgpu compute
//! shader in f32 ([`run_gpu`], `shaders/batch.wgsl`).

mod cpu;
mod gpu;
pub mod heatmap;

pub use cpu::{outcome_of, run_cpu, simulate_cell};
pub use gpu::{GpuBatchOptions, run_gpu, run_gpu_with};
pub use heatmap::heatmap_rgba;

use thiserror::Error;

use crate::control::Mode;
use crate::gpu::GpuError;
use crate::scenario::{Scenario, ScenarioError, Setup};

/// The most cells a map may have (4096 x 4096): beyond that the outcomes alone fill
/// gigabytes. Grids below it that exceed a device's limits are split into batches.
pub const MAX_CELLS: usize = 1 << 24;

/// "Balanced at the end": in balance mode with every wrapped error component from the
/// top below this.
pub const BALANCE_TOLERANCE: f64 = 0.05;

#[derive(Debug, Error)]
pub enum BatchError {
    #[error("unknown key '{key}'; the numeric keys are: {}", known.join(", "))]
    UnknownKey { key: String, known: Vec<String> },
    #[error("axis '{text}': expected KEY:MIN:MAX, for example initial.q1:-3.1416:3.1416 ({reason})")]
    AxisSyntax { text: String, reason: String },
    #[error("axis {key}: empty or inverted range {min}..{max}; MIN must be below MAX")]
    EmptyRange { key: String, min: f64, max: f64 },
    #[error("both axes sweep {0}; give two different keys")]
    SameKey(String),
    #[error("grid {width}x{height}: zero grid, each side needs at least one cell")]
    ZeroGrid { width: usize, height: usize },
    #[error("grid {width}x{height} has {cells} cells, more than the {MAX_CELLS} a map may have")]
    GridTooLarge { width: usize, height: usize, cells: u128 },
    #[error("grid '{0}': expected N or WxH, for example 64 or 128x96")]
    GridSyntax(String),
    #[error("duration {0}: must be a positive, finite number of seconds")]
    Duration(f64),
    #[error("duration {duration} s at dt = {dt} s is {steps} steps, more than the GPU batch counts (2^32 - 1)")]
    TooManySteps { duration: f64, dt: f64, steps: f64 },
    #[error("cell ({ix}, {iy}): {message}")]
    Cell { ix: usize, iy: usize, message: String },
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    Gpu(#[from] GpuError),
    #[error("GPU batch: {0}")]
    Device(String),
}

/// One swept key and its range, parsed from `KEY:MIN:MAX`.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub key: String,
    pub min: f64,
    pub max: f64,
}

impl Axis {
    /// Parses `KEY:MIN:MAX`; the key must be a numeric scenario key and `MIN < MAX`.
    pub fn parse(text: &str) -> Result<Axis, BatchError> {
        let syntax = |reason: &str| BatchError::AxisSyntax {
            text: text.to_string(),
            reason: reason.to_string(),
        };
        let parts: Vec<&str> = text.split(':').map(str::trim).collect();
        let [key, min, max] = parts[..] else {
            return Err(syntax("three fields separated by ':'"));
        };
        if key.is_empty() {
            return Err(syntax("the key is missing"));
        }
        let number = |s: &str| {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| syntax(&format!("'{s}' is not a finite number")))
        };
        let axis = Axis {
            key: key.to_string(),
            min: number(min)?,
            max: number(max)?,
        };
        axis.validate()?;
        Ok(axis)
    }

    /// The key is a numeric scenario key, and the range is finite and not empty.
    pub fn validate(&self) -> Result<(), BatchError> {
        let known = Scenario::numeric_keys();
        if !known.contains(&self.key) {
            return Err(BatchError::UnknownKey {
                key: self.key.clone(),
                known,
            });
        }
        if !(self.min.is_finite() && self.max.is_finite() && self.min < self.max) {
            return Err(BatchError::EmptyRange {
                key: self.key.clone(),
                min: self.min,
                max: self.max,
            });
        }
        Ok(())
    }

    /// The centre of cell `i` of `n`: `min + (i + 0.5) (max - min) / n`.
    pub fn value(&self, i: usize, n: usize) -> f64 {
        self.min + (i as f64 + 0.5) * (self.max - self.min) / n as f64
    }

    /// The key's unit, for labels: rad for angles, rad/s for speeds, none for gains.
    pub fn unit(&self) -> Option<&'static str> {
        unit_of(&self.key)
    }
}

/// The unit of a numeric scenario key (None where it has none, as for the gains).
pub fn unit_of(key: &str) -> Option<&'static str> {
    let (section, name) = key.split_once('.').unwrap_or(("", key));
    match (section, name) {
        ("initial" | "switch", "q1" | "q2") => Some("rad"),
        ("initial" | "switch", "dq1" | "dq2") => Some("rad/s"),
        ("sim", _) => Some("s"),
        ("actuator", _) => Some("N m"),
        ("friction", _) => Some("N m s/rad"),
        ("params", "g") => Some("m/s^2"),
        ("params", "m1" | "m2") => Some("kg"),
        ("params", "l1" | "l2" | "lc1" | "lc2") => Some("m"),
        ("params", "i1" | "i2" | "theta1" | "theta2" | "theta3") => Some("kg m^2"),
        ("params", "theta4" | "theta5") => Some("kg m"),
        _ => None,
    }
}

/// A map: two axes, a grid and the simulated time.
#[derive(Debug, Clone, PartialEq)]
pub struct MapSpec {
    pub x: Axis,
    pub y: Axis,
    pub width: usize,
    pub height: usize,
    /// Simulated seconds per run.
    pub duration: f64,
}

impl MapSpec {
    pub fn validate(&self) -> Result<(), BatchError> {
        self.x.validate()?;
        self.y.validate()?;
        if self.x.key == self.y.key {
            return Err(BatchError::SameKey(self.x.key.clone()));
        }
        if self.width == 0 || self.height == 0 {
            return Err(BatchError::ZeroGrid {
                width: self.width,
                height: self.height,
            });
        }
        let cells = self.width as u128 * self.height as u128;
        if cells > MAX_CELLS as u128 {
            return Err(BatchError::GridTooLarge {
                width: self.width,
                height: self.height,
                cells,
            });
        }
        if !(self.duration.is_finite() && self.duration > 0.0) {
            return Err(BatchError::Duration(self.duration));
        }
        Ok(())
    }

    pub fn cells(&self) -> usize {
        self.width * self.height
    }

    /// `(ix, iy)` of cell index `i` (row-major, row 0 at `y.min`).
    pub fn cell_xy(&self, i: usize) -> (usize, usize) {
        (i % self.width, i / self.width)
    }

    /// Both axes sweep the initial state.
    pub fn is_start_map(&self) -> bool {
        self.x.key.starts_with("initial.") && self.y.key.starts_with("initial.")
    }

    /// Both axes sweep the swing-up gains.
    pub fn is_gain_map(&self) -> bool {
        self.x.key.starts_with("gains.") && self.y.key.starts_with("gains.")
    }
}

/// What one run did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// When the state first entered the switching rule (None: never).
    pub switch_time: Option<f64>,
    /// In balance mode at the end, every wrapped error component below
    /// [`BALANCE_TOLERANCE`].
    pub balanced: bool,
    /// The core's divergence (non-finite, or a joint speed above 1000 rad/s) and the
    /// mode it happened in: `Swing`, the swing-up law blew up; `Balance`, the balancer
    /// caught the arm and lost it. None: no divergence.
    pub diverged_in: Option<Mode>,
    /// Peak |tau1|, N m.
    pub peak_tau: f64,
    /// Smallest denominator of (5.33) while the energy law ran (infinite if never).
    pub min_denominator: f64,
}

/// The class of an outcome, as maps compare and colour them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum OutcomeClass {
    /// Entered the box and balanced at the end.
    Balanced,
    /// Entered the box, but not balanced at the end.
    Lost,
    /// Never entered the box.
    Never,
    /// Diverged while swinging up (a balancer's runaway is [`OutcomeClass::Lost`]).
    Diverged,
}

impl OutcomeClass {
    /// The class's name in the CSV and in words.
    pub fn as_str(self) -> &'static str {
        match self {
            OutcomeClass::Balanced => "balanced",
            OutcomeClass::Lost => "lost",
            OutcomeClass::Never => "never",
            OutcomeClass::Diverged => "diverged",
        }
    }
}

impl Outcome {
    pub fn class(&self) -> OutcomeClass {
        match (self.diverged_in, self.switch_time, self.balanced) {
            (Some(Mode::Swing), _, _) => OutcomeClass::Diverged,
            // Caught, then lost: the balancer ran away after the switch.
            (Some(Mode::Balance), _, _) => OutcomeClass::Lost,
            (None, None, _) => OutcomeClass::Never,
            (None, Some(_), true) => OutcomeClass::Balanced,
            (None, Some(_), false) => OutcomeClass::Lost,
        }
    }

    /// The `diverged_in` CSV field: `swing`, `balance`, or empty.
    pub fn diverged_in_str(&self) -> &'static str {
        self.diverged_in.map_or("", Mode::as_str)
    }
}

/// A computed map. `cells` is row-major: cell `(ix, iy)` is `cells[iy * width + ix]`,
/// row `iy = 0` at `y.min` (the bottom of the picture).
#[derive(Debug, Clone, PartialEq)]
pub struct Map {
    pub spec: MapSpec,
    pub cells: Vec<Outcome>,
}

impl Map {
    pub fn get(&self, ix: usize, iy: usize) -> Option<&Outcome> {
        if ix < self.spec.width && iy < self.spec.height {
            self.cells.get(iy * self.spec.width + ix)
        } else {
            None
        }
    }

    /// How many cells fall in each class: (balanced, lost, never, diverged).
    pub fn counts(&self) -> Counts {
        let mut c = Counts::default();
        for o in &self.cells {
            match o.class() {
                OutcomeClass::Balanced => c.balanced += 1,
                OutcomeClass::Lost => c.lost += 1,
                OutcomeClass::Never => c.never += 1,
                OutcomeClass::Diverged => c.diverged += 1,
            }
        }
        c
    }

    /// Whether a neighbour of `(ix, iy)` (8-neighbourhood) has another class.
    pub fn next_to_boundary(&self, ix: usize, iy: usize) -> bool {
        let Some(me) = self.get(ix, iy).map(Outcome::class) else {
            return false;
        };
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                let (nx, ny) = (ix as i64 + dx, iy as i64 + dy);
                if nx < 0 || ny < 0 {
                    continue;
                }
                if let Some(o) = self.get(nx as usize, ny as usize)
                    && o.class() != me
                {
                    return true;
                }
            }
        }
        false
    }
}

/// Cells per class.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    pub balanced: usize,
    pub lost: usize,
    pub never: usize,
    pub diverged: usize,
}

/// How two maps of the same spec agree, class by class.
#[derive(Debug, Clone, PartialEq)]
pub struct Agreement {
    pub cells: usize,
    pub same: usize,
    /// The cells whose classes differ, `(ix, iy)`.
    pub differing: Vec<(usize, usize)>,
    /// Of those, how many lie next to a boundary between outcomes in either map.
    pub differing_at_boundary: usize,
}

impl Agreement {
    pub fn fraction(&self) -> f64 {
        if self.cells == 0 {
            1.0
        } else {
            self.same as f64 / self.cells as f64
        }
    }
}

/// Compares two maps cell by cell by [`OutcomeClass`].
pub fn agreement(a: &Map, b: &Map) -> Agreement {
    let mut differing = Vec::new();
    let mut at_boundary = 0;
    let n = a.cells.len().min(b.cells.len());
    for i in 0..n {
        if a.cells[i].class() != b.cells[i].class() {
            let (ix, iy) = a.spec.cell_xy(i);
            if a.next_to_boundary(ix, iy) || b.next_to_boundary(ix, iy) {
                at_boundary += 1;
            }
            differing.push((ix, iy));
        }
    }
    Agreement {
        cells: n,
        same: n - differing.len(),
        differing,
        differing_at_boundary: at_boundary,
    }
}

/// The scenario of cell `(ix, iy)`: the two keys set to the cell's centre and
/// `sim.duration` to the map's, so that the app can load the run behind a cell.
pub fn cell_scenario(scenario: &Scenario, spec: &MapSpec, ix: usize, iy: usize) -> Result<Scenario, BatchError> {
    let cell_err = |message: String| BatchError::Cell { ix, iy, message };
    if ix >= spec.width || iy >= spec.height {
        return Err(cell_err(format!("outside the {}x{} grid", spec.width, spec.height)));
    }
    let mut s = scenario.clone();
    let x = spec.x.value(ix, spec.width);
    let y = spec.y.value(iy, spec.height);
    s.set_number("sim.duration", spec.duration)
        .map_err(|m| cell_err(format!("sim.duration = {}: {m}", spec.duration)))?;
    s.set_number(&spec.x.key, x)
        .map_err(|m| cell_err(format!("{} = {x}: {m}", spec.x.key)))?;
    s.set_number(&spec.y.key, y)
        .map_err(|m| cell_err(format!("{} = {y}: {m}", spec.y.key)))?;
    Ok(s)
}

/// The validated setup of every cell, in parallel. A start map shares one setup and
/// changes only the initial state (the same result as [`cell_scenario`], faster).
pub(crate) fn cell_setups(scenario: &Scenario, spec: &MapSpec) -> Result<Vec<Setup>, BatchError> {
    use rayon::prelude::*;
    spec.validate()?;
    if spec.is_start_map() {
        let mut base = scenario.setup()?;
        base.duration = spec.duration;
        let base = &base;
        return (0..spec.cells())
            .into_par_iter()
            .map(|i| {
                let (ix, iy) = spec.cell_xy(i);
                let mut setup = base.clone();
                let mut x = setup.initial.to_array();
                for (axis, n, j) in [(&spec.x, spec.width, ix), (&spec.y, spec.height, iy)] {
                    let slot = match axis.key.as_str() {
                        "initial.q1" => 0,
                        "initial.dq1" => 1,
                        "initial.q2" => 2,
                        _ => 3,
                    };
                    x[slot] = axis.value(j, n);
                }
                setup.initial = crate::model::State::from_array(x);
                Ok(setup)
            })
            .collect();
    }
    (0..spec.cells())
        .into_par_iter()
        .map(|i| {
            let (ix, iy) = spec.cell_xy(i);
            let mut setup = cell_scenario(scenario, spec, ix, iy)?.setup()?;
            setup.duration = spec.duration;
            Ok(setup)
        })
        .collect()
}
