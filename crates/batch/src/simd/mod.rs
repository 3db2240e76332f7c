//! The CPU batch with several cells in the lanes of the vector registers: the core's
//! one closed-loop step ([`pendubot_core::sim::step`]) over 4 lanes (AVX2 with FMA) or
//! 8 (AVX-512), the same IEEE operations in the same order in every lane as the scalar
//! step, so every lane's run is bit-identical to the scalar step's, and so are the
//! outcomes.
//!
//! The lanes are the vector registers themselves ([`Ymm`], [`Zmm`] in `registers.rs`),
//! stepped inside functions compiled for AVX2 + FMA or AVX-512, so that a lane
//! operation is an instruction on registers, not a loop over an array. A lane that
//! diverges stops (its state frozen) while the others go on.
//!
//! Not covered, so run by the scalar step instead: a group that mixes the ideal loop
//! and a real plant, and a group whose cells differ in the step or the control period.

use super::{BALANCE_TOLERANCE, Outcome};
use pendubot_core::control::{Controller, Mode, SupervisorLaw};
use pendubot_core::lane::Lane;
use pendubot_core::model::State;
use pendubot_core::scenario::Setup;
use pendubot_core::sim::{ClosedLoop, Simulation, step};

#[cfg(target_arch = "x86_64")]
mod registers;
#[cfg(target_arch = "x86_64")]
pub(crate) use registers::{Ymm, Zmm};
/// Elsewhere no kind of lanes is available ([`CpuLanes::is_available`]), and `f64`, one
/// lane of the scalar step, stands in for the registers' types.
#[cfg(not(target_arch = "x86_64"))]
pub(crate) type Ymm = f64;
#[cfg(not(target_arch = "x86_64"))]
pub(crate) type Zmm = f64;

/// How the CPU batch steps its cells (`basin --lanes`; every kind gives the same runs,
/// bit for bit).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum CpuLanes {
    /// The scalar step, one cell at a time (two in turn per thread).
    Scalar,
    /// 4 cells at once, in the 256-bit registers of AVX2 (with FMA).
    Avx2,
    /// 8 cells at once, in the 512-bit registers of AVX-512.
    Avx512,
}

impl CpuLanes {
    /// The widest kind this CPU runs: AVX-512, else AVX2 with FMA, else scalar.
    pub fn best() -> CpuLanes {
        #[cfg(target_arch = "x86_64")]
        {
            if Self::Avx512.is_available() {
                return CpuLanes::Avx512;
            }
            if Self::Avx2.is_available() {
                return CpuLanes::Avx2;
            }
        }
        CpuLanes::Scalar
    }

