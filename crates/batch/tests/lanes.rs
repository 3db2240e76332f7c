//! The CPU batch in vector lanes against the scalar step, bit for bit: the final state,
//! the step count, the switch time, the mode, the divergence flag, the peak torque and
//! the smallest denominator of every cell, with a check that each group really ran in
//! the lanes it should. The ideal loop: start and gain maps of book-sim (continuous
//! feedback, no limit, a switch for good), dfki-pendubot (a 500 Hz hold, a 6 N m limit,
//! a lost rule that swings up again), PFL, no swing-up law and the DFKI entry's Energy
//! PFL. The general path (a real plant): each effect alone and all of them at once.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use pendubot_batch::{
    Axis, CellRun, CellSetups, CpuLanes, LanePath, MapSpec, group_paths, run_cpu, run_cpu_cells_with,
    simulate_cells_with,
};
use pendubot_core::cancel::Stop;
use pendubot_core::control::Mode;
use pendubot_core::scenario::Scenario;

#[path = "../../../benches/common/real_plant.rs"]
mod real_plant;

fn spec(x: &str, y: &str, n: usize, duration: f64) -> MapSpec {
    MapSpec {
        x: Axis::parse(x).expect("x axis"),
        y: Axis::parse(y).expect("y axis"),
        width: n,
        height: n,
        duration,
    }
}

const START: (&str, &str) = ("initial.q1:-3.1416:3.1416", "initial.q2:-3.1416:3.1416");
const GAINS: (&str, &str) = ("gains.ke:1:40", "gains.kd:0.1:2");
const DFKI_GAINS: (&str, &str) = ("gains.ke:0.01:0.5", "gains.kd:0.05:1");

/// Every field of a run as bits, so that NaN and -0.0 compare too.
fn bits(r: &CellRun) -> ([u64; 4], u64, Option<u64>, Mode, bool, u64, u64) {
    (
        r.state.to_array().map(f64::to_bits),
        r.steps,
        r.switch_time.map(f64::to_bits),
        r.mode,
        r.diverged,
        r.peak_tau.to_bits(),
        r.min_denominator.to_bits(),
    )
}

/// What happened across a map, to show that the comparison covered each path.
#[derive(Debug, Default)]
struct Seen {
    switched: usize,
    balanced: usize,
    diverged: usize,
    diverged_in_balance: usize,
    saturated: usize,
    swinging_at_end: usize,
    /// Caught, then swinging again (the lost rule).
    fell_back: usize,
    /// Some stage's energy-law denominator was recorded.
    denominators: usize,
}

/// Runs the map's cells scalar and in each kind of lanes this CPU has, asserts that
/// every group took the ideal lanes and every cell's run is the same to the bit, and
/// says what the cells did.
fn compare(preset: &str, spec: &MapSpec) -> Seen {
    compare_scenario(preset, &Scenario::preset(preset).expect("preset"), spec)
}

/// [`compare`] for any scenario, named `preset` in the messages.
fn compare_scenario(preset: &str, scenario: &Scenario, spec: &MapSpec) -> Seen {
    compare_on(LanePath::Ideal, preset, scenario, spec)
}

