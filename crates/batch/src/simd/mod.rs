//! The CPU batch with several cells in the lanes of the vector registers: the book's
//! ideal loop ([`Simulation::step`] on its ideal path) for the energy law (5.33),
//! Spong's PFL, the DFKI platform's Energy PFL or no swing-up law, and the LQR catch,
//! lane by lane with the same IEEE operations in the same order as the scalar step
//! (the fused multiply-adds fused in the lanes too, `sin_cos` from the C library per
//! lane at the same rare instants), so every lane's state is bit-identical to the
//! scalar step's, and so are the outcomes. Energy PFL's law (its catch, its kick) is
//! its scalar code, called lane by lane where a lane swings.
//!
//! The lanes are plain `[f64; N]` arrays worked on element by element inside functions
//! compiled for AVX2 + FMA or AVX-512, which LLVM vectorizes (ymm / zmm `vfmadd...pd`
//! in the release build). The cells of one group of lanes run in lockstep (the same
//! step, the same number of steps): the exact-trig instants and the hold's control
//! instants are the same for every lane. A lane that diverges is recorded and then
//! runs a cheap state (hanging at rest, no torque) unobserved until its group ends.
//!
//! Cells off the ideal path (a real plant: Coulomb friction, a rotor, sensors, a motor,
//! pulses, a model error) run the general path's RK4 in lanes ([`general`]): its stages
//! element by element, with the C library's `sin_cos` and `atan` per lane, and what is
//! stateful or rare (the control instants: sensors, supervisor, law, motor; the law at
//! each stage under continuous control; the supervisor after a step) as the scalar
//! step's own code on each lane's own simulation. Bit-identical too, for the same reasons.
//!
//! Not covered, so run by the scalar step instead: a group that mixes the two paths,
//! and a group whose cells differ in the step, the hold, the control period or (on the
//! ideal path) the swing-up law.

mod general;
mod lanes;
mod ops;

use general::GeneralLanes;
use lanes::{Lanes, SwingKind};

use super::{BALANCE_TOLERANCE, Outcome};
use pendubot_core::control::{Controller, Mode, SwingUp};
use pendubot_core::model::State;
use pendubot_core::scenario::Setup;
use pendubot_core::sim::Simulation;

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
            CpuLanes::Avx2 => AVX2_LANES,
            CpuLanes::Avx512 => AVX512_LANES,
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

/// One register per operation (4 lanes of AVX2, 8 of AVX-512): groups of two registers
/// (two independent chains) were no faster, measured, and with AVX-512 slower (spills).
const AVX2_LANES: usize = 4;
/// The scalar step's cells stepped in turn on one thread: one run's RK stages are a
/// single chain of dependent operations, and the core overlaps two chains better.
const SCALAR_IN_TURN: usize = 2;
const AVX512_LANES: usize = 8;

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

/// Whether the lanes run this simulation exactly as its own step would: the ideal path
/// with the energy law (whose model is the plant's), PFL, Energy PFL or no swing-up
/// law, not yet stepped. A trajectory law runs on the scalar step only.
fn lanes_can_run(sim: &Simulation) -> bool {
    sim.is_ideal()
        && match &sim.controller.swing {
            SwingUp::Energy | SwingUp::None => true,
            // Its torque on its own model, which must be the plant's for the lanes.
            SwingUp::Pfl(p) => p.params == sim.model.params,
            // The lanes call its scalar law, on the plant's terms as the scalar step does.
            SwingUp::PflEnergy(_) => true,
            SwingUp::Trajectory(_) => false,
        }
        && sim.controller.energy.params == sim.model.params
        && sim.steps() == 0
        && sim.diverged().is_none()
}

