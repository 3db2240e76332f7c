//! Running a protocol: every run's setup from the user's scenario, the protocol's
//! nominal keys and the run's perturbation; the runs in parallel on the core
//! simulator (rayon, as the CPU maps), each judged by the success test.

use rayon::prelude::*;

#[cfg(feature = "gpu")]
use super::SuccessKind;
use super::{Judge, Perturbation, Physical, Protocol, PulseDraw, RobustnessError, Target};
#[cfg(feature = "gpu")]
use crate::{GpuBatchOptions, JudgeBox, Precision, run_gpu_judged};
use pendubot_core::cancel::Stop;
use pendubot_core::scenario::{
    ActuatorSection, InertiaAbout, JointWord, Key, PulseSection, Scenario, ScenarioError, Setup,
};
use pendubot_core::sim::{pcg4d, uniform};
#[cfg(feature = "gpu")]
use pendubot_gpu::Gpu;

/// One run of a protocol: which criterion, sweep, level and repetition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSpec {
    pub criterion: usize,
    /// The sweep within the criterion (0 for pulses).
    pub sweep: usize,
    pub level: u32,
    /// The level's value (for pulses, 0).
    pub value: f64,
    pub repetition: u32,
}

/// What a run gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunRecord {
    pub spec: RunSpec,
    pub success: bool,
    /// The first time a state was within the success test's tolerances.
    pub swing_up_time: Option<f64>,
    /// The largest |torque| the motor applied until the run was judged (under `any`,
    /// a run ends at its first success).
    pub peak_torque: f64,
}

/// The nominal model's physical description, inertias about the joints (as the DFKI
/// platform gives them): what a physical sweep scales.
#[derive(Debug, Clone, Copy, PartialEq)]
struct JointModel {
    m1: f64,
    m2: f64,
    l1: f64,
    r1: f64,
    r2: f64,
    i1: f64,
    i2: f64,
}

impl JointModel {
    /// From the scenario's `[params]`, when it is in physical form.
    fn of(s: &Scenario) -> Option<JointModel> {
        let p = &s.params;
        let (m1, m2, l1, r1, r2) = (p.m1?, p.m2?, p.l1?, p.lc1?, p.lc2?);
        let (i1, i2) = match p.inertia_about {
            InertiaAbout::Joint => (p.i1?, p.i2?),
            InertiaAbout::Com => (p.i1? + m1 * r1 * r1, p.i2? + m2 * r2 * r2),
        };
        Some(JointModel {
            m1,
            m2,
            l1,
            r1,
            r2,
            i1,
            i2,
        })
    }

    fn scaled(mut self, which: Physical, factor: f64) -> JointModel {
        let v = match which {
            Physical::M1 => &mut self.m1,
            Physical::M2 => &mut self.m2,
            Physical::L1 => &mut self.l1,
            Physical::R1 => &mut self.r1,
            Physical::R2 => &mut self.r2,
            Physical::I1 => &mut self.i1,
            Physical::I2 => &mut self.i2,
        };
        *v *= factor;
        self
    }

    /// The DFKI equations' mass matrix and gravity in the five thetas (docs/physics.md,
    /// "The DFKI pendubot"): the inertias about the joints are kept as they are,
    /// whatever the masses and centres, as the platform's simulator keeps them.
    fn thetas(&self) -> [f64; 5] {
        let JointModel {
            m1,
            m2,
            l1,
            r1,
            r2,
            i1,
            i2,
        } = *self;
        [i1 + m2 * l1 * l1, i2, m2 * l1 * r2, m1 * r1 + m2 * l1, m2 * r2]
    }
}

/// The sections of a scenario the protocol sets on every run (see [`Engine::new`]):
/// the plant, its friction, sensors and motor, the disturbances, the start and the
/// step. The controller's own keys (gains, laws, switching, balancer) and its torque
/// limit (lowered to the protocol's) stay the scenario's.
const PROTOCOL_SECTIONS: [&str; 8] = [
    "params.",
    "plant.",
    "friction.",
    "sensor.",
    "actuator.",
    "disturbance.",
    "initial.",
    "sim.",
];

/// Whether every run of a protocol sets `key` itself, whatever the scenario says.
pub fn protocol_owns(key: Key) -> bool {
    key != Key::ActuatorTorqueLimit && PROTOCOL_SECTIONS.iter().any(|s| key.name().starts_with(s))
}

/// A protocol bound to a controller's scenario: the nominal scenario, and every run
/// of the protocol from it.
#[derive(Debug, Clone)]
pub struct Engine {
    protocol: Protocol,
    nominal: Scenario,
    seed: u32,
    joints: Option<JointModel>,
    /// The token the runs poll: the process's unless [`Engine::stopped_by`] gave one.
    stop: Stop,
}