    /// Whether this CPU has the instructions the kind needs.
    pub fn is_available(self) -> bool {
        match self {
            CpuLanes::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            CpuLanes::Avx2 => std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma"),
            #[cfg(target_arch = "x86_64")]
            CpuLanes::Avx512 => {
                Self::Avx2.is_available()
                    && std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512dq")
                    && std::arch::is_x86_feature_detected!("avx512vl")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// Cells per group: the lanes', or the scalar step's two stepped in turn.
    pub fn width(self) -> usize {
        match self {
            CpuLanes::Scalar => SCALAR_IN_TURN,
            // One register per operation: two (two independent chains) are slower,
            // measured (spills).
            CpuLanes::Avx2 => Ymm::WIDTH,
            CpuLanes::Avx512 => Zmm::WIDTH,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            CpuLanes::Scalar => "scalar",
            CpuLanes::Avx2 => "AVX2",
            CpuLanes::Avx512 => "AVX-512",
        }
    }
}

/// The scalar step's cells stepped in turn on one thread: one run's RK stages are a
/// single chain of dependent operations, and the core overlaps two chains better.
const SCALAR_IN_TURN: usize = 2;

/// How a run ended: what [`Outcome`] needs, and the final state and step count, so that
/// a test can compare a lane with the scalar step bit for bit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellRun {
    /// The last state (before the divergent step, if the run diverged).
    pub state: State,
    /// Steps taken, the divergent one included.
    pub steps: u64,
    /// When the controller first switched to the balancer.
    pub switch_time: Option<f64>,
    /// The controller's mode at the end.
    pub mode: Mode,
    pub diverged: bool,
    pub peak_tau: f64,
    pub min_denominator: f64,
}

impl CellRun {
    /// The end of a scalar simulation.
    pub fn of(sim: &Simulation) -> CellRun {
        CellRun {
            state: sim.state(),
            steps: sim.steps(),
            switch_time: sim.switched().map(|(t, _)| t),
            mode: sim.controller.mode(),
            diverged: sim.diverged().is_some(),
            peak_tau: sim.peak_tau(),
            min_denominator: sim.min_denominator(),
        }
    }

    pub fn outcome(&self) -> Outcome {
        // The mode does not change once the run has diverged: it is the one it diverged in.
        let diverged_in = self.diverged.then_some(self.mode);
        let balanced = !self.diverged
            && self.mode == Mode::Balance
            && self.state.error_from_top().iter().all(|e| e.abs() < BALANCE_TOLERANCE);
        Outcome {
            switch_time: self.switch_time,
            balanced,
            diverged_in,
            peak_tau: self.peak_tau,
            min_denominator: self.min_denominator,
        }
    }
}

/// Whether the lanes run this simulation as its own step would: not yet stepped.
fn lanes_can_run(sim: &Simulation) -> bool {
    sim.steps() == 0 && sim.diverged().is_none()
}

/// Which path a group of cells takes through the CPU lanes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LanePath {
    /// The book's ideal loop in lanes.
    Ideal,
    /// The general path (a real plant) in lanes.
    General,
    /// One cell at a time with the scalar step.
    Scalar,
}

/// The path of one group (see [`run_group`]).
fn path_of(sims: &[Simulation]) -> LanePath {
    let Some(first) = sims.first() else {
        return LanePath::Scalar;
    };
    let same = sims.iter().all(|s| {
        lanes_can_run(s)
            && s.config.dt == first.config.dt
            && s.control_period() == first.control_period()
            && s.is_ideal() == first.is_ideal()
    });
    match (same, first.is_ideal()) {
        (false, _) => LanePath::Scalar,
        (true, true) => LanePath::Ideal,
        (true, false) => LanePath::General,
    }
}

/// The path each group of `setups` takes with `lanes` (the groups as
/// [`simulate_cells_with`] forms them), so that a test can tell that the lanes ran.
pub fn group_paths(lanes: CpuLanes, setups: &[Setup]) -> Vec<LanePath> {
    let lanes = if lanes.is_available() { lanes } else { CpuLanes::Scalar };
    setups
        .chunks(lanes.width())
        .map(|group| match lanes {
            CpuLanes::Scalar => LanePath::Scalar,
            _ => path_of(&group.iter().map(Setup::simulation).collect::<Vec<_>>()),
        })
        .collect()
}

/// Runs the setups to `duration`, `lanes` cells at a time where they can (see the
/// module), one by one with the scalar step where they cannot. The runs are in the
/// order of `setups`.
pub fn simulate_cells_with(lanes: CpuLanes, setups: &[Setup], duration: f64) -> Vec<CellRun> {
    let lanes = if lanes.is_available() { lanes } else { CpuLanes::Scalar };
    let mut runs = Vec::with_capacity(setups.len());
    for group in setups.chunks(lanes.width()) {
        let sims: Vec<Simulation> = group.iter().map(Setup::simulation).collect();
        match lanes {
            CpuLanes::Scalar => runs.extend(run_scalar(sims, duration)),
            CpuLanes::Avx2 => runs.extend(run_group::<Ymm>(sims, duration)),
            CpuLanes::Avx512 => runs.extend(run_group::<Zmm>(sims, duration)),
        }
    }
    runs
}

/// The scalar step's runs, two in turn (as the scalar batch runs them).
fn run_scalar(mut sims: Vec<Simulation>, duration: f64) -> Vec<CellRun> {
    for pair in sims.chunks_mut(SCALAR_IN_TURN) {
        super::cpu::run_in_turn(pair, duration);
    }
    sims.iter().map(CellRun::of).collect()
}

/// A group of lanes and their supervisors.
pub(crate) struct Group<L: Lane> {
    pub(crate) run: ClosedLoop<L>,
    pub(crate) law: SupervisorLaw<L>,
    /// The book's ideal loop in every lane.
    pub(crate) ideal: bool,
}

impl<L: GroupLanes> Group<L> {
    /// The group of `sims` (exactly [`Lane::WIDTH`], of one step, control period and
    /// path); None also where the CPU lacks the lanes' instructions.
    pub(crate) fn of(sims: &[Simulation]) -> Option<Self> {
        if !L::KIND.is_available() {
            return None;
        }
        let loops: Vec<&ClosedLoop<f64>> = sims.iter().map(Simulation::closed_loop).collect();
        Some(Group {
            run: ClosedLoop::gather(&loops)?,
            law: SupervisorLaw::new(sims.iter().map(|s| s.controller.clone()).collect())?,
            ideal: sims.first()?.is_ideal(),
        })
    }

    /// Lane `i`'s run as it stands.
    pub(crate) fn cell_run(&self, i: usize) -> CellRun {
        let lane = &self.run.lanes()[i];
        CellRun {
            state: self.run.x.state(i),
            steps: self.run.steps(i),
            switch_time: lane.switched.map(|(t, _)| t),
            mode: self.law.supervisors[i].mode(),
            diverged: lane.diverged.is_some(),
            peak_tau: self.run.tally.peak_tau.lane(i),
            min_denominator: self.run.tally.min_denominator.lane(i),
        }
    }