/// Whether the general lanes run this simulation exactly as its own step would: off
/// the ideal path, not yet stepped, with a law other than a trajectory's (which runs on
/// the scalar step only).
fn general_can_run(sim: &Simulation) -> bool {
    !sim.is_ideal()
        && !matches!(sim.controller.swing, SwingUp::Trajectory(_))
        && sim.steps() == 0
        && sim.diverged().is_none()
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
    let same_step = sims
        .iter()
        .all(|s| s.config.dt == first.config.dt && s.config.hold_steps == first.config.hold_steps);
    let law = SwingKind::of(&first.controller.swing);
    if !same_step {
        LanePath::Scalar
    } else if sims
        .iter()
        .all(|s| lanes_can_run(s) && SwingKind::of(&s.controller.swing) == law)
    {
        LanePath::Ideal
    } else if sims
        .iter()
        .all(|s| general_can_run(s) && s.control_period() == first.control_period())
    {
        LanePath::General
    } else {
        LanePath::Scalar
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
            CpuLanes::Avx2 => runs.extend(run_group::<AVX2_LANES>(lanes, sims, duration)),
            CpuLanes::Avx512 => runs.extend(run_group::<AVX512_LANES>(lanes, sims, duration)),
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

/// One group of at most `N` cells: in the ideal lanes if every one can run there and
/// they share the step, the hold and the swing-up law; in the general lanes if every
/// one is on the general path and they share the step, the hold and the control
/// period; else with the scalar step. A short group is padded with copies of its first
/// cell, whose runs are dropped.
fn run_group<const N: usize>(lanes: CpuLanes, sims: Vec<Simulation>, duration: f64) -> Vec<CellRun> {
    let Some(first) = sims.first() else {
        return Vec::new();
    };
    let path = path_of(&sims);
    if path == LanePath::Scalar {
        return run_scalar(sims, duration);
    }
    let steps = first.steps_until(duration);
    let (dt, hold) = (first.config.dt, first.config.hold_steps);
    let count = sims.len();
    let padded: [Simulation; N] = std::array::from_fn(|i| sims.get(i).unwrap_or(first).clone());
    let runs = match (path, lanes) {
        (LanePath::Ideal, CpuLanes::Avx2 | CpuLanes::Avx512) => {
            let mut group = Lanes::new(&padded);
            match lanes {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: `simulate_cells_with` runs a kind only where the CPU has its features.
                CpuLanes::Avx2 => unsafe { run_avx2(&mut group, steps, dt, hold) },
                #[cfg(target_arch = "x86_64")]
                // SAFETY: as above.
                CpuLanes::Avx512 => unsafe { run_avx512(&mut group, steps, dt, hold) },
                _ => return run_scalar(sims, duration),
            }
            group.finish(steps)
        }
        (LanePath::General, CpuLanes::Avx2 | CpuLanes::Avx512) => {
            let mut group = GeneralLanes::new(padded);
            match lanes {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: as above.
                CpuLanes::Avx2 => unsafe { run_general_avx2(&mut group, steps, dt) },
                #[cfg(target_arch = "x86_64")]
                // SAFETY: as above.
                CpuLanes::Avx512 => unsafe { run_general_avx512(&mut group, steps, dt) },
                _ => return run_scalar(sims, duration),
            }
            group.finish(steps)
        }
        _ => return run_scalar(sims, duration),
    };
    runs.into_iter().take(count).collect()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_avx2<const N: usize>(group: &mut Lanes<N>, steps: u64, dt: f64, hold: Option<u32>) {
    group.run(steps, dt, hold);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
fn run_avx512<const N: usize>(group: &mut Lanes<N>, steps: u64, dt: f64, hold: Option<u32>) {
    group.run(steps, dt, hold);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_general_avx2<const N: usize>(group: &mut GeneralLanes<N>, steps: u64, dt: f64) {
    group.run(steps, dt);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
fn run_general_avx512<const N: usize>(group: &mut GeneralLanes<N>, steps: u64, dt: f64) {
    group.run(steps, dt);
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
    fn the_lanes_take_the_ideal_loop_with_each_law_they_cover_and_nothing_else() {
        assert!(lanes_can_run(&simulation("book-sim", &[])));
        assert!(lanes_can_run(&simulation("pfl", &[])));
        assert!(lanes_can_run(&simulation("book-sim", &["swing.law=none"])));
        assert!(lanes_can_run(&simulation("dfki-pendubot", &[])));
        assert!(lanes_can_run(&simulation("dfki-energy-pfl", &[])));
        assert!(!lanes_can_run(&simulation(
            "dfki-energy-pfl",
            &["sensor.noise_dq1=0.01"]
        )));
        assert!(!lanes_can_run(&simulation("dfki-pendubot-friction", &[])));
        // PFL on a plant other than its model is off the ideal path.
        assert!(!lanes_can_run(&simulation("pfl", &["plant.scale.theta5=1.1"])));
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
            assert!(general_can_run(&sim) && !lanes_can_run(&sim), "{preset} {sets:?}");
            assert_eq!(path_of(&[sim.clone(), sim]), LanePath::General, "{preset} {sets:?}");
        }
        let ideal = simulation("book-sim", &[]);
        assert!(!general_can_run(&ideal));
        assert_eq!(path_of(&[ideal.clone(), ideal.clone()]), LanePath::Ideal);
        // Mixed paths, or general cells with different control periods: scalar.
        let real = simulation("dfki-pendubot-friction", &[]);
        assert_eq!(path_of(&[ideal, real.clone()]), LanePath::Scalar);
        let faster = simulation("dfki-pendubot-friction", &["sim.control_period=0.001"]);
        assert_eq!(path_of(&[real, faster]), LanePath::Scalar);
        // A stepped simulation is not started afresh by the lanes.
        let mut stepped = simulation("dfki-pendubot-friction", &[]);
        stepped.step().expect("a step");
        assert!(!general_can_run(&stepped));
    }
}
