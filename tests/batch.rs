//! The batch simulator: GPU (f32) against CPU (f64), the CPU against the core simulator,
//! split batches, the map's picture, and `pendubot basin` through the real binary.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use std::collections::HashSet;
mod common;
use common::{assert_rejected_with, frame_maker, gpu_map_whole_and_split, pendubot, software_gpu, stderr};
#[path = "common/snapshot.rs"]
mod snapshot;

use pendubot_app::headless::MapFrame;
use pendubot_app::ui::map_view::{DIVERGED, LOST, NEVER, time_colour};
use pendubot_batch::{
    self as batch, Axis, BatchError, Boundary, CellSetups, GpuBatchOptions, Map, MapSpec, Outcome, OutcomeClass,
    cell_scenario, run_cpu, run_cpu_streaming, run_gpu, run_gpu_streaming, run_gpu_with, simulate_cell,
};
use pendubot_core::cancel::Stop;
use pendubot_core::control::Mode;
use pendubot_core::scenario::Scenario;

fn axis(text: &str) -> Axis {
    Axis::parse(text).expect("a valid axis")
}

/// A small start map of book-sim around the top, short enough for a debug build, with
/// several outcome classes.
fn start_map(n: usize, duration: f64) -> MapSpec {
    MapSpec {
        x: axis("initial.q1:0.6:2.6"),
        y: axis("initial.q2:-1.2:1.2"),
        width: n,
        height: n,
        duration,
    }
}

#[test]
fn gpu_and_cpu_agree_on_a_small_start_map() {
    let scenario = Scenario::preset("book-sim").expect("preset");
    let spec = start_map(16, 6.0);
    let gpu = software_gpu();
    let on_gpu = run_gpu(&gpu, &scenario, &spec).expect("GPU map");
    let on_cpu = run_cpu(&scenario, &spec).expect("CPU map");
    assert_eq!(on_gpu.cells.len(), 256);
    // Not trivially one class: at least two classes, none with more than 90% of cells.
    let classes: HashSet<OutcomeClass> = on_cpu.cells.iter().map(|o| o.class()).collect();
    let c = on_cpu.counts();
    let largest = c.balanced.max(c.lost).max(c.never).max(c.diverged);
    assert!(
        classes.len() >= 2 && largest <= 230,
        "the test map is too uniform: {c:?}"
    );
    let a = batch::agreement(&on_gpu, &on_cpu);
    assert!(
        a.fraction() >= 0.97,
        "GPU and CPU agree on only {:.1}% of cells: {:?}",
        100.0 * a.fraction(),
        a.differing
    );
    assert_eq!(
        a.differing_at_boundary,
        a.differing.len(),
        "cells that differ away from any boundary: {:?}",
        a.differing
    );
    // Where both swung up, the switching times, torques and smallest denominators agree
    // closely (the denominator is taken at every stage on both).
    for (g, c) in on_gpu.cells.iter().zip(&on_cpu.cells) {
        if let (Some(tg), Some(tc)) = (g.switch_time, c.switch_time)
            && tc < 1.0
        {
            assert!((tg - tc).abs() < 0.05, "switch at {tg} on the GPU, {tc} on the CPU");
            assert!((g.peak_tau - c.peak_tau).abs() < 1e-3 * c.peak_tau.max(1.0));
            assert!(
                g.min_denominator == c.min_denominator
                    || (g.min_denominator - c.min_denominator).abs() < 1e-3 * (1.0 + c.min_denominator.abs()),
                "smallest denominator {} on the GPU, {} on the CPU",
                g.min_denominator,
                c.min_denominator
            );
        }
    }
}

