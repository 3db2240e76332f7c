//! Many pendubots at once: basin and gain maps. One model, a grid of runs that differ in
//! two numeric scenario keys (a start map sweeps `initial.*`, a gain map `gains.*`),
//! run to a fixed time on the CPU in f64 across all cores ([`run_cpu`], the reference:
//! exactly the core's [`Simulation`](pendubot_core::sim::Simulation)) or in a wgpu compute
//! shader in f32 or f64 ([`run_gpu`], `shaders/batch.wgsl`).

mod boundary;
mod cells;
mod cpu;
#[cfg(feature = "gpu")]
mod gpu;
#[cfg(feature = "gpu")]
mod gpu64;
#[cfg(feature = "gpu")]
mod real;
mod shader;
#[cfg(all(test, feature = "gpu"))]
mod shader_layout;
mod simd;

pub mod robustness;

pub use boundary::{Boundary, Theory};
pub use cells::CellSetups;
pub use cpu::{outcome_of, run_cpu, run_cpu_cells_with, run_cpu_polling, run_cpu_streaming, simulate_cell};
#[cfg(feature = "gpu")]
pub use gpu::{
    GpuBatchOptions, JudgeBox, JudgedRun, NoiseDraw, noise_on_gpu, run_gpu, run_gpu_cells_told, run_gpu_judged,
    run_gpu_streaming, run_gpu_with,
};
pub use shader::{Precision, source as shader_source};
pub use simd::{CellRun, CpuLanes, LanePath, group_paths, simulate_cells_with};

use thiserror::Error;

use pendubot_core::control::Mode;
use pendubot_core::scenario::{Key, KeyError, Scenario, ScenarioError};
#[cfg(feature = "gpu")]
use pendubot_gpu::GpuError;

/// Where the outcomes of a map go as each batch of cells finishes: the index of the
/// batch's first cell (row-major) and the batch's outcomes, in order.
pub type Sink<'a> = &'a mut dyn FnMut(usize, &[Outcome]) -> Result<(), BatchError>;

/// The most torque pulses a cell may have on the GPU (the shader's `MAX_PULSES`).
pub const MAX_GPU_PULSES: usize = 8;

/// The longest sensor delay a cell may have on the GPU, in control periods: the
/// shader keeps a ring of the last `delay + 1` true states per cell.
pub const MAX_GPU_DELAY_PERIODS: u32 = 64;

/// The most cells a map may have (4096 x 4096): beyond that the outcomes alone fill
/// gigabytes. Grids below it that exceed a device's limits are split into batches.
pub const MAX_CELLS: usize = 1 << 24;

/// "Balanced at the end": in balance mode with every wrapped error component from the
/// top below this.
pub const BALANCE_TOLERANCE: f64 = 0.05;

#[derive(Debug, Error)]
pub enum BatchError {
    #[error(transparent)]
    Key(#[from] KeyError),
    /// A swept value at a cell's centre outside its key's range.
    #[error("{key} = {value} at the centre of a cell: {error}")]
    AxisValue { key: Key, value: f64, error: KeyError },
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
    #[cfg(feature = "gpu")]
    #[error(transparent)]
    Gpu(#[from] GpuError),
    #[error("GPU batch: {0}")]
    Device(String),
    #[error(
        "GPU batch: a cell has {pulses} torque pulses, the shader takes at most {MAX_GPU_PULSES} (run it with --backend cpu)"
    )]
    TooManyPulses { pulses: usize },
    #[error(
        "GPU batch: a sensor delay of {periods} control periods, the shader keeps at most {MAX_GPU_DELAY_PERIODS} (run it with --backend cpu)"
    )]
    DelayTooLong { periods: u32 },
    #[error(
        "--precision f64: the adapter {adapter} has no double precision in shaders (SHADER_F64); use --precision f32, or another adapter with --adapter NAME"
    )]
    NoF64 { adapter: String },
    #[error("GPU batch: the shader has no {0} law yet; run it with --backend cpu")]
    LawNotOnGpu(&'static str),
    /// Writing the outcomes as they come failed.
    #[error("{context}: {error}")]
    Output {
        context: String,
        #[source]
        error: std::io::Error,
    },
    /// The map's stop token asked it to stop (Ctrl+C, or a job replaced).
    #[error("{0}")]
    Interrupted(#[source] pendubot_core::cancel::Interrupted),
}

/// One swept key and its range, parsed from `KEY:MIN:MAX`.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub key: Key,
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
            key: Key::number_from_name(key)?,
            min: number(min)?,
            max: number(max)?,
        };
        axis.validate()?;
        Ok(axis)
    }

    /// The key is numeric, and the range is finite and not empty.
    pub fn validate(&self) -> Result<(), BatchError> {
        if self.key.range().is_none() {
            return Err(KeyError::NotNumeric(self.key).into());
        }
        if !(self.min.is_finite() && self.max.is_finite() && self.min < self.max) {
            return Err(BatchError::EmptyRange {
                key: self.key.to_string(),
                min: self.min,
                max: self.max,
            });
        }
        Ok(())
    }

    /// Every cell's centre of `n` within the key's range: the first and the last are
    /// the extremes.
    fn validate_cells(&self, n: usize) -> Result<(), BatchError> {
        for value in [self.value(0, n), self.value(n - 1, n)] {
            self.key.check(value).map_err(|error| BatchError::AxisValue {
                key: self.key,
                value,
                error,
            })?;
        }
        Ok(())
    }

    /// The centre of cell `i` of `n`: `min + (i + 0.5) (max - min) / n`.
    pub fn value(&self, i: usize, n: usize) -> f64 {
        self.min + (i as f64 + 0.5) * (self.max - self.min) / n as f64
    }

    /// The key's unit, for labels (None for the dimensionless gains).
    pub(crate) fn unit(&self) -> Option<&'static str> {
        self.key.unit()
    }

    /// The axis label: the key and its unit, `initial.q1 (rad)`.
    pub fn label(&self) -> String {
        match self.unit() {
            Some(u) => format!("{} ({u})", self.key),
            None => self.key.to_string(),
        }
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
            return Err(BatchError::SameKey(self.x.key.to_string()));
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
        self.x.validate_cells(self.width)?;
        self.y.validate_cells(self.height)?;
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
        self.x.key.is_initial() && self.y.key.is_initial()
    }

    /// Both axes sweep the swing-up gains.
    pub fn is_gain_map(&self) -> bool {
        self.x.key.is_gain() && self.y.key.is_gain()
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
        Counts::of(self.cells.iter().map(Outcome::class))
    }
}

