//! The batch in a wgpu compute shader (`shaders/batch.wgsl`), in f32 or (where the
//! adapter has `SHADER_F64`) f64, one invocation per cell. Long runs go in several dispatches (the state stays in a storage buffer), so
//! that no dispatch runs long enough to trip a driver's watchdog; grids beyond the
//! device's limits go in several batches. Cells of a real plant (`super::real`) take
//! the shader's general path; the book's cells keep its book path.

use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

use super::gpu64::{CellGpu64, InF32, InF64, PlantGpu64, RunGpu64, ShaderFloat};
use super::real::{columns, is_real, pack_plant};
use super::{BALANCE_TOLERANCE, BatchError, CellSetups, Map, MapSpec, Outcome, Precision, Sink, collect};
use pendubot_core::cancel::Stop;
use pendubot_core::control::{Mode, SwingUp};
use pendubot_core::model::State;
use pendubot_core::scenario::{Scenario, Setup};
use pendubot_core::sim::Channel;
use pendubot_gpu::{Gpu, read_buffer, wait};

const WORKGROUP: u32 = 64;

/// Tuning of the GPU batch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpuBatchOptions {
    /// RK4 steps per dispatch, at most.
    pub steps_per_dispatch: u32,
    /// Cell-steps per dispatch, at most: a big batch takes fewer steps per dispatch, so
    /// that each stays well inside the poll timeout even on a software adapter
    /// (lavapipe does about 5e7 a second on 2 cores).
    pub work_per_dispatch: u64,
    /// At most this many cells per batch (besides the device's own limits).
    pub max_cells_per_batch: usize,
    /// The shader's float type: f32 on every adapter, f64 where it has `SHADER_F64`.
    pub precision: Precision,
}

impl Default for GpuBatchOptions {
    fn default() -> Self {
        Self {
            steps_per_dispatch: 2000,
            work_per_dispatch: 20_000_000,
            // 2^17 cells: about 90 MB for a batch in f32 in all (its packed cells and
            // runs, their buffers, the readback and the outcomes: 680 bytes a cell; f64
            // doubles the packed part), so that a
            // 4096 x 4096 basin stays under 1 GiB even on a software adapter, whose
            // buffers are host memory; the setups are built in pieces as they are packed.
            // A real plant adds its packed plant and buffer (672 bytes a cell) and its
            // memory (16 bytes per period of the batch's longest delay, plus 32): at the
            // longest delay, 2^17 cells take about 310 MB.
            max_cells_per_batch: 1 << 17,
            precision: Precision::F32,
        }
    }
}

/// Everything that may vary between cells (the shader's `Cell`), in f32.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub(crate) struct CellGpu {
    pub(crate) theta: [f32; 4],
    pub(crate) theta5_g_b: [f32; 4],
    pub(crate) gains: [f32; 4],
    pub(crate) k: [f32; 4],
    pub(crate) bounds: [f32; 4],
    pub(crate) p: [[f32; 4]; 4],
    pub(crate) misc: [f32; 4],
    pub(crate) flags: [u32; 4],
    pub(crate) judge: [f32; 4],
    pub(crate) pfl: [f32; 4],
    pub(crate) judge_flags: [u32; 4],
}

/// A run's state between dispatches (the shader's `Run`), in f32.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub(crate) struct RunGpu {
    pub(crate) x: [f32; 4],
    pub(crate) comp: [f32; 4],
    pub(crate) stats: [f32; 4],
    pub(crate) flags: [u32; 4],
    pub(crate) verdict: [u32; 4],
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub(crate) struct DispatchGpu {
    pub(crate) cell_count: u32,
    pub(crate) step_begin: u32,
    pub(crate) step_end: u32,
    /// vec4s of the memory buffer per cell (0: no real plant in the batch).
    pub(crate) memory_stride: u32,
}

/// No denominator seen yet (the shader's `NO_DENOMINATOR`, an f32 in either type).
const NO_DENOMINATOR: f32 = 3.0e38;

fn steps_of(setup: &Setup, duration: f64) -> Result<u32, BatchError> {
    let dt = setup.config.dt;
    let steps = (duration / dt).round();
    if steps > f64::from(u32::MAX) {
        return Err(BatchError::TooManySteps { duration, dt, steps });
    }
    Ok(steps as u32)
}