/// [`compare_scenario`] for cells that all take `path`.
fn compare_on(path: LanePath, name: &str, scenario: &Scenario, spec: &MapSpec) -> Seen {
    let mut cells = CellSetups::new(scenario, spec).expect("valid map");
    let setups = cells.setups(0..spec.cells()).expect("setups");
    let scalar = simulate_cells_with(CpuLanes::Scalar, &setups, spec.duration);
    let kinds: Vec<CpuLanes> = [CpuLanes::Avx2, CpuLanes::Avx512]
        .into_iter()
        .filter(|k| k.is_available())
        .collect();
    assert!(
        !kinds.is_empty(),
        "this CPU has neither AVX2 with FMA nor AVX-512: nothing to compare"
    );
    for kind in kinds {
        let paths = group_paths(kind, &setups);
        assert!(
            paths.iter().all(|p| *p == path),
            "{name}, {}: not every group takes the {path:?} lanes: {paths:?}",
            kind.as_str()
        );
        let lanes = simulate_cells_with(kind, &setups, spec.duration);
        assert_eq!(lanes.len(), scalar.len());
        for (i, (a, b)) in scalar.iter().zip(&lanes).enumerate() {
            assert_eq!(
                bits(a),
                bits(b),
                "{name}, {}, cell {i}: scalar {a:?}, lanes {b:?}",
                kind.as_str()
            );
        }
    }
    let limit = setups[0].config.torque_limit;
    let mut seen = Seen::default();
    for r in &scalar {
        let o = r.outcome();
        seen.switched += usize::from(r.switch_time.is_some());
        seen.balanced += usize::from(o.balanced);
        seen.diverged += usize::from(r.diverged);
        seen.diverged_in_balance += usize::from(r.diverged && r.mode == Mode::Balance);
        seen.saturated += usize::from(limit == Some(r.peak_tau));
        seen.swinging_at_end += usize::from(!r.diverged && r.mode == Mode::Swing);
        seen.fell_back += usize::from(!r.diverged && r.mode == Mode::Swing && r.switch_time.is_some());
        seen.denominators += usize::from(r.min_denominator.is_finite());
    }
    eprintln!("{name}, {} x {}, {} s: {seen:?}", spec.x.key, spec.y.key, spec.duration);
    seen
}

/// Starts around the top: some are caught at once, some swing up first, some are lost.
const NEAR_TOP: (&str, &str) = ("initial.q1:0.6:2.6", "initial.q2:-1.2:1.2");

#[test]
fn book_sim_start_and_gain_maps_are_bit_identical_in_lanes() {
    // Groups of 4 and 8 lanes; 36 cells leave a short last group of 8.
    let start = compare("book-sim", &spec(NEAR_TOP.0, NEAR_TOP.1, 12, 3.0));
    assert!(
        start.switched > 0 && start.balanced > 0 && start.swinging_at_end > 0,
        "{start:?}"
    );
    assert!(start.diverged_in_balance > 0, "{start:?}");
    // Gains that break (5.29): the denominator crosses zero and a run diverges.
    let gains = compare("book-sim", &spec("gains.ke:20:40", "gains.kd:0.1:0.5", 8, 3.0));
    assert!(gains.diverged > gains.diverged_in_balance, "{gains:?}");
    // Fast starts: rotations by more than 2^-6 rad in a stage take `sin_cos`.
    let fast = compare("book-sim", &spec("initial.dq1:-20:20", "initial.dq2:-40:40", 6, 1.0));
    assert!(fast.swinging_at_end > 0, "{fast:?}");
}

#[test]
fn dfki_pendubot_start_and_gain_maps_are_bit_identical_in_lanes() {
    // The hold, the torque limit and the lost rule (a caught arm swinging up again).
    let start = compare(
        "dfki-pendubot",
        &spec("initial.q1:1.0:2.1", "initial.q2:-0.6:0.6", 10, 3.0),
    );
    assert!(
        start.switched > 0 && start.saturated > 0 && start.fell_back > 0,
        "{start:?}"
    );
    let gains = compare("dfki-pendubot", &spec(DFKI_GAINS.0, DFKI_GAINS.1, 8, 6.0));
    assert!(
        gains.switched > 0 && gains.saturated > 0 && gains.swinging_at_end > 0,
        "{gains:?}"
    );
}

#[test]
fn pfl_and_no_swing_up_law_are_bit_identical_in_lanes() {
    // Spong's PFL throws link 2 up: caught, balanced, some still swinging at the end.
    let pfl = compare("pfl", &spec(NEAR_TOP.0, NEAR_TOP.1, 10, 3.0));
    assert!(
        pfl.switched > 0 && pfl.balanced > 0 && pfl.swinging_at_end > 0,
        "{pfl:?}"
    );
    // No swing-up law: the passive arm falls unless it starts in the box.
    let mut passive = Scenario::preset("book-sim").expect("preset");
    passive.set("swing.law=none").expect("law");
    let none = compare_scenario(
        "book-sim, swing.law=none",
        &passive,
        &spec(NEAR_TOP.0, NEAR_TOP.1, 10, 3.0),
    );
    assert!(none.switched > 0 && none.swinging_at_end > 0, "{none:?}");
}