/// Runs per task of the thread pool: a queue for one group of lanes, long enough that
/// its lanes are rarely idle while the last runs end.
const RUNS_PER_TASK: usize = 48;

/// Steps between two looks at the stop token within a run.
const CANCEL_POLL: u64 = 1 << 13;

const PLANT_THETAS: [Key; 5] = [
    Key::PlantTheta1,
    Key::PlantTheta2,
    Key::PlantTheta3,
    Key::PlantTheta4,
    Key::PlantTheta5,
];

impl Engine {
    /// The protocol on `scenario` (the controller: its gains, laws, switching): its
    /// plant, sensor, motor, start and step sections replaced by the protocol's
    /// nominal keys, the step, hold and horizon set, the torque limit lowered to the
    /// protocol's; checked to be valid.
    pub fn new(protocol: Protocol, scenario: &Scenario, seed: u32) -> Result<Engine, RobustnessError> {
        let nominal_error = |error| RobustnessError::Nominal {
            protocol: protocol.name.clone(),
            error: Box::new(error),
        };
        // The protocol owns the plant, its sensors and motor, the start and the step:
        // those sections start from their defaults (book-sim's), so that nothing of
        // the scenario's own plant is left under the protocol's. The controller (its
        // model comes from the nominal keys), its gains, laws, switching and torque
        // limit stay the scenario's.
        let mut nominal = Scenario {
            params: Default::default(),
            plant: Default::default(),
            friction: Default::default(),
            sensor: Default::default(),
            actuator: ActuatorSection {
                torque_limit: scenario.actuator.torque_limit,
                ..Default::default()
            },
            disturbance: Default::default(),
            initial: Default::default(),
            sim: Default::default(),
            ..scenario.clone()
        };
        for (assignment, _) in &protocol.nominal {
            nominal.set(assignment).map_err(nominal_error)?;
        }
        let number = |s: &mut Scenario, key: Key, v: f64| {
            s.set_number(key, v).map_err(|error| ScenarioError::Value {
                key,
                value: v.to_string(),
                error,
            })
        };
        let limit = nominal.actuator.torque_limit;
        if let Some(cap) = protocol.torque_limit
            && (limit <= 0.0 || limit > cap)
        {
            number(&mut nominal, Key::ActuatorTorqueLimit, cap).map_err(nominal_error)?;
        }
        number(&mut nominal, Key::SimDt, protocol.dt).map_err(nominal_error)?;
        let period = if protocol.hold { protocol.dt } else { 0.0 };
        number(&mut nominal, Key::SimControlPeriod, period).map_err(nominal_error)?;
        number(&mut nominal, Key::SimDuration, protocol.horizon).map_err(nominal_error)?;
        nominal.setup().map_err(nominal_error)?;
        let joints = JointModel::of(&nominal);
        let needs_joints = protocol
            .criteria
            .iter()
            .flat_map(|c| c.sweeps())
            .any(|s| matches!(s.target, Target::Physical(_)));
        if needs_joints && joints.is_none() {
            return Err(nominal_error(ScenarioError::Invalid {
                key: "params".to_string(),
                message:
                    "a physical sweep needs the controller's model in physical form (m1, m2, l1, l2, lc1, lc2, i1, i2)"
                        .to_string(),
            }));
        }
        Ok(Engine {
            protocol,
            nominal,
            seed,
            joints,
            stop: Stop::process().clone(),
        })
    }

    /// The engine with its runs ended by `stop` (a background job's token) instead of
    /// the process's: within a few thousand steps, with [`RobustnessError::Interrupted`].
    pub fn stopped_by(self, stop: Stop) -> Engine {
        Engine { stop, ..self }
    }

    /// Whether a stop was asked for.
    pub(crate) fn stopped(&self) -> bool {
        self.stop.is_stopped()
    }

    pub fn protocol(&self) -> &Protocol {
        &self.protocol
    }

    /// The scenario every run starts from.
    pub fn nominal(&self) -> &Scenario {
        &self.nominal
    }

    /// Every run, criterion by criterion, sweep by sweep, level by level.
    pub fn specs(&self) -> Vec<RunSpec> {
        let mut specs = Vec::with_capacity(self.protocol.runs());
        for (c, criterion) in self.protocol.criteria.iter().enumerate() {
            let reps = criterion.repetitions;
            match &criterion.perturbation {
                Perturbation::Sweeps(sweeps) => {
                    for (s, sweep) in sweeps.iter().enumerate() {
                        for level in 0..sweep.levels {
                            for repetition in 0..reps {
                                specs.push(RunSpec {
                                    criterion: c,
                                    sweep: s,
                                    level,
                                    value: sweep.value(level),
                                    repetition,
                                });
                            }
                        }
                    }
                }
                Perturbation::Pulses(_) => specs.extend((0..reps).map(|repetition| RunSpec {
                    criterion: c,
                    sweep: 0,
                    level: 0,
                    value: 0.0,
                    repetition,
                })),
            }
        }
        specs
    }