/// `swing.law = "none"`: the passive pendubot until the switching box admits it. On
/// both backends a run that never switched was never driven, and one that starts in
/// the box is balanced.
#[test]
fn with_no_swing_up_law_only_the_balancer_drives_on_both_backends() {
    let mut scenario = Scenario::preset("book-sim").expect("preset");
    scenario.set("swing.law=none").expect("law");
    let spec = start_map(8, 3.0);
    let on_gpu = run_gpu(&software_gpu(), &scenario, &spec).expect("GPU map");
    let on_cpu = run_cpu(&scenario, &spec).expect("CPU map");
    let mut unswitched = 0;
    for (g, c) in on_gpu.cells.iter().zip(&on_cpu.cells) {
        if c.switch_time.is_none() {
            unswitched += 1;
            assert_eq!(c.peak_tau, 0.0, "a passive run on the CPU was driven");
        }
        if g.switch_time.is_none() {
            assert_eq!(g.peak_tau, 0.0, "a passive run on the GPU was driven");
        }
    }
    assert!(unswitched > 0, "every cell switched: the test shows nothing");
    // A cell near the top at rest (q1 = 1.475, q2 = -0.15: inside the box) is caught
    // at once and held.
    let near_top = 3 * 8 + 3;
    for map in [&on_gpu, &on_cpu] {
        let o = &map.cells[near_top];
        assert!(o.switch_time.is_some_and(|t| t <= 0.01), "{o:?}");
        assert!(o.balanced, "{o:?}");
    }
}

/// Starts inside the switching box that the book's K cannot hold (its basin at rest
/// reaches only |q2| = 0.25, docs/physics.md, fact 4): the balancer takes over at t = 0 and
/// runs away.
#[test]
fn a_balancer_runaway_is_caught_then_lost_on_both_backends() {
    let mut scenario = Scenario::preset("book-sim-book-k").expect("preset");
    scenario.set("initial.q1=1.5707963267948966").expect("q1");
    let spec = MapSpec {
        x: axis("initial.q2:0.28:0.3"),
        y: axis("initial.dq2:-0.01:0.01"),
        width: 2,
        height: 2,
        duration: 1.5,
    };
    let gpu = software_gpu();
    for (backend, map) in [
        ("CPU", run_cpu(&scenario, &spec).expect("CPU map")),
        ("GPU", run_gpu(&gpu, &scenario, &spec).expect("GPU map")),
    ] {
        for o in &map.cells {
            // The initial state is checked against the rule: the switch is at t = 0.
            assert_eq!(o.switch_time, Some(0.0), "{backend}: {o:?}");
            assert_eq!(o.diverged_in, Some(Mode::Balance), "{backend}: {o:?}");
            assert_eq!(o.diverged_in_str(), "balance");
            assert_eq!(o.class(), OutcomeClass::Lost, "{backend}: caught, lost, not diverged");
            // The energy law never ran.
            assert_eq!(o.min_denominator, f64::INFINITY, "{backend}");
        }
        assert_eq!(map.counts().diverged, 0, "{backend}");
    }
}

/// A swing-up law that blows up is the one outcome drawn as diverged.
#[test]
fn a_swing_up_blow_up_is_diverged() {
    // Spong's PFL with a far too high gain: ddq1 = v of 1e6 rad/s^2 overruns the 1 ms
    // step at once, long before the box.
    let mut scenario = Scenario::preset("pfl").expect("preset");
    scenario.set("swing.pfl_kp=1e6").expect("pfl_kp");
    let spec = MapSpec {
        x: axis("initial.q1:-0.5:0.5"),
        y: axis("initial.q2:-0.5:0.5"),
        width: 2,
        height: 2,
        duration: 1.0,
    };
    let gpu = software_gpu();
    for (backend, map) in [
        ("CPU", run_cpu(&scenario, &spec).expect("CPU map")),
        ("GPU", run_gpu(&gpu, &scenario, &spec).expect("GPU map")),
    ] {
        for o in &map.cells {
            assert_eq!(o.diverged_in, Some(Mode::Swing), "{backend}: {o:?}");
            assert_eq!(o.diverged_in_str(), "swing");
            assert_eq!(o.class(), OutcomeClass::Diverged, "{backend}");
            assert_eq!(o.switch_time, None, "{backend}");
        }
    }
}