/// A cell's controller and run; its thetas are the controller's model (the plant's
/// too, for a book cell).
fn pack(setup: &Setup, steps: u32) -> CellGpu64 {
    let sup = &setup.supervisor;
    let [t1, t2, t3, t4, t5] = setup.control_params.theta;
    let g = setup.control_params.g;
    let [b1, b2] = setup.model.friction;
    let gains = sup.energy.gains;
    let (law, pfl_kp, pfl_kd) = match &sup.swing {
        SwingUp::Energy => (0, 0.0, 0.0),
        SwingUp::Pfl(p) => (1, p.kp, p.kd),
        SwingUp::PflEnergy(_) => (2, 0.0, 0.0),
        // Refused before packing (`Packed::push`).
        SwingUp::Trajectory(_) | SwingUp::None => (3, 0.0, 0.0),
    };
    let mut k = sup.balancer.map_or([0.0; 4], |b| b.k);
    let (mut p, mut level) = match &sup.rule.lyapunov {
        Some((p, level)) => (columns(p), *level),
        None => ([[0.0; 4]; 4], 0.0),
    };
    let mut pfl = [0.0; 4];
    // Energy PFL has no balancer nor switching rule: its LQR row, S and level take
    // their places.
    if let SwingUp::PflEnergy(law) = &sup.swing {
        k = law.lqr_k;
        p = columns(&law.s);
        level = law.level;
        pfl = [law.k[0], law.k[1], law.k[2], law.kick];
    }
    CellGpu64 {
        theta: [t1, t2, t3, t4],
        theta5_g_b: [t5, g, b1, b2],
        gains: [gains.kp, gains.kd, gains.ke, setup.config.torque_limit.unwrap_or(0.0)],
        k,
        bounds: sup.rule.bounds,
        p,
        misc: [level, setup.config.dt, pfl_kp, pfl_kd],
        flags: [
            steps,
            setup.config.hold_steps.unwrap_or(0),
            law,
            u32::from(sup.balancer.is_some()),
        ],
        pad_flags: [0; 4],
        judge: [0.0; 4],
        pfl,
        judge_flags: [0; 4],
        pad_end: [0; 4],
    }
}

fn initial_run(x: &State) -> RunGpu64 {
    // q2 wrapped, as the shader keeps it (only its sin and cos enter the dynamics).
    let x = [x.q1, x.dq1, pendubot_core::model::wrap_angle(x.q2), x.dq2];
    RunGpu64 {
        x,
        comp: [0.0; 4],
        stats: [0.0, f64::from(NO_DENOMINATOR), 0.0, 0.0],
        flags: [0; 4],
        verdict: [0; 4],
    }
}

fn outcome(run: &RunGpu64, dt: f64) -> Outcome {
    let x = State::new(run.x[0], run.x[1], run.x[2], run.x[3]);
    let mode = if run.flags[0] == 1 { Mode::Balance } else { Mode::Swing };
    let diverged_in = (run.flags[1] != 0).then_some(mode);
    let balanced = diverged_in.is_none()
        && mode == Mode::Balance
        && x.error_from_top().iter().all(|e| e.abs() < BALANCE_TOLERANCE);
    let min_denominator = run.stats[1];
    Outcome {
        // flags[3] marks a switch, flags[2] its step (0: the initial state was admitted).
        switch_time: (run.flags[3] != 0).then(|| f64::from(run.flags[2]) * dt),
        balanced,
        diverged_in,
        peak_tau: run.stats[0],
        min_denominator: if min_denominator >= f64::from(NO_DENOMINATOR) {
            f64::INFINITY
        } else {
            min_denominator
        },
    }
}

/// The map on the GPU with the default options.
pub fn run_gpu(gpu: &Gpu, scenario: &Scenario, spec: &MapSpec) -> Result<Map, BatchError> {
    run_gpu_with(gpu, scenario, spec, GpuBatchOptions::default())
}

/// The compute pipeline and its bind group layout.
struct Pipeline {
    layout: wgpu::BindGroupLayout,
    pipeline: wgpu::ComputePipeline,
}