/// Whether a neighbour of `(ix, iy)` (8-neighbourhood) has another class than the
/// cell's, with `class` giving the class of a cell index.
fn next_to_boundary(spec: &MapSpec, class: impl Fn(usize) -> OutcomeClass, ix: usize, iy: usize) -> bool {
    if ix >= spec.width || iy >= spec.height {
        return false;
    }
    let me = class(iy * spec.width + ix);
    for dy in -1i64..=1 {
        for dx in -1i64..=1 {
            let (nx, ny) = (ix as i64 + dx, iy as i64 + dy);
            if nx < 0 || ny < 0 || nx as usize >= spec.width || ny as usize >= spec.height {
                continue;
            }
            if class(ny as usize * spec.width + nx as usize) != me {
                return true;
            }
        }
    }
    false
}

/// Cells per class.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    pub balanced: usize,
    pub lost: usize,
    pub never: usize,
    pub diverged: usize,
}

impl Counts {
    pub fn of(classes: impl IntoIterator<Item = OutcomeClass>) -> Counts {
        let mut c = Counts::default();
        for class in classes {
            match class {
                OutcomeClass::Balanced => c.balanced += 1,
                OutcomeClass::Lost => c.lost += 1,
                OutcomeClass::Never => c.never += 1,
                OutcomeClass::Diverged => c.diverged += 1,
            }
        }
        c
    }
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
    let n = a.cells.len().min(b.cells.len());
    agreement_by(&a.spec, n, |i| a.cells[i].class(), |i| b.cells[i].class())
}

/// Compares two maps of `spec` given by their classes, cell by cell.
pub fn agreement_of_classes(spec: &MapSpec, a: &[OutcomeClass], b: &[OutcomeClass]) -> Agreement {
    let n = a.len().min(b.len());
    agreement_by(spec, n, |i| a[i], |i| b[i])
}

fn agreement_by(
    spec: &MapSpec,
    n: usize,
    a: impl Fn(usize) -> OutcomeClass + Copy,
    b: impl Fn(usize) -> OutcomeClass + Copy,
) -> Agreement {
    let mut differing = Vec::new();
    let mut at_boundary = 0;
    for i in 0..n {
        if a(i) != b(i) {
            let (ix, iy) = spec.cell_xy(i);
            // Only cells below n exist for the neighbourhood (maps of equal size).
            let (a, b) = (
                |j: usize| if j < n { a(j) } else { a(i) },
                |j: usize| if j < n { b(j) } else { b(i) },
            );
            if next_to_boundary(spec, a, ix, iy) || next_to_boundary(spec, b, ix, iy) {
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
    for (key, v) in [
        (Key::SimDuration, spec.duration),
        (spec.x.key, spec.x.value(ix, spec.width)),
        (spec.y.key, spec.y.value(iy, spec.height)),
    ] {
        s.set_number(key, v)
            .map_err(|e| cell_err(format!("{key} = {v}: {e}")))?;
    }
    s.setup().map_err(|e| cell_err(e.to_string()))?;
    Ok(s)
}

/// Runs a map into memory: `run` hands its batches to the sink this gives it.
pub(crate) fn collect(spec: &MapSpec, run: impl FnOnce(Sink) -> Result<(), BatchError>) -> Result<Map, BatchError> {
    spec.validate()?;
    let mut cells = Vec::with_capacity(spec.cells());
    run(&mut |_, outcomes| {
        cells.extend_from_slice(outcomes);
        Ok(())
    })?;
    Ok(Map {
        spec: spec.clone(),
        cells,
    })
}