#[test]
fn cpu_cells_are_the_core_simulator() {
    let scenario = Scenario::preset("book-sim").expect("preset");
    for spec in [
        MapSpec {
            x: axis("gains.ke:1:40"),
            y: axis("gains.kd:0.1:2"),
            width: 4,
            height: 3,
            duration: 1.5,
        },
        start_map(3, 1.5),
        // Keys that change the balancer and the model: a new setup per cell.
        MapSpec {
            x: axis("balance.q1:0.5:4"),
            y: axis("params.theta1:0.03:0.04"),
            width: 2,
            height: 2,
            duration: 1.0,
        },
    ] {
        let map = run_cpu(&scenario, &spec).expect("CPU map");
        for iy in 0..spec.height {
            for ix in 0..spec.width {
                let s = cell_scenario(&scenario, &spec, ix, iy).expect("cell scenario");
                let setup = s.setup().expect("valid cell");
                // The cell's scenario carries the swept values and the map's duration.
                assert_eq!(s.sim.duration, spec.duration);
                let mut sim = setup.simulation();
                for _ in 0..sim.steps_until(setup.duration) {
                    if sim.step().is_err() {
                        break;
                    }
                }
                let direct = batch::outcome_of(&sim);
                assert_eq!(map.get(ix, iy), Some(&direct), "cell ({ix}, {iy})");
                assert_eq!(simulate_cell(&setup, spec.duration), direct);
            }
        }
    }
}

/// A gain map patches one validated setup (one Riccati solve for the
/// whole map); a map over a balancer weight solves once per distinct weight.
#[test]
fn cell_setups_solve_once_per_distinct_balancer() {
    let scenario = Scenario::preset("book-sim").expect("preset");
    let gain_map = MapSpec {
        x: axis("gains.ke:1:40"),
        y: axis("gains.kd:0.1:2"),
        width: 64,
        height: 64,
        duration: 1.0,
    };
    let mut cells = CellSetups::new(&scenario, &gain_map).expect("valid map");
    let setups = cells.setups(0..gain_map.cells()).expect("setups");
    assert_eq!(setups.len(), 4096);
    assert_eq!(cells.setups_built(), 1);
    let q_map = MapSpec {
        x: axis("balance.q1:0.5:4"),
        y: axis("gains.ke:1:40"),
        width: 5,
        height: 6,
        duration: 1.0,
    };
    let mut cells = CellSetups::new(&scenario, &q_map).expect("valid map");
    for row in 0..6 {
        cells.setups(row * 5..(row + 1) * 5).expect("a row");
    }
    assert_eq!(cells.setups_built(), 1 + 5);
    // Each cell is the setup of its own scenario.
    let all = cells.setups(0..30).expect("setups");
    for (i, setup) in all.iter().enumerate() {
        let (ix, iy) = q_map.cell_xy(i);
        let mut direct = cell_scenario(&scenario, &q_map, ix, iy)
            .expect("cell")
            .setup()
            .expect("valid");
        direct.duration = q_map.duration;
        assert_eq!(format!("{setup:?}"), format!("{direct:?}"), "cell ({ix}, {iy})");
    }
}

/// The cells reach a sink batch by batch, in order, as the whole map has them; an
/// error from the sink (a full disk under the CSV) stops the run with that error.
#[test]
fn streamed_batches_cover_the_map_in_order() {
    let scenario = Scenario::preset("book-sim").expect("preset");
    let gpu = software_gpu();
    // 130 x 130 cells: more than one CPU batch (2^14 cells); the GPU in batches of 5000.
    let spec = start_map(130, 0.003);
    let options = GpuBatchOptions {
        max_cells_per_batch: 5000,
        ..GpuBatchOptions::default()
    };
    for backend in ["cpu", "gpu"] {
        let mut firsts = Vec::new();
        let mut cells = Vec::new();
        let mut sink = |first: usize, outcomes: &[Outcome]| {
            assert_eq!(first, cells.len(), "{backend}: batches out of order");
            firsts.push(first);
            cells.extend_from_slice(outcomes);
            Ok(())
        };
        let whole = match backend {
            "cpu" => {
                run_cpu_streaming(&scenario, &spec, &mut sink).expect("CPU map");
                run_cpu(&scenario, &spec).expect("CPU map")
            }
            _ => {
                run_gpu_streaming(&gpu, &scenario, &spec, options, &mut sink).expect("GPU map");
                run_gpu_with(&gpu, &scenario, &spec, options).expect("GPU map")
            }
        };
        assert!(firsts.len() >= 2, "{backend}: one batch only");
        assert_eq!(cells, whole.cells, "{backend}");
    }
    let mut calls = 0;
    let err = run_cpu_streaming(&scenario, &spec, &mut |_, _| {
        calls += 1;
        Err(BatchError::Output {
            context: "--csv m.csv".to_string(),
            error: std::io::Error::from(std::io::ErrorKind::StorageFull),
        })
    })
    .unwrap_err();
    assert_eq!(calls, 1);
    assert!(err.to_string().starts_with("--csv m.csv: "), "{err}");
}