/// The batch's pipeline (entry point `main`) or the noise readback's (`noise`), in
/// `precision`; f64 needs an adapter with `SHADER_F64`.
fn pipeline(gpu: &Gpu, entry_point: &str, precision: Precision) -> Result<Pipeline, BatchError> {
    let device = &gpu.device;
    if precision == Precision::F64 && !device.features().contains(wgpu::Features::SHADER_F64) {
        return Err(BatchError::NoF64 {
            adapter: pendubot_gpu::describe(&gpu.adapter.get_info()),
        });
    }
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("shaders/batch.wgsl"),
        source: wgpu::ShaderSource::Wgsl(crate::shader::source(precision).into()),
    });
    let entry = |binding, ty| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    };
    let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("batch"),
        entries: &[
            entry(0, wgpu::BufferBindingType::Uniform),
            entry(1, wgpu::BufferBindingType::Storage { read_only: true }),
            entry(2, wgpu::BufferBindingType::Storage { read_only: false }),
            entry(3, wgpu::BufferBindingType::Storage { read_only: true }),
            entry(4, wgpu::BufferBindingType::Storage { read_only: false }),
        ],
    });
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("batch"),
        bind_group_layouts: &[Some(&layout)],
        immediate_size: 0,
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("batch"),
        layout: Some(&pipeline_layout),
        module: &module,
        entry_point: Some(entry_point),
        compilation_options: Default::default(),
        cache: None,
    });
    if let Some(e) = pollster::block_on(scope.pop()) {
        return Err(BatchError::Device(format!("the batch shader did not compile: {e}")));
    }
    Ok(Pipeline { layout, pipeline })
}

/// The most cells one batch may hold on this device.
fn cells_per_batch<T: ShaderFloat>(limits: &wgpu::Limits, options: &GpuBatchOptions) -> usize {
    let by_groups = limits.max_compute_workgroups_per_dimension as u64 * u64::from(WORKGROUP);
    let by_binding = limits.max_storage_buffer_binding_size / size_of::<T::Cell>() as u64;
    let by_buffer = limits.max_buffer_size / size_of::<T::Cell>() as u64;
    let n = by_groups.min(by_binding).min(by_buffer);
    (n as usize).min(options.max_cells_per_batch).max(1)
}

/// The map on the GPU, with explicit batch sizes (tests use small ones to check
/// that split runs give the same result).
pub fn run_gpu_with(
    gpu: &Gpu,
    scenario: &Scenario,
    spec: &MapSpec,
    options: GpuBatchOptions,
) -> Result<Map, BatchError> {
    collect(spec, |sink| run_gpu_streaming(gpu, scenario, spec, options, sink))
}

/// Cells whose setups are built and packed at a time, within a batch.
const PACK_CHUNK: usize = 1 << 14;

/// A real plant's step in book cells' steps, for the work per dispatch: measured
/// about 7 on lavapipe with every effect on (`cargo bench --bench batch`), rounded up.
const REAL_STEP_COST: u64 = 8;

/// A batch packed for the shader, in its float type.
struct Packed<T: ShaderFloat> {
    cells: Vec<T::Cell>,
    runs: Vec<T::Run>,
    /// One per cell (zeros for a book cell), or none while every cell is a book cell.
    plants: Vec<T::Plant>,
    dts: Vec<f64>,
    /// The longest run, in steps.
    steps: u32,
    /// The longest sensor delay of a real plant, in control periods (none: no real
    /// plant).
    delay: Option<u32>,
}

impl<T: ShaderFloat> Packed<T> {
    fn new() -> Self {
        Packed {
            cells: Vec::new(),
            runs: Vec::new(),
            plants: Vec::new(),
            dts: Vec::new(),
            steps: 0,
            delay: None,
        }
    }

    /// Packs a cell; a judged run (a protocol's) has the success test of `judge`.
    fn push(&mut self, setup: &Setup, duration: f64, judge: Option<JudgeBox>) -> Result<(), BatchError> {
        if matches!(setup.supervisor.swing, SwingUp::Trajectory(_)) {
            return Err(BatchError::LawNotOnGpu("trajectory"));
        }
        if is_real(setup) {
            if self.plants.is_empty() {
                self.plants.resize(self.cells.len(), T::plant(&PlantGpu64::zeroed()));
            }
            let plant = pack_plant(setup)?;
            self.delay = Some(self.delay.unwrap_or(0).max(plant.delay_periods()));
            self.plants.push(T::plant(&plant));
        } else if !self.plants.is_empty() {
            self.plants.push(T::plant(&PlantGpu64::zeroed()));
        }
        let mut cell = pack(setup, steps_of(setup, duration)?);
        if let Some(judge) = judge {
            let [t_q1, t_q2, t_dq1, t_dq2] = judge.tolerance;
            // The shader's order is error_from_top's: (q1, dq1, q2, dq2).
            cell.judge = [t_q1, t_dq1, t_q2, t_dq2];
            cell.judge_flags = [if judge.stop_inside { 1 } else { 2 }, 0, 0, 0];
        }
        self.steps = self.steps.max(cell.flags[0]);
        self.cells.push(T::cell(&cell));
        self.runs.push(T::run(&initial_run(&setup.initial)));
        self.dts.push(setup.config.dt);
        Ok(())
    }

