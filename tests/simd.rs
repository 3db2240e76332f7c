//! The CPU batch in vector lanes against the scalar step, bit for bit: the final state,
//! the step count, the switch time, the mode, the divergence flag, the peak torque and
//! the smallest denominator of every cell, on start and gain maps of book-sim
//! (continuous feedback, no limit, a switch for good) and dfki-pendubot (a 500 Hz hold,
//! a 6 N m limit, a lost rule that swings up again), and the DFKI entry's Energy PFL.

use pendubot::batch::{Axis, CellRun, CellSetups, CpuLanes, MapSpec, run_cpu, simulate_cells_with};
use pendubot::control::Mode;
use pendubot::scenario::Scenario;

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
}

/// Runs the map's cells scalar and in each kind of lanes this CPU has, asserts that
/// every cell's run is the same to the bit, and says what the cells did.
fn compare(preset: &str, spec: &MapSpec) -> Seen {
    compare_scenario(preset, &Scenario::preset(preset).expect("preset"), spec)
}

/// [`compare`] for any scenario, named `preset` in the messages.
fn compare_scenario(preset: &str, scenario: &Scenario, spec: &MapSpec) -> Seen {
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
        let lanes = simulate_cells_with(kind, &setups, spec.duration);
        assert_eq!(lanes.len(), scalar.len());
        for (i, (a, b)) in scalar.iter().zip(&lanes).enumerate() {
            assert_eq!(
                bits(a),
                bits(b),
                "{preset}, {}, cell {i}: scalar {a:?}, lanes {b:?}",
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
    }
    eprintln!(
        "{preset}, {} x {}, {} s: {seen:?}",
        spec.x.key, spec.y.key, spec.duration
    );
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

#[test]
fn a_real_plant_gives_the_scalar_runs_in_lanes_too() {
    // A real plant takes the general path's lanes (tests/simd_general.rs; a group that
    // mixes the two paths runs scalar): the same runs either way.
    let preset = "dfki-pendubot-friction";
    let scenario = Scenario::preset(preset).expect("preset");
    let spec = spec(START.0, START.1, 4, 1.0);
    let mut cells = CellSetups::new(&scenario, &spec).expect("valid map");
    let setups = cells.setups(0..spec.cells()).expect("setups");
    let scalar = simulate_cells_with(CpuLanes::Scalar, &setups, spec.duration);
    let lanes = simulate_cells_with(CpuLanes::best(), &setups, spec.duration);
    assert_eq!(
        scalar.iter().map(bits).collect::<Vec<_>>(),
        lanes.iter().map(bits).collect::<Vec<_>>(),
        "{preset}"
    );
}

/// The full maps the issue names, 64 x 64: about two minutes in a release build
/// (`cargo test --release --test simd -- --ignored`).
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