/// The physical parameters can be swept, on a scenario in the physical form.
#[test]
fn a_physical_parameter_can_be_swept() {
    let text = "[params]\nm1 = 1.0\nm2 = 0.5\nl1 = 0.2\nl2 = 0.3\nlc1 = 0.1\nlc2 = 0.15\ni1 = 0.004\ni2 = 0.004\n";
    let scenario = Scenario::from_toml(text, "physical").expect("valid");
    let spec = MapSpec {
        x: axis("params.m1:0.5:1.5"),
        y: axis("gains.ke:1:10"),
        width: 2,
        height: 2,
        duration: 0.2,
    };
    let map = run_cpu(&scenario, &spec).expect("CPU map");
    for iy in 0..2 {
        for ix in 0..2 {
            let setup = cell_scenario(&scenario, &spec, ix, iy)
                .expect("cell")
                .setup()
                .expect("valid");
            assert_eq!(map.get(ix, iy), Some(&simulate_cell(&setup, spec.duration)));
        }
    }
    // A parameter whose cells break a constraint between keys (lc1 <= l1) is refused
    // before anything runs, naming the cell.
    let bad = MapSpec {
        x: axis("params.lc1:0.1:0.5"),
        ..spec
    };
    let err = run_cpu(&scenario, &bad).unwrap_err().to_string();
    assert!(
        err.contains("cell (1, 0)") && err.contains("beyond the link length"),
        "{err}"
    );
}

#[test]
fn split_batches_and_dispatches_give_the_same_map() {
    let scenario = Scenario::preset("book-sim").expect("preset");
    let spec = MapSpec {
        x: axis("gains.ke:2:30"),
        y: axis("initial.q2:-1:1"),
        width: 9,
        height: 7,
        duration: 1.0,
    };
    gpu_map_whole_and_split(&software_gpu(), &scenario, &spec);
}

fn rgb(c: egui::Color32) -> [u8; 3] {
    [c.r(), c.g(), c.b()]
}

fn pixel(frame: &MapFrame, x: f32, y: f32) -> [u8; 3] {
    let (x, y) = (x.floor() as usize, y.floor() as usize);
    let i = 4 * (y * frame.size[0] as usize + x);
    [frame.rgba[i], frame.rgba[i + 1], frame.rgba[i + 2]]
}

fn near(a: [u8; 3], b: [u8; 3], tolerance: u8) -> bool {
    a.iter().zip(&b).all(|(x, y)| x.abs_diff(*y) <= tolerance)
}

/// Pixels of `colour` (within 2 per channel) in the part of the frame `keep` selects.
fn count(frame: &MapFrame, colour: [u8; 3], keep: impl Fn(f32, f32) -> bool) -> usize {
    let w = frame.size[0] as usize;
    frame
        .rgba
        .chunks_exact(4)
        .enumerate()
        .filter(|(i, p)| keep((i % w) as f32, (i / w) as f32) && near([p[0], p[1], p[2]], colour, 2))
        .count()
}

/// The screen position of the map point `(x, y)` in a frame.
fn screen(frame: &MapFrame, spec: &MapSpec, x: f64, y: f64) -> (f32, f32) {
    let r = frame.cells;
    let u = ((x - spec.x.min) / (spec.x.max - spec.x.min)) as f32;
    let v = ((y - spec.y.min) / (spec.y.max - spec.y.min)) as f32;
    (r.left() + u * r.width(), r.bottom() - v * r.height())
}