    /// vec4s of the shader's memory per cell: the difference's angles and filter, and
    /// the ring of the longest delay's true states (0: no real plant).
    fn memory_stride(&self) -> u32 {
        match self.delay {
            Some(delay) => delay + 2,
            None => 0,
        }
    }
}

/// The map on the GPU, batch by batch: each batch's outcomes go to `sink` as the
/// batch finishes, and nothing of the map is kept here.
pub fn run_gpu_streaming(
    gpu: &Gpu,
    scenario: &Scenario,
    spec: &MapSpec,
    options: GpuBatchOptions,
    sink: Sink,
) -> Result<(), BatchError> {
    run_gpu_cells(gpu, scenario, spec, options, 0..spec.cells(), sink)
}

/// The cells `cells` of the map (row-major indices) on the GPU, as
/// [`run_gpu_streaming`] runs them all (a shard of a map).
pub(crate) fn run_gpu_cells(
    gpu: &Gpu,
    scenario: &Scenario,
    spec: &MapSpec,
    options: GpuBatchOptions,
    cells: std::ops::Range<usize>,
    sink: Sink,
) -> Result<(), BatchError> {
    run_gpu_cells_told(gpu, scenario, spec, options, cells, sink, &mut |_| {}, Stop::process())
}

/// The cells `cells` of the map (row-major indices) on the GPU, as
/// [`run_gpu_streaming`] runs them all, with `done` told of the cells' progress after each dispatch, in
/// cells (a batch's cells times the share of its steps done), long before the batch is
/// handed to `sink`: a progress bar moves with it. A stop of `stop` ends the batch
/// between two dispatches.
#[expect(
    clippy::too_many_arguments,
    reason = "the map, its cells, where they go, the progress and the stop"
)]
pub fn run_gpu_cells_told(
    gpu: &Gpu,
    scenario: &Scenario,
    spec: &MapSpec,
    options: GpuBatchOptions,
    cells: std::ops::Range<usize>,
    sink: Sink,
    done: &mut dyn FnMut(usize),
    stop: &Stop,
) -> Result<(), BatchError> {
    let setups = CellSetups::new(scenario, spec)?;
    let mut map = MapRun {
        gpu,
        options,
        setups,
        spec,
        cells,
        sink,
        done,
        stop,
    };
    match options.precision {
        Precision::F32 => map.run::<InF32>(),
        Precision::F64 => map.run::<InF64>(),
    }
}

/// A map's cells on the GPU: what [`run_gpu_cells_told`] was given.
struct MapRun<'a, 's> {
    gpu: &'a Gpu,
    options: GpuBatchOptions,
    setups: CellSetups<'a>,
    spec: &'a MapSpec,
    cells: std::ops::Range<usize>,
    sink: Sink<'s>,
    done: &'a mut dyn FnMut(usize),
    stop: &'a Stop,
}

impl MapRun<'_, '_> {
    fn run<T: ShaderFloat>(&mut self) -> Result<(), BatchError> {
        let pipeline = pipeline(self.gpu, "main", T::PRECISION)?;
        let limits = self.gpu.device.limits();
        let per_batch = cells_per_batch::<T>(&limits, &self.options);
        let n = self.cells.end.min(self.spec.cells());
        for first in (self.cells.start..n).step_by(per_batch) {
            let end = (first + per_batch).min(n);
            let mut packed = Packed::<T>::new();
            for start in (first..end).step_by(PACK_CHUNK) {
                for s in self.setups.setups(start..(start + PACK_CHUNK).min(end))? {
                    packed.push(&s, self.spec.duration, None)?;
                }
            }
            let runs = run_packed(
                self.gpu,
                &pipeline,
                &limits,
                &self.options,
                &packed,
                self.done,
                self.stop,
            )?;
            let outcomes: Vec<Outcome> = runs.iter().zip(&packed.dts).map(|(r, &dt)| outcome(r, dt)).collect();
            (self.sink)(first, &outcomes)?;
        }
        Ok(())
    }
}