#[test]
fn energy_pfl_is_bit_identical_in_lanes() {
    // The DFKI entry (a 2 ms hold, a 3 N m limit, its kick at rest hanging and its own
    // catch, no latch): from around hanging (kicked, swung up, caught) and around the
    // top (caught at once, or lost as it falls).
    let hanging = compare(
        "dfki-energy-pfl",
        &spec("initial.q1:-2.0:-1.1", "initial.q2:-0.5:0.5", 6, 5.0),
    );
    assert!(
        hanging.switched > 0 && hanging.saturated > 0 && hanging.swinging_at_end > 0,
        "{hanging:?}"
    );
    let top = compare("dfki-energy-pfl", &spec(NEAR_TOP.0, NEAR_TOP.1, 6, 3.0));
    assert!(top.balanced > 0 && top.fell_back + top.swinging_at_end > 0, "{top:?}");
}

#[test]
fn the_default_cpu_batch_gives_the_scalar_outcomes() {
    // run_cpu takes the widest lanes; the scalar kind's outcomes are the reference.
    let scenario = Scenario::preset("book-sim").expect("preset");
    let spec = spec(START.0, START.1, 10, 2.0);
    let map = run_cpu(&scenario, &spec).expect("map");
    let mut cells = CellSetups::new(&scenario, &spec).expect("valid map");
    let setups = cells.setups(0..spec.cells()).expect("setups");
    let scalar: Vec<_> = simulate_cells_with(CpuLanes::Scalar, &setups, spec.duration)
        .iter()
        .map(CellRun::outcome)
        .collect();
    assert_eq!(map.cells, scalar);
}

/// Full 64 x 64 maps of every ideal-loop law: about two minutes in a release build
/// (`cargo test --release -p pendubot-batch --no-default-features --test lanes -- --ignored`).
#[test]
#[ignore]
fn full_64x64_maps_are_bit_identical_in_lanes() {
    compare("book-sim", &spec(START.0, START.1, 64, 60.0));
    compare("book-sim", &spec(GAINS.0, GAINS.1, 64, 20.0));
    compare("dfki-pendubot", &spec(START.0, START.1, 64, 30.0));
    compare("dfki-pendubot", &spec(DFKI_GAINS.0, DFKI_GAINS.1, 64, 30.0));
    compare("pfl", &spec(START.0, START.1, 64, 30.0));
    compare("dfki-energy-pfl", &spec(START.0, START.1, 64, 10.0));
}

/// [`compare_on`] for cells on the general path (a real plant).
fn general(name: &str, scenario: &Scenario, spec: &MapSpec) -> Seen {
    compare_on(LanePath::General, name, scenario, spec)
}

/// [`general`] on a 6x6 start map near the top, where some cells are caught, and on a
/// 4x4 gain map, both `duration` long.
fn caught_on_start_and_gain_maps(name: &str, scenario: &Scenario, duration: f64) {
    let start = general(name, scenario, &spec(NEAR_TOP.0, NEAR_TOP.1, 6, duration));
    assert!(start.switched > 0, "{start:?}");
    general(name, scenario, &spec(GAINS.0, GAINS.1, 4, duration));
}

fn scenario(preset: &str, sets: &[&str]) -> Scenario {
    let mut s = Scenario::preset(preset).expect("preset");
    for kv in sets {
        s.set(kv).expect("a valid key");
    }
    s
}

#[test]
fn the_real_plant_with_every_effect_is_bit_identical_in_lanes() {
    let real = real_plant::real_plant();
    // 36 cells: a short last group of 8 lanes.
    let start = general("real plant", &real, &spec(NEAR_TOP.0, NEAR_TOP.1, 6, 4.0));
    assert!(start.switched > 0 && start.swinging_at_end > 0, "{start:?}");
    // From near the top, so that some gains catch the arm within the run.
    let mut near = real.clone();
    near.set("initial.q1=1.2").expect("key");
    near.set("initial.q2=0.4").expect("key");
    let gains = general("real plant", &near, &spec(GAINS.0, GAINS.1, 6, 4.0));
    assert!(gains.switched > 0 && gains.denominators > 0, "{gains:?}");
}