    /// The seed of a run's noise and pulses, from the protocol's seed and the run.
    pub(crate) fn run_seed(&self, spec: &RunSpec) -> u32 {
        let which = ((spec.criterion as u32) << 16) | (spec.sweep as u32 & 0xffff);
        pcg4d([self.seed, which, spec.level, spec.repetition])[0]
    }

    /// A run's scenario: the nominal one with the run's perturbation and seed.
    pub(crate) fn scenario(&self, spec: &RunSpec) -> Result<Scenario, RobustnessError> {
        let criterion = &self.protocol.criteria[spec.criterion];
        let mut s = self.nominal.clone();
        let seed = self.run_seed(spec);
        let set = |s: &mut Scenario, key: Key, v: f64| {
            s.set_number(key, v).map_err(|error| ScenarioError::Value {
                key,
                value: v.to_string(),
                error,
            })
        };
        let applied = (|| -> Result<(), ScenarioError> {
            set(&mut s, Key::PlantSeed, f64::from(seed))?;
            match &criterion.perturbation {
                Perturbation::Sweeps(sweeps) => {
                    let sweep = &sweeps[spec.sweep];
                    for (key, value) in &sweep.set {
                        key.set(&mut s, value.clone()).map_err(|error| ScenarioError::Value {
                            key: *key,
                            value: format!("{value:?}"),
                            error,
                        })?;
                    }
                    match &sweep.target {
                        Target::Keys(keys) => {
                            for &key in keys {
                                set(&mut s, key, spec.value)?;
                            }
                        }
                        Target::Physical(which) => {
                            if let Some(joints) = self.joints {
                                let theta = joints.scaled(*which, spec.value).thetas();
                                for (key, t) in PLANT_THETAS.into_iter().zip(theta) {
                                    set(&mut s, key, t)?;
                                }
                            }
                        }
                    }
                }
                Perturbation::Pulses(draw) => s.disturbance.pulse = pulses(draw, seed),
            }
            Ok(())
        })();
        applied.map_err(|error| self.run_error(spec, error))?;
        Ok(s)
    }

    /// A run's setup, validated.
    pub fn setup(&self, spec: &RunSpec) -> Result<Setup, RobustnessError> {
        self.scenario(spec)?
            .setup()
            .map_err(|error| self.run_error(spec, error))
    }

    fn run_error(&self, spec: &RunSpec, error: ScenarioError) -> RobustnessError {
        let criterion = &self.protocol.criteria[spec.criterion];
        RobustnessError::Run {
            protocol: self.protocol.name.clone(),
            criterion: criterion.name.clone(),
            sweep: criterion
                .sweeps()
                .get(spec.sweep)
                .map_or("pulses".to_string(), |s| s.label.clone()),
            level: spec.level,
            value: spec.value,
            error: Box::new(error),
        }
    }

    /// Runs one setup to the horizon (or its verdict), judged by the success test.
    pub(crate) fn judge(&self, spec: RunSpec, setup: &Setup) -> RunRecord {
        self.judge_in_turn(&[spec], &[setup])[0]
    }

    /// One run's simulation, judged (as [`Self::judge`]).
    pub(crate) fn judge_alone(&self, spec: RunSpec, sim: &pendubot_core::sim::Simulation) -> RunRecord {
        self.judge_sims(&[spec], vec![sim.clone()])[0]
    }

    /// Runs several setups on this thread, a step of each in turn (one run's RK stages
    /// are a single chain of dependent operations, and the core overlaps two chains
    /// better, as the CPU maps do); each run is the same as alone.
    fn judge_in_turn(&self, specs: &[RunSpec], setups: &[&Setup]) -> Vec<RunRecord> {
        self.judge_sims(specs, setups.iter().map(|s| s.simulation()).collect())
    }