/// A packed batch on the GPU, in as many parts as the device's buffers need: every
/// run's state at its end; `done` is told of the cells' progress after each dispatch.
fn run_packed<T: ShaderFloat>(
    gpu: &Gpu,
    pipeline: &Pipeline,
    limits: &wgpu::Limits,
    options: &GpuBatchOptions,
    packed: &Packed<T>,
    done: &mut dyn FnMut(usize),
    stop: &Stop,
) -> Result<Vec<RunGpu64>, BatchError> {
    let total_steps = packed.steps;
    // A real plant's step costs several of a book cell's (about 7 on lavapipe).
    let stride = packed.memory_stride();
    let cost = if stride == 0 { 1 } else { REAL_STEP_COST };
    let by_work = (options.work_per_dispatch / (packed.cells.len().max(1) as u64 * cost)).clamp(1, u64::from(u32::MAX));
    let steps_per_dispatch = options.steps_per_dispatch.min(by_work as u32).max(1);
    // Real plants take more memory a cell: as many cells at a time as fit.
    let per_cell = (u64::from(stride) * T::VEC4_BYTES).max(size_of::<T::Plant>() as u64);
    let fit = if stride == 0 {
        packed.cells.len().max(1)
    } else {
        (limits.max_storage_buffer_binding_size.min(limits.max_buffer_size) / per_cell).max(1) as usize
    };
    let mut out = Vec::with_capacity(packed.cells.len());
    for part in (0..packed.cells.len()).step_by(fit) {
        let range = part..(part + fit).min(packed.cells.len());
        let plants = if stride == 0 {
            &[][..]
        } else {
            &packed.plants[range.clone()]
        };
        let work = Work::<T> {
            cells: &packed.cells[range.clone()],
            runs: &packed.runs[range],
            plants,
            memory_stride: stride,
        };
        // The part's cells times the share of the steps done, as each dispatch ends.
        let (cells, mut told) = (work.cells.len(), 0usize);
        let mut steps_done = |end: u32| {
            let now = if total_steps == 0 {
                cells
            } else {
                (cells as u64 * u64::from(end) / u64::from(total_steps)) as usize
            };
            done(now - told);
            told = now;
        };
        out.extend(run_batch(
            gpu,
            pipeline,
            &work,
            total_steps,
            steps_per_dispatch,
            &mut steps_done,
            stop,
        )?);
    }
    Ok(out)
}

/// The success test of a judged run (a robustness protocol's): the box on the
/// wrapped error from the top, in the protocol's order (q1, q2, dq1, dq2), and whether
/// a run stops at its first state inside (`any`) or runs to its end (`final`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JudgeBox {
    pub tolerance: [f64; 4],
    pub stop_inside: bool,
}

/// What a judged run gave on the GPU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JudgedRun {
    /// The first time the true state was inside the box.
    pub first_inside: Option<f64>,
    /// The last state reached (at the end, at the first inside under `stop_inside`,
    /// or the last before a divergence) was inside.
    pub last_inside: bool,
    /// The run diverged (non-finite, or a joint speed above 1000 rad/s).
    pub diverged: bool,
    pub last_state: State,
    /// The largest |torque| applied until the run ended.
    pub peak_tau: f64,
}

/// Runs `setups` on the GPU, each to its own duration (`setup.duration`), judged by
/// `judge` in the shader at every step; `progress` gets the runs done after each
/// batch, and may stop them by returning an error, as `stop` does between two
/// dispatches. The results come in order.
pub fn run_gpu_judged(
    gpu: &Gpu,
    setups: &[Setup],
    judge: JudgeBox,
    options: GpuBatchOptions,
    progress: &mut dyn FnMut(usize) -> Result<(), BatchError>,
    stop: &Stop,
) -> Result<Vec<JudgedRun>, BatchError> {
    match options.precision {
        Precision::F32 => judged::<InF32>(gpu, setups, judge, options, progress, stop),
        Precision::F64 => judged::<InF64>(gpu, setups, judge, options, progress, stop),
    }
}