#[test]
fn the_picture_puts_each_cell_where_its_axes_say_beside_a_legend() {
    // One cell of each class on a map over a gain and a start key (no theory line).
    let spec = MapSpec {
        x: axis("gains.ke:1:40"),
        y: axis("initial.q2:-1:1"),
        width: 2,
        height: 2,
        duration: 10.0,
    };
    let outcome = |switch_time: Option<f64>, balanced: bool, diverged: bool| Outcome {
        switch_time,
        balanced,
        diverged_in: diverged.then_some(Mode::Swing),
        peak_tau: 1.0,
        min_denominator: 1.0,
    };
    // Row-major from the bottom: (0, 0), (1, 0), (0, 1), (1, 1).
    let cells = vec![
        outcome(None, false, true),
        outcome(None, false, false),
        outcome(Some(2.0), false, false),
        outcome(Some(0.0), true, false),
    ];
    let map = Map {
        spec: spec.clone(),
        cells,
    };
    let classes: Vec<OutcomeClass> = map.cells.iter().map(Outcome::class).collect();
    assert_eq!(
        classes,
        [
            OutcomeClass::Diverged,
            OutcomeClass::Never,
            OutcomeClass::Lost,
            OutcomeClass::Balanced
        ]
    );
    let scenario = Scenario::preset("book-sim").expect("preset");
    // A figure on white whatever the maker's theme, which it leaves as it was.
    let mut maker = frame_maker();
    maker.context().set_theme(egui::Theme::Dark);
    let frame = maker.render_map(&map, &scenario, "CPU f64", [640, 480]).expect("drawn");
    assert_eq!(
        maker.context().options(|o| o.theme_preference),
        egui::ThemePreference::Dark
    );
    assert_eq!(pixel(&frame, 1.0, 1.0), [255, 255, 255]);
    assert_eq!((frame.size, frame.rgba.len()), ([640, 480], 640 * 480 * 4));
    let r = frame.cells;
    assert!(
        r.left() > 0.0 && r.top() > 0.0 && r.right() < 640.0 && r.bottom() < 480.0,
        "cells at {r:?}"
    );
    assert!(r.width() > 320.0 && r.height() > 320.0, "cells at {r:?}");
    let balanced_at_0 = rgb(time_colour(0.0));
    for (ix, iy, colour) in [
        (0, 0, rgb(DIVERGED)),
        (1, 0, rgb(NEVER)),
        (0, 1, rgb(LOST)),
        (1, 1, balanced_at_0),
    ] {
        let (x, y) = screen(&frame, &spec, spec.x.value(ix, 2), spec.y.value(iy, 2));
        assert!(
            near(pixel(&frame, x, y), colour, 2),
            "cell ({ix}, {iy}) at ({x}, {y}): {:?}",
            pixel(&frame, x, y)
        );
    }
    // The legend right of the cells: both ends of the colour bar, the three swatches.
    let legend = |x: f32, _y: f32| x > r.right() + 4.0;
    for colour in [
        rgb(time_colour(1.0)),
        balanced_at_0,
        rgb(NEVER),
        rgb(DIVERGED),
        rgb(LOST),
    ] {
        assert!(count(&frame, colour, legend) >= 20, "no {colour:?} in the legend");
    }
    // The title above the cells: dark text.
    let dark = frame
        .rgba
        .chunks_exact(4)
        .enumerate()
        .filter(|(i, p)| ((i / 640) as f32) < r.top() - 4.0 && p[..3].iter().all(|&c| c < 90))
        .count();
    assert!(dark > 100, "{dark} dark pixels above the cells");
}

