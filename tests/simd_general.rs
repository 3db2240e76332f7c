//! The general path (a real plant) in CPU lanes against the scalar step, bit for bit:
//! every field of every cell's run, on start and gain maps of each effect alone and of
//! all of them at once, with a check that the groups really ran in the general lanes.

use pendubot::batch::{Axis, CellRun, CellSetups, CpuLanes, LanePath, MapSpec, group_paths, simulate_cells_with};
use pendubot::control::Mode;
use pendubot::scenario::Scenario;

#[path = "../benches/common/real_plant.rs"]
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
/// Starts around the top: caught at once, swung up first, or lost.
const NEAR_TOP: (&str, &str) = ("initial.q1:0.6:2.6", "initial.q2:-1.2:1.2");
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

/// What happened across a map, to show what the comparison covered.
#[derive(Debug, Default)]
struct Seen {
    switched: usize,
    balanced: usize,
    diverged: usize,
    swinging_at_end: usize,
    /// Caught, then swinging again (the lost rule).
    fell_back: usize,
    /// Some stage's energy-law denominator was recorded.
    denominators: usize,
}

fn scenario(preset: &str, sets: &[&str]) -> Scenario {
    let mut s = Scenario::preset(preset).expect("preset");
    for kv in sets {
        s.set(kv).expect("a valid key");
    }
    s
}

/// Runs the map's cells scalar and in each kind of lanes this CPU has; asserts that
/// every group ran in the general lanes and every cell's run is the same to the bit.
fn compare(name: &str, scenario: &Scenario, spec: &MapSpec) -> Seen {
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
            paths.iter().all(|p| *p == LanePath::General),
            "{name}, {}: not every group runs in the general lanes: {paths:?}",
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
    let mut seen = Seen::default();
    for r in &scalar {
        let o = r.outcome();
        seen.switched += usize::from(r.switch_time.is_some());
        seen.balanced += usize::from(o.balanced);
        seen.diverged += usize::from(r.diverged);
        seen.swinging_at_end += usize::from(!r.diverged && r.mode == Mode::Swing);
        seen.fell_back += usize::from(!r.diverged && r.mode == Mode::Swing && r.switch_time.is_some());
        seen.denominators += usize::from(r.min_denominator.is_finite());
    }
    eprintln!("{name}, {} x {}, {} s: {seen:?}", spec.x.key, spec.y.key, spec.duration);
    seen
}

#[test]
fn the_real_plant_with_every_effect_is_bit_identical_in_lanes() {
    let real = real_plant::real_plant();
    // 36 cells: a short last group of 8 lanes.
    let start = compare("real plant", &real, &spec(NEAR_TOP.0, NEAR_TOP.1, 6, 4.0));
    assert!(start.switched > 0 && start.swinging_at_end > 0, "{start:?}");
    // From near the top, so that some gains catch the arm within the run.
    let mut near = real.clone();
    near.set("initial.q1=1.2").expect("key");
    near.set("initial.q2=0.4").expect("key");
    let gains = compare("real plant", &near, &spec(GAINS.0, GAINS.1, 6, 4.0));
    assert!(gains.switched > 0 && gains.denominators > 0, "{gains:?}");
}

#[test]
fn a_model_error_alone_under_continuous_control_is_bit_identical_in_lanes() {
    // The law at every stage on the controller's own model, not the plant's.
    let s = scenario("book-sim", &["plant.scale.theta5=1.1"]);
    let start = compare("model error", &s, &spec(NEAR_TOP.0, NEAR_TOP.1, 6, 3.0));
    assert!(start.switched > 0 && start.denominators > 0, "{start:?}");
    // Gains that break (5.29): the denominator crosses zero and some runs diverge.
    let gains = compare("model error", &s, &spec("gains.ke:20:40", "gains.kd:0.1:0.5", 6, 3.0));
    assert!(gains.diverged > 0, "{gains:?}");
}

#[test]
fn coulomb_friction_alone_is_bit_identical_in_lanes() {
    let s = scenario(
        "book-sim",
        &["friction.coulomb_shoulder=0.002", "friction.coulomb_elbow=0.001"],
    );
    let start = compare("Coulomb friction", &s, &spec(NEAR_TOP.0, NEAR_TOP.1, 6, 3.0));
    assert!(start.switched > 0 && start.swinging_at_end > 0, "{start:?}");
    // Only the elbow's: the shoulder's atan is skipped in every lane.
    let elbow = scenario("book-sim", &["friction.coulomb_elbow=0.003"]);
    compare("elbow Coulomb friction", &elbow, &spec(GAINS.0, GAINS.1, 4, 2.0));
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
    let start = compare("sensors", &s, &spec(NEAR_TOP.0, NEAR_TOP.1, 6, 3.0));
    assert!(start.switched > 0, "{start:?}");
    compare("sensors", &s, &spec(GAINS.0, GAINS.1, 4, 3.0));
    // Speeds differenced and low-passed.
    let mut diff = s.clone();
    diff.set("sensor.speed=difference").expect("key");
    diff.set("sensor.speed_cutoff=50").expect("key");
    compare("differenced speeds", &diff, &spec(NEAR_TOP.0, NEAR_TOP.1, 4, 3.0));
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
    let start = compare("motor", &s, &spec(NEAR_TOP.0, NEAR_TOP.1, 6, 3.0));
    assert!(start.switched > 0, "{start:?}");
    compare("motor", &s, &spec(GAINS.0, GAINS.1, 4, 3.0));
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
    let start = compare("pulses", &s, &spec(NEAR_TOP.0, NEAR_TOP.1, 6, 2.0));
    assert!(start.switched > 0, "{start:?}");
    compare("pulses", &s, &spec(GAINS.0, GAINS.1, 4, 2.0));
}

#[test]
fn dfki_pendubot_friction_is_bit_identical_in_lanes() {
    let s = Scenario::preset("dfki-pendubot-friction").expect("preset");
    let start = compare(
        "dfki-pendubot-friction",
        &s,
        &spec("initial.q1:1.0:2.1", "initial.q2:-0.6:0.6", 6, 3.0),
    );
    assert!(start.switched > 0, "{start:?}");
    compare("dfki-pendubot-friction", &s, &spec(DFKI_GAINS.0, DFKI_GAINS.1, 4, 4.0));
    compare("dfki-pendubot-friction", &s, &spec(START.0, START.1, 4, 3.0));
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
    let start = compare("dfki-energy-pfl, noisy", &s, &spec(NEAR_TOP.0, NEAR_TOP.1, 6, 4.0));
    assert!(start.switched > 0, "{start:?}");
    compare("dfki-energy-pfl, noisy", &s, &spec(START.0, START.1, 4, 4.0));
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
/// (`cargo test --release --test simd_general -- --ignored`).
#[test]
#[ignore]
fn full_32x32_real_plant_maps_are_bit_identical_in_lanes() {
    let real = real_plant::real_plant();
    compare("real plant", &real, &spec(START.0, START.1, 32, 10.0));
    compare("real plant", &real, &spec(GAINS.0, GAINS.1, 32, 10.0));
    let friction = Scenario::preset("dfki-pendubot-friction").expect("preset");
    compare("dfki-pendubot-friction", &friction, &spec(START.0, START.1, 32, 10.0));
    compare(
        "dfki-pendubot-friction",
        &friction,
        &spec(DFKI_GAINS.0, DFKI_GAINS.1, 32, 10.0),
    );
}