/// [`run_gpu_judged`] in the shader's float type `T`.
fn judged<T: ShaderFloat>(
    gpu: &Gpu,
    setups: &[Setup],
    judge: JudgeBox,
    options: GpuBatchOptions,
    progress: &mut dyn FnMut(usize) -> Result<(), BatchError>,
    stop: &Stop,
) -> Result<Vec<JudgedRun>, BatchError> {
    let pipeline = pipeline(gpu, "main", T::PRECISION)?;
    let limits = gpu.device.limits();
    let per_batch = cells_per_batch::<T>(&limits, &options);
    let mut out = Vec::with_capacity(setups.len());
    for chunk in setups.chunks(per_batch) {
        let mut packed = Packed::<T>::new();
        for setup in chunk {
            packed.push(setup, setup.duration, Some(judge))?;
        }
        let runs = run_packed(gpu, &pipeline, &limits, &options, &packed, &mut |_| {}, stop)?;
        out.extend(runs.iter().zip(&packed.dts).map(|(r, &dt)| JudgedRun {
            first_inside: (r.verdict[0] != 0).then(|| f64::from(r.verdict[1]) * dt),
            last_inside: r.verdict[2] != 0,
            diverged: r.flags[1] != 0,
            last_state: State::new(r.x[0], r.x[1], r.x[2], r.x[3]),
            peak_tau: r.stats[0],
        }));
        progress(out.len())?;
    }
    Ok(out)
}

/// What one run of the shader works on.
struct Work<'a, T: ShaderFloat> {
    cells: &'a [T::Cell],
    runs: &'a [T::Run],
    /// One per cell, or empty when every cell is a book cell (`memory_stride` 0).
    plants: &'a [T::Plant],
    memory_stride: u32,
}

/// The buffers of a run of the shader, bound.
struct Bound {
    bind_group: wgpu::BindGroup,
    uniform: wgpu::Buffer,
    run_buffer: wgpu::Buffer,
    readback: wgpu::Buffer,
    run_bytes: u64,
}

fn bind<T: ShaderFloat>(gpu: &Gpu, pipeline: &Pipeline, work: &Work<T>) -> Result<Bound, BatchError> {
    let device = &gpu.device;
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let storage = |label, contents: &[u8], usage| {
        device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents,
            usage,
        })
    };
    // A book batch binds one unused plant and memory element.
    let none = [T::plant(&PlantGpu64::zeroed())];
    let plants = if work.plants.is_empty() { &none[..] } else { work.plants };
    let cell_buffer = storage(
        "batch cells",
        bytemuck::cast_slice(work.cells),
        wgpu::BufferUsages::STORAGE,
    );
    let run_bytes: &[u8] = bytemuck::cast_slice(work.runs);
    let run_buffer = storage(
        "batch runs",
        run_bytes,
        wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
    );
    let plant_buffer = storage(
        "batch plants",
        bytemuck::cast_slice(plants),
        wgpu::BufferUsages::STORAGE,
    );
    // Zeros, as wgpu initializes every buffer.
    let memory = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("batch memory"),
        size: (work.cells.len() as u64 * u64::from(work.memory_stride)).max(1) * T::VEC4_BYTES,
        usage: wgpu::BufferUsages::STORAGE,
        mapped_at_creation: false,
    });
    let uniform = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("batch dispatch"),
        size: size_of::<DispatchGpu>() as u64,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let readback = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("batch readback"),
        size: run_bytes.len() as u64,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    fn entry(binding: u32, buffer: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
        wgpu::BindGroupEntry {
            binding,
            resource: buffer.as_entire_binding(),
        }
    }
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("batch"),
        layout: &pipeline.layout,
        entries: &[
            entry(0, &uniform),
            entry(1, &cell_buffer),
            entry(2, &run_buffer),
            entry(3, &plant_buffer),
            entry(4, &memory),
        ],
    });
    if let Some(e) = pollster::block_on(scope.pop()) {
        return Err(BatchError::Device(format!(
            "cannot allocate a batch of {} cells: {e}",
            work.cells.len()
        )));
    }
    Ok(Bound {
        bind_group,
        uniform,
        run_buffer,
        readback,
        run_bytes: run_bytes.len() as u64,
    })
}