#[test]
fn a_model_error_alone_under_continuous_control_is_bit_identical_in_lanes() {
    // The law at every stage on the controller's own model, not the plant's.
    let s = scenario("book-sim", &["plant.scale.theta5=1.1"]);
    let start = general("model error", &s, &spec(NEAR_TOP.0, NEAR_TOP.1, 6, 3.0));
    assert!(start.switched > 0 && start.denominators > 0, "{start:?}");
    // Gains that break (5.29): the denominator crosses zero and some runs diverge.
    let gains = general("model error", &s, &spec("gains.ke:5:80", "gains.kd:0.01:1", 8, 5.0));
    assert!(gains.diverged > 0, "{gains:?}");
}

#[test]
fn coulomb_friction_alone_is_bit_identical_in_lanes() {
    let s = scenario(
        "book-sim",
        &["friction.coulomb_shoulder=0.002", "friction.coulomb_elbow=0.001"],
    );
    let start = general("Coulomb friction", &s, &spec(NEAR_TOP.0, NEAR_TOP.1, 6, 3.0));
    assert!(start.switched > 0 && start.swinging_at_end > 0, "{start:?}");
    // Only the elbow's: the shoulder's atan is skipped in every lane.
    let elbow = scenario("book-sim", &["friction.coulomb_elbow=0.003"]);
    general("elbow Coulomb friction", &elbow, &spec(GAINS.0, GAINS.1, 4, 2.0));
}

#[test]
fn sensors_alone_are_bit_identical_in_lanes() {
    // Encoders, noise on every channel, two periods of delay, 500 Hz.
    let s = scenario(
        "book-sim",
        &[
            "sim.control_period=0.002",
            "sensor.encoder_counts=4096",
            "sensor.noise_q1=0.0005",
            "sensor.noise_q2=0.0005",
            "sensor.noise_dq1=0.01",
            "sensor.noise_dq2=0.01",
            "sensor.delay=0.004",
        ],
    );
    caught_on_start_and_gain_maps("sensors", &s, 3.0);
    // Speeds differenced and low-passed.
    let mut diff = s.clone();
    diff.set("sensor.speed=difference").expect("key");
    diff.set("sensor.speed_cutoff=50").expect("key");
    general("differenced speeds", &diff, &spec(NEAR_TOP.0, NEAR_TOP.1, 4, 3.0));
}

#[test]
fn the_motor_alone_is_bit_identical_in_lanes() {
    let s = scenario(
        "book-sim",
        &[
            "actuator.response=0.8",
            "actuator.torque_noise=0.02",
            "actuator.torque_limit=2.5",
        ],
    );
    caught_on_start_and_gain_maps("motor", &s, 3.0);
}

#[test]
fn pulses_alone_are_bit_identical_in_lanes() {
    let s = scenario(
        "book-sim",
        &[
            "disturbance.pulse=[{ joint = \"elbow\", t = 0.5, width = 0.05, amplitude = 0.2 }, \
           { joint = \"shoulder\", t = 1, width = 0.02, amplitude = -0.3 }]",
        ],
    );
    caught_on_start_and_gain_maps("pulses", &s, 2.0);
}

#[test]
fn dfki_pendubot_friction_is_bit_identical_in_lanes() {
    let s = Scenario::preset("dfki-pendubot-friction").expect("preset");
    let start = general(
        "dfki-pendubot-friction",
        &s,
        &spec("initial.q1:1.0:2.1", "initial.q2:-0.6:0.6", 6, 3.0),
    );
    assert!(start.switched > 0, "{start:?}");
    general("dfki-pendubot-friction", &s, &spec(DFKI_GAINS.0, DFKI_GAINS.1, 4, 4.0));
    general("dfki-pendubot-friction", &s, &spec(START.0, START.1, 4, 3.0));
}