    /// [`Self::judge_in_turn`] on the runs' simulations.
    fn judge_sims(&self, specs: &[RunSpec], sims: Vec<pendubot_core::sim::Simulation>) -> Vec<RunRecord> {
        struct Run {
            sim: pendubot_core::sim::Simulation,
            judge: Judge,
            diverged: bool,
            done: bool,
        }
        let mut runs: Vec<Run> = sims
            .into_iter()
            .map(|sim| {
                let mut judge = Judge::new(self.protocol.success);
                let done = judge.observe(sim.time(), &sim.state());
                Run {
                    sim,
                    judge,
                    diverged: false,
                    done,
                }
            })
            .collect();
        for step in 0..self.protocol.steps() {
            // A stop request ends long runs early; the batch then reports it.
            if step % CANCEL_POLL == 0 && self.stop.is_stopped() {
                break;
            }
            let mut stepping = false;
            for run in runs.iter_mut().filter(|r| !r.done) {
                stepping = true;
                if run.sim.step().is_err() {
                    run.diverged = true;
                    run.done = true;
                } else if run.judge.observe(run.sim.time(), &run.sim.state()) {
                    run.done = true;
                }
            }
            if !stepping {
                break;
            }
        }
        specs
            .iter()
            .zip(&runs)
            .map(|(&spec, run)| RunRecord {
                spec,
                success: run.judge.success(run.diverged),
                swing_up_time: run.judge.first_inside,
                peak_torque: run.sim.peak_tau(),
            })
            .collect()
    }

    /// One run: its setup, simulated and judged.
    pub fn run_one(&self, spec: RunSpec) -> Result<RunRecord, RobustnessError> {
        Ok(self.judge(spec, &self.setup(&spec)?))
    }

    /// The setups of `specs` (one batch of runs: they are built as the runs need
    /// them, never all at once).
    fn setups(&self, specs: &[RunSpec]) -> Result<Vec<Setup>, RobustnessError> {
        specs.par_iter().map(|spec| self.setup(spec)).collect()
    }

    /// Builds the setup of every level's first repetition of `specs`, so that a bad
    /// level is reported before any run.
    fn check_levels(&self, specs: &[RunSpec]) -> Result<(), RobustnessError> {
        specs
            .par_iter()
            .filter(|spec| spec.repetition == 0)
            .try_for_each(|spec| self.setup(spec).map(drop))
    }

    /// Every run, on all cores; `progress` gets each batch of records as it finishes
    /// and may stop the runs by returning an error. The records come in the order of
    /// [`Self::specs`].
    pub fn run_cpu(
        &self,
        progress: &mut dyn FnMut(&[RunRecord]) -> Result<(), RobustnessError>,
    ) -> Result<Vec<RunRecord>, RobustnessError> {
        self.run_cpu_specs(&self.specs(), progress)
    }

    /// The runs `specs` (some of [`Self::specs`]), as [`Self::run_cpu`] runs them all.
    pub fn run_cpu_specs(
        &self,
        specs: &[RunSpec],
        progress: &mut dyn FnMut(&[RunRecord]) -> Result<(), RobustnessError>,
    ) -> Result<Vec<RunRecord>, RobustnessError> {
        self.check_levels(specs)?;
        let mut records = Vec::with_capacity(specs.len());
        // Batches of a few runs per thread, so that the bar moves and a signal is seen;
        // each thread's runs go through its lanes, refilled as runs end.
        let lanes = crate::simd::CpuLanes::best();
        let per_batch = (rayon::current_num_threads() * RUNS_PER_TASK).max(1);
        for specs in specs.chunks(per_batch) {
            let setups = self.setups(specs)?;
            let batch: Vec<RunRecord> = specs
                .par_chunks(RUNS_PER_TASK)
                .zip(setups.par_chunks(RUNS_PER_TASK))
                .flat_map_iter(|(specs, setups)| {
                    let setups: Vec<&Setup> = setups.iter().collect();
                    self.judge_in_lanes(lanes, specs, &setups)
                })
                .collect();
            self.stop.check().map_err(RobustnessError::Interrupted)?;
            progress(&batch)?;
            records.extend(batch);
        }
        Ok(records)
    }