/// Records a dispatch over `cell_count` invocations.
fn dispatch(encoder: &mut wgpu::CommandEncoder, pipeline: &Pipeline, bound: &Bound, cell_count: u32) {
    let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
        label: Some("batch"),
        timestamp_writes: None,
    });
    pass.set_pipeline(&pipeline.pipeline);
    pass.set_bind_group(0, &bound.bind_group, &[]);
    pass.dispatch_workgroups(cell_count.div_ceil(WORKGROUP), 1, 1);
}

/// Copies the runs out and reads them back, in f64.
fn finish<T: ShaderFloat>(
    gpu: &Gpu,
    bound: &Bound,
    mut encoder: wgpu::CommandEncoder,
) -> Result<Vec<RunGpu64>, BatchError> {
    encoder.copy_buffer_to_buffer(&bound.run_buffer, 0, &bound.readback, 0, bound.run_bytes);
    let submission = gpu.queue.submit([encoder.finish()]);
    Ok(read_buffer(&gpu.device, &bound.readback, submission, |bytes| {
        bytemuck::pod_collect_to_vec::<u8, T::Run>(bytes)
            .iter()
            .map(T::widen)
            .collect()
    })?)
}

fn run_batch<T: ShaderFloat>(
    gpu: &Gpu,
    pipeline: &Pipeline,
    work: &Work<T>,
    total_steps: u32,
    steps_per_dispatch: u32,
    steps_done: &mut dyn FnMut(u32),
    stop: &Stop,
) -> Result<Vec<RunGpu64>, BatchError> {
    let (device, queue) = (&gpu.device, &gpu.queue);
    let bound = bind(gpu, pipeline, work)?;
    let cell_count = work.cells.len() as u32;
    let mut begin = 0u32;
    loop {
        let end = begin.saturating_add(steps_per_dispatch).min(total_steps);
        let last = end >= total_steps;
        let params = DispatchGpu {
            cell_count,
            step_begin: begin,
            step_end: end,
            memory_stride: work.memory_stride,
        };
        queue.write_buffer(&bound.uniform, 0, bytemuck::bytes_of(&params));
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("batch") });
        if end > begin {
            dispatch(&mut encoder, pipeline, &bound, cell_count);
        }
        if last {
            let runs = finish::<T>(gpu, &bound, encoder)?;
            steps_done(total_steps);
            return Ok(runs);
        }
        // One dispatch in flight at a time: the queue stays short and the poll's
        // timeout bounds each piece of work.
        let submission = queue.submit([encoder.finish()]);
        wait(device, submission)?;
        steps_done(end);
        // A stop request (Ctrl+C, or a job's own) ends the batch between two dispatches.
        stop.check().map_err(BatchError::Interrupted)?;
        begin = end;
    }
}

/// One draw of the shader's noise generator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseDraw {
    /// The hash's four words (`pendubot_core::sim::pcg4d`).
    pub words: [u32; 4],
    /// The four standard normal numbers made of them, in f32.
    pub normals: [f32; 4],
}

/// The shader's noise for `seed` at the control instants `first..first + count` on
/// `channel` (the tests hold it against [`pendubot_core::sim::gaussians`]).
pub fn noise_on_gpu(
    gpu: &Gpu,
    seed: u32,
    first: u32,
    count: u32,
    channel: Channel,
) -> Result<Vec<NoiseDraw>, BatchError> {
    let pipeline = pipeline(gpu, "noise", Precision::F32)?;
    let runs = vec![RunGpu::zeroed(); count.max(1) as usize];
    let work = Work::<InF32> {
        cells: &[CellGpu::zeroed()],
        runs: &runs,
        plants: &[],
        memory_stride: 0,
    };
    let bound = bind(gpu, &pipeline, &work)?;
    let params = DispatchGpu {
        cell_count: count,
        step_begin: seed,
        step_end: first,
        memory_stride: channel as u32,
    };
    gpu.queue.write_buffer(&bound.uniform, 0, bytemuck::bytes_of(&params));
    let mut encoder = gpu
        .device
        .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("noise") });
    dispatch(&mut encoder, &pipeline, &bound, count);
    let runs = finish::<InF32>(gpu, &bound, encoder)?;
    Ok(runs
        .iter()
        .take(count as usize)
        .map(|r| NoiseDraw {
            words: r.flags,
            // Exact: the f32 shader's numbers, widened.
            normals: r.x.map(|v| v as f32),
        })
        .collect())
}