#[test]
fn dfki_energy_pfl_with_sensor_noise_is_bit_identical_in_lanes() {
    let s = scenario(
        "dfki-energy-pfl",
        &[
            "sensor.noise_q1=0.0005",
            "sensor.noise_q2=0.0005",
            "sensor.noise_dq1=0.01",
            "sensor.noise_dq2=0.01",
        ],
    );
    let start = general("dfki-energy-pfl, noisy", &s, &spec(NEAR_TOP.0, NEAR_TOP.1, 6, 4.0));
    assert!(start.switched > 0, "{start:?}");
    general("dfki-energy-pfl, noisy", &s, &spec(START.0, START.1, 4, 4.0));
}

#[test]
fn groups_that_mix_the_paths_run_scalar() {
    // A map whose axis turns the model error on part way: the first cells are on the
    // ideal path, the others on the general one.
    let s = Scenario::preset("book-sim").expect("preset");
    let spec = spec("plant.scale.theta5:0.9:1.1", "initial.q1:0.6:2.6", 3, 0.5);
    let mut cells = CellSetups::new(&s, &spec).expect("valid map");
    let setups = cells.setups(0..spec.cells()).expect("setups");
    let scalar = simulate_cells_with(CpuLanes::Scalar, &setups, spec.duration);
    let best = CpuLanes::best();
    let paths = group_paths(best, &setups);
    assert!(paths.contains(&LanePath::Scalar), "{paths:?}");
    let lanes = simulate_cells_with(best, &setups, spec.duration);
    assert_eq!(
        scalar.iter().map(bits).collect::<Vec<_>>(),
        lanes.iter().map(bits).collect::<Vec<_>>()
    );
}

/// Bigger maps of the real plant and dfki-pendubot-friction, 32 x 32: a release build
/// (`cargo test --release -p pendubot-batch --no-default-features --test lanes -- --ignored`).
#[test]
#[ignore]
fn full_32x32_real_plant_maps_are_bit_identical_in_lanes() {
    let real = real_plant::real_plant();
    general("real plant", &real, &spec(START.0, START.1, 32, 10.0));
    general("real plant", &real, &spec(GAINS.0, GAINS.1, 32, 10.0));
    let friction = Scenario::preset("dfki-pendubot-friction").expect("preset");
    general("dfki-pendubot-friction", &friction, &spec(START.0, START.1, 32, 10.0));
    general(
        "dfki-pendubot-friction",
        &friction,
        &spec(DFKI_GAINS.0, DFKI_GAINS.1, 32, 10.0),
    );
}

#[test]
fn the_cpu_batch_tells_of_its_cells_as_each_group_finishes() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let scenario = Scenario::preset("book-sim").expect("preset");
    let spec = spec(NEAR_TOP.0, NEAR_TOP.1, 7, 0.5);
    for lanes in [CpuLanes::Scalar, CpuLanes::best()] {
        let (cells, calls, largest) = (AtomicUsize::new(0), AtomicUsize::new(0), AtomicUsize::new(0));
        let mut batches = 0;
        run_cpu_cells_with(
            lanes,
            &scenario,
            &spec,
            0..spec.cells(),
            &mut |_, outcomes| {
                batches += 1;
                assert_eq!(cells.load(Ordering::SeqCst), outcomes.len(), "told before handed on");
                Ok(())
            },
            &|n| {
                cells.fetch_add(n, Ordering::SeqCst);
                calls.fetch_add(1, Ordering::SeqCst);
                largest.fetch_max(n, Ordering::SeqCst);
            },
            Stop::process(),
        )
        .expect("map");
        // One batch of 49 cells, told of group by group (2 cells in turn, or a group
        // of lanes), not once at its end.
        assert_eq!(batches, 1, "{lanes:?}");
        assert_eq!(cells.into_inner(), 49, "{lanes:?}");
        let group = lanes.width();
        assert_eq!(largest.into_inner(), group, "{lanes:?}");
        assert_eq!(calls.into_inner(), 49usize.div_ceil(group), "{lanes:?}");
    }
}