#[test]
fn a_gain_map_draws_the_5_29_line_and_only_there() {
    let scenario = Scenario::preset("book-sim").expect("preset");
    let spec = MapSpec {
        x: axis("gains.ke:1:40"),
        y: axis("gains.kd:0.1:2"),
        width: 6,
        height: 5,
        duration: 0.5,
    };
    let map = run_cpu(&scenario, &spec).expect("CPU map");
    let frame = frame_maker()
        .render_map(&map, &scenario, "CPU f64", [960, 720])
        .expect("drawn");
    // (5.29): kD/kE = 2 (theta4 + theta5) g theta1, 0.192 for book-sim.
    let ratio = Boundary::of(&spec, &scenario)
        .expect("valid")
        .expect("a gain map has a boundary")
        .condition(1.0, 1.0)
        .rhs;
    assert!((ratio - 0.192).abs() < 1e-3, "{ratio}");
    let ink_near = |ke: f64, kd: f64| {
        let (x, y) = screen(&frame, &spec, ke, kd);
        (-3..=3).any(|dx| pixel(&frame, x + dx as f32, y).iter().all(|&c| c < 100))
    };
    for kd in [0.5, 1.0, 1.5, 1.9] {
        assert!(ink_near(kd / ratio, kd), "no line at kd = {kd}");
        assert!(!ink_near(kd / ratio + 10.0, kd), "ink away from the line at kd = {kd}");
    }
}

#[test]
fn a_start_map_matches_its_reference_image() {
    // A small start map of book-sim with the region (5.32), on the CPU (the same cells
    // on any machine), drawn at 640 x 480.
    let scenario = Scenario::preset("book-sim").expect("preset");
    let spec = MapSpec {
        x: axis("initial.q1:-3.1416:3.1416"),
        y: axis("initial.q2:-3.1416:3.1416"),
        width: 16,
        height: 16,
        duration: 2.0,
    };
    let map = run_cpu(&scenario, &spec).expect("CPU map");
    let frame = frame_maker()
        .render_map(&map, &scenario, "CPU f64", [640, 480])
        .expect("drawn");
    snapshot::check_snapshot("map_start", frame.size, &frame.rgba);
}

/// A bad `basin` input: exit code 2, the message, and no PNG or CSV left behind.
#[track_caller]
fn assert_rejected(args: &[&str], message: &str) {
    let mut all = vec!["basin"];
    all.extend_from_slice(args);
    assert_rejected_with(&all, &[("--out", "map.png"), ("--csv", "map.csv")], message);
}

const Q1: &str = "initial.q1:-3.1416:3.1416";
const Q2: &str = "initial.q2:-3.1416:3.1416";

#[test]
fn basin_rejects_bad_input_with_exit_code_2() {
    assert_rejected(
        &["--x", "initial.q9:0:1", "--y", Q2],
        "unknown key 'initial.q9'; the numeric keys are: ",
    );
    assert_rejected(&["--x", Q1, "--y", "gains.kd"], "expected KEY:MIN:MAX");
    assert_rejected(
        &["--x", "swing.law:0:1", "--y", Q2],
        "swing.law is one of energy, pfl, pfl-energy, trajectory, none and cannot be swept; the numeric keys are: params.theta1",
    );
    assert_rejected(&["--x", Q1, "--y", "gains.kd:a:2"], "'a' is not a finite number");
    assert_rejected(&["--x", "gains.ke:40:1", "--y", Q2], "empty or inverted range");
    assert_rejected(&["--x", "gains.ke:1:1", "--y", Q2], "empty or inverted range");
    assert_rejected(&["--x", Q1, "--y", Q1], "both axes sweep initial.q1");
    assert_rejected(&["--x", Q1, "--y", Q2, "--grid", "0"], "zero grid");
    assert_rejected(&["--x", Q1, "--y", Q2, "--grid", "8x0"], "zero grid");
    assert_rejected(&["--x", Q1, "--y", Q2, "--grid", "big"], "expected N or WxH");
    assert_rejected(
        &["--x", Q1, "--y", Q2, "--grid", "5000"],
        "more than the 16777216 a map may have",
    );
    assert_rejected(
        &["--x", Q1, "--y", Q2, "--duration", "-1"],
        "--duration -1: must be a positive number",
    );
    assert_rejected(
        &["--x", "gains.ke:-5:5", "--y", Q2, "--grid", "4"],
        "gains.ke = -3.75 at the centre of a cell: out of range; gains.ke must be in (0, 1e6]",
    );
    assert_rejected(&["--x", Q1, "--y", Q2, "--scenario", "nope"], "unknown scenario 'nope'");
    assert_rejected(&["--x", Q1, "--y", Q2, "--size", "10x10"], "--size 10x10");
    assert_rejected(
        &["--x", Q1, "--y", Q2, "--lanes", "avx2"],
        "--lanes chooses how the CPU batch runs: use it with --backend cpu (or --compare)",
    );
    assert_rejected(
        &["--x", Q1, "--y", Q2, "--backend", "cpu", "--lanes", "sse"],
        "invalid value 'sse' for '--lanes <KIND>'",
    );
    assert_rejected(
        &["--x", Q1, "--y", Q2, "--backend", "cpu", "--precision", "f64"],
        "--precision f64: it chooses the GPU batch's float type; use it with --backend gpu or --compare (the CPU batch is always f64)",
    );
    assert_rejected(
        &["--x", Q1, "--y", Q2, "--precision", "f16"],
        "invalid value 'f16' for '--precision <TYPE>'",
    );
}