    /// Every run on the GPU batch (`shaders/batch.wgsl`, in `precision`), judged in the
    /// shader at every step by the success test, as [`Self::run_cpu`] judges them;
    /// `progress` as there. The records come in the order of [`Self::specs`]. In f32 a
    /// run that swings up late, after many swings, may go the other way than in f64:
    /// for the dfki-pendubot gains every run of dfki-v1 and dfki-v2 agrees; for the
    /// peer's Energy PFL, which swings up slowly, 36 of dfki-v1's 672 runs differ
    /// (lavapipe). In f64 ([`Precision::F64`], where the adapter has `SHADER_F64`) the
    /// shader follows the CPU to round-off: every run of dfki-v1 and dfki-v2 agrees,
    /// for the peer's law too, at the same step (lavapipe).
    #[cfg(feature = "gpu")]
    pub fn run_gpu(
        &self,
        gpu: &Gpu,
        precision: Precision,
        progress: &mut dyn FnMut(&[RunRecord]) -> Result<(), RobustnessError>,
    ) -> Result<Vec<RunRecord>, RobustnessError> {
        let specs = self.specs();
        self.check_levels(&specs)?;
        let success = self.protocol.success;
        let judge = JudgeBox {
            tolerance: success.tolerance,
            stop_inside: success.kind == SuccessKind::Any,
        };
        let mut records = Vec::with_capacity(specs.len());
        // Pieces of the runs, so that the bar moves and a signal is seen between them.
        for specs in specs.chunks(GPU_PIECE) {
            self.stop.check().map_err(RobustnessError::Interrupted)?;
            let setups = self.setups(specs)?;
            let runs = run_gpu_judged(
                gpu,
                &setups,
                judge,
                GpuBatchOptions {
                    precision,
                    ..GpuBatchOptions::default()
                },
                &mut |_| Ok(()),
                &self.stop,
            )?;
            let batch: Vec<RunRecord> = specs
                .iter()
                .zip(&runs)
                .map(|(&spec, run)| RunRecord {
                    spec,
                    success: match success.kind {
                        SuccessKind::Any => run.first_inside.is_some(),
                        SuccessKind::Final => !run.diverged && run.last_inside,
                    },
                    swing_up_time: run.first_inside,
                    peak_torque: run.peak_tau,
                })
                .collect();
            progress(&batch)?;
            records.extend(batch);
        }
        Ok(records)
    }
}

/// Runs of a protocol on the GPU at a time: a whole dfki-v1 in one piece (lavapipe
/// runs the invocations on all cores only when there are many).
#[cfg(feature = "gpu")]
const GPU_PIECE: usize = 1024;

/// A run's random pulses (see [`PulseDraw`]), drawn from `seed`.
pub fn pulses(draw: &PulseDraw, seed: u32) -> Vec<PulseSection> {
    let n = 2 * draw.per_joint as usize;
    // Four uniforms per pulse: its slack, its place in the shuffle, width and amplitude.
    let u: Vec<[f64; 4]> = (0..n as u32)
        .map(|i| pcg4d([seed, i, 0x7075_6c73, 0]).map(uniform))
        .collect();
    let mut centres = Vec::with_capacity(n);
    let mut t = 0.0;
    for ui in &u {
        t += draw.spacing + ui[0] * draw.slack;
        centres.push(t);
    }
    // Shuffle the centres between the joints (Fisher-Yates).
    for i in (1..n).rev() {
        let j = ((u[i][1] * (i + 1) as f64) as usize).min(i);
        centres.swap(i, j);
    }
    let [w0, w1] = draw.width;
    let [a0, a1] = draw.amplitude;
    centres
        .iter()
        .zip(&u)
        .enumerate()
        .map(|(i, (&t, ui))| {
            // A signed magnitude uniform in [a0, a1]: the DFKI draw's
            // uniform(-(a1 - a0), a1 - a0) + a0 sign.
            let signed = (2.0 * ui[3] - 1.0) * (a1 - a0);
            PulseSection {
                joint: if i < draw.per_joint as usize {
                    JointWord::Shoulder
                } else {
                    JointWord::Elbow
                },
                t,
                width: w0 + ui[2] * (w1 - w0),
                amplitude: signed + a0 * if signed < 0.0 { -1.0 } else { 1.0 },
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pulses_are_spaced_and_in_their_ranges() {
        let draw = PulseDraw {
            per_joint: 3,
            spacing: 1.0,
            slack: 0.5,
            width: [0.05, 0.1],
            amplitude: [0.5, 5.0],
        };
        for seed in 0..50 {
            let p = pulses(&draw, seed);
            assert_eq!(p.len(), 6);
            assert_eq!(p.iter().filter(|p| p.joint == JointWord::Shoulder).count(), 3);
            let mut t: Vec<f64> = p.iter().map(|p| p.t).collect();
            t.sort_by(f64::total_cmp);
            assert!(t[0] >= 1.0 && t[0] <= 1.5, "{t:?}");
            for w in t.windows(2) {
                assert!(w[1] - w[0] >= 1.0 && w[1] - w[0] <= 1.5, "{t:?}");
            }
            for p in &p {
                assert!((0.05..=0.1).contains(&p.width));
                assert!((0.5..=5.0).contains(&p.amplitude.abs()), "{}", p.amplitude);
            }
            assert_eq!(p, pulses(&draw, seed));
        }
        assert_ne!(pulses(&draw, 1), pulses(&draw, 2));
    }
}