    /// `steps` steps of every running lane, compiled for the CPU's lanes.
    pub(crate) fn run(&mut self, steps: u64) {
        L::run(self, steps);
    }
}

/// A lane type of the batch: the kind of lanes it needs, and the step compiled for it.
pub(crate) trait GroupLanes: Lane {
    /// The CPU's lanes the type runs in.
    const KIND: CpuLanes;
    /// `steps` steps of every running lane of `group`.
    fn run(group: &mut Group<Self>, steps: u64);
}

#[cfg(target_arch = "x86_64")]
impl GroupLanes for Ymm {
    const KIND: CpuLanes = CpuLanes::Avx2;
    fn run(group: &mut Group<Self>, steps: u64) {
        // SAFETY: a group exists only where the CPU has its kind (`Group::of`).
        unsafe { run_avx2(group, steps) }
    }
}

#[cfg(target_arch = "x86_64")]
impl GroupLanes for Zmm {
    const KIND: CpuLanes = CpuLanes::Avx512;
    fn run(group: &mut Group<Self>, steps: u64) {
        // SAFETY: as above.
        unsafe { run_avx512(group, steps) }
    }
}

#[cfg(not(target_arch = "x86_64"))]
impl GroupLanes for f64 {
    const KIND: CpuLanes = CpuLanes::Scalar;
    fn run(group: &mut Group<Self>, steps: u64) {
        run_lanes(group, steps)
    }
}

/// One group of at most [`Lane::WIDTH`] cells: in the lanes if they share the step, the
/// control period and the path (ideal or real); else with the scalar step. A short group
/// is padded with copies of its first cell, whose runs are dropped.
fn run_group<L: GroupLanes>(sims: Vec<Simulation>, duration: f64) -> Vec<CellRun> {
    let Some(first) = sims.first() else {
        return Vec::new();
    };
    if path_of(&sims) == LanePath::Scalar {
        return run_scalar(sims, duration);
    }
    let steps = first.steps_until(duration);
    let count = sims.len();
    let padded: Vec<Simulation> = (0..L::WIDTH).map(|i| sims.get(i).unwrap_or(first).clone()).collect();
    let Some(mut group) = Group::<L>::of(&padded) else {
        return run_scalar(sims, duration);
    };
    group.run(steps);
    (0..count).map(|i| group.cell_run(i)).collect()
}

/// The steps, the path chosen once (the ideal loop compiled without the effects it
/// lacks).
#[inline(always)]
fn run_lanes<L: GroupLanes>(group: &mut Group<L>, steps: u64) {
    if group.ideal {
        for _ in 0..steps {
            step::<_, _, false>(&mut group.run, &mut group.law);
        }
    } else {
        for _ in 0..steps {
            step::<_, _, true>(&mut group.run, &mut group.law);
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_avx2<L: GroupLanes>(group: &mut Group<L>, steps: u64) {
    run_lanes(group, steps);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
fn run_avx512<L: GroupLanes>(group: &mut Group<L>, steps: u64) {
    run_lanes(group, steps);
}

#[cfg(test)]
mod tests {
    use super::*;
    use pendubot_core::scenario::Scenario;

    fn simulation(preset: &str, sets: &[&str]) -> Simulation {
        let mut s = Scenario::preset(preset).expect("preset");
        for kv in sets {
            s.set(kv).expect("set");
        }
        s.setup().expect("setup").simulation()
    }

    #[test]
    fn the_general_lanes_take_every_cell_off_the_ideal_path() {
        for (preset, sets) in [
            ("dfki-pendubot-friction", &[][..]),
            ("pfl", &["plant.scale.theta5=1.1"][..]),
            ("book-sim", &["friction.coulomb_elbow=0.01"][..]),
            ("book-sim", &["actuator.response=0.5"][..]),
            ("dfki-energy-pfl", &["sensor.noise_q1=0.001"][..]),
        ] {
            let sim = simulation(preset, sets);
            assert!(!sim.is_ideal(), "{preset} {sets:?}");
            assert_eq!(path_of(&[sim.clone(), sim]), LanePath::General, "{preset} {sets:?}");
        }
        let ideal = simulation("book-sim", &[]);
        assert_eq!(path_of(&[ideal.clone(), ideal.clone()]), LanePath::Ideal);
        // Mixed paths, or general cells with different control periods: scalar.
        let real = simulation("dfki-pendubot-friction", &[]);
        assert_eq!(path_of(&[ideal, real.clone()]), LanePath::Scalar);
        let faster = simulation("dfki-pendubot-friction", &["sim.control_period=0.001"]);
        assert_eq!(path_of(&[real, faster]), LanePath::Scalar);
        // A stepped simulation is not started afresh by the lanes.
        let mut stepped = simulation("dfki-pendubot-friction", &[]);
        stepped.step().expect("a step");
        assert!(!lanes_can_run(&stepped));
    }
}