#[test]
fn basin_writes_the_csv_and_the_png() {
    let dir = tempfile::tempdir().expect("temp dir");
    let png = dir.path().join("map.png");
    let csv = dir.path().join("map.csv");
    for backend in ["cpu", "gpu"] {
        let o = pendubot(&[
            "basin",
            "--x",
            "initial.q1:0.6:2.6",
            "--y",
            "initial.q2:-1.2:1.2",
            "--grid",
            "5x4",
            "--duration",
            "1",
            "--backend",
            backend,
            "--out",
            png.to_str().expect("utf-8"),
            "--size",
            "480x360",
            "--csv",
            csv.to_str().expect("utf-8"),
        ]);
        assert!(o.status.success(), "{backend}: {}", stderr(&o));
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(stdout.contains("20 cells on"), "{stdout}");
        let text = std::fs::read_to_string(&csv).expect("csv");
        let mut lines = text.lines();
        assert_eq!(
            lines.next(),
            Some("initial.q1,initial.q2,switch_time,balanced,diverged_in,peak_tau,min_denominator")
        );
        let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        assert_eq!(rows.len(), 20);
        assert!(rows.iter().all(|r| r.len() == 7));
        assert!(rows.iter().all(|r| ["", "swing", "balance"].contains(&r[4])), "{text}");
        // Some starts are caught at once, others not within 1 s (empty switch_time).
        assert!(rows.iter().any(|r| r[2].is_empty()), "{text}");
        assert!(rows.iter().any(|r| !r[2].is_empty()), "{text}");
        let (w, h, pixels) = snapshot::read_png(&png).expect("a PNG");
        assert_eq!((w, h), (480, 360));
        // The picture: grey cells that never swung up, the colour bar's late end.
        for colour in [rgb(NEVER), rgb(time_colour(1.0))] {
            let n = pixels
                .chunks_exact(4)
                .filter(|p| near([p[0], p[1], p[2]], colour, 2))
                .count();
            assert!(n >= 20, "{backend}: {n} pixels of {colour:?}");
        }
    }
}

#[test]
fn the_gpu_batch_tells_of_its_cells_after_each_dispatch() {
    let scenario = Scenario::preset("book-sim").expect("preset");
    let spec = start_map(7, 1.0);
    // 1000 steps in dispatches of 100: ten moves of the 49 cells' progress, then the
    // batch.
    let options = GpuBatchOptions {
        steps_per_dispatch: 100,
        ..GpuBatchOptions::default()
    };
    let told = std::cell::RefCell::new(Vec::new());
    let mut batches = 0;
    batch::run_gpu_cells_told(
        &software_gpu(),
        &scenario,
        &spec,
        options,
        0..spec.cells(),
        &mut |_, outcomes| {
            batches += 1;
            let sum: usize = told.borrow().iter().sum();
            assert_eq!(sum, outcomes.len(), "told of every cell before the batch is handed on");
            Ok(())
        },
        &mut |n| told.borrow_mut().push(n),
        Stop::process(),
    )
    .expect("map");
    let told = told.into_inner();
    assert_eq!(batches, 1);
    assert_eq!(told.iter().sum::<usize>(), 49, "{told:?}");
    assert_eq!(told.len(), 10, "{told:?}");
    assert!(told.iter().all(|&n| (4..=5).contains(&n)), "{told:?}");
}
