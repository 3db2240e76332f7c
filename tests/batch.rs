//! The batch simulator: GPU (f32) against CPU (f64), the CPU against the core simulator,
//! split batches, the heatmap, and `pendubot basin` through the real binary.

use std::collections::HashSet;
use std::path::Path;
mod common;
use common::{assert_rejected_with, pendubot, stderr};

use pendubot::batch::{
    self, Axis, GpuBatchOptions, MapSpec, OutcomeClass, cell_scenario, heatmap_rgba, run_cpu, run_gpu, run_gpu_with,
    simulate_cell,
};
use pendubot::control::Mode;
use pendubot::gpu::Gpu;
use pendubot::scenario::Scenario;

/// The software adapter the tests run on; no adapter is a failure, never a skip.
fn software_gpu() -> Gpu {
    let gpu = pendubot::gpu::headless(None)
        .unwrap_or_else(|e| panic!("the batch tests need a software adapter (lavapipe or llvmpipe): {e}"));
    let info = gpu.adapter.get_info();
    assert_eq!(
        info.device_type,
        wgpu::DeviceType::Cpu,
        "expected a software adapter, got {}",
        pendubot::gpu::describe(&info)
    );
    gpu
}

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

/// Starts inside the switching box that the book's K cannot hold (its basin at rest
/// reaches only |q2| = 0.25, physics.md fact 4): the balancer takes over at t = 0 and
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
    let gpu = software_gpu();
    let whole = run_gpu(&gpu, &scenario, &spec).expect("GPU map");
    let split = run_gpu_with(
        &gpu,
        &scenario,
        &spec,
        GpuBatchOptions {
            steps_per_dispatch: 333,
            max_cells_per_batch: 10,
            ..GpuBatchOptions::default()
        },
    )
    .expect("split GPU map");
    assert_eq!(whole, split);
}

#[test]
fn heatmap_has_the_requested_size_and_shows_the_boundary() {
    let scenario = Scenario::preset("book-sim").expect("preset");
    let spec = MapSpec {
        x: axis("gains.ke:1:40"),
        y: axis("gains.kd:0.1:2"),
        width: 6,
        height: 5,
        duration: 0.5,
    };
    let map = run_cpu(&scenario, &spec).expect("CPU map");
    let (rgba, w, h) = heatmap_rgba(&map, &scenario, "CPU", 640, 480);
    assert_eq!((w, h, rgba.len()), (640, 480, 640 * 480 * 4));
    let distinct: HashSet<&[u8]> = rgba.chunks_exact(4).collect();
    assert!(distinct.len() > 20, "{} colours", distinct.len());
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
        "gains.ke = -3.75: gains.ke: must be positive",
    );
    assert_rejected(&["--x", Q1, "--y", Q2, "--scenario", "nope"], "unknown scenario 'nope'");
    assert_rejected(&["--x", Q1, "--y", Q2, "--size", "10x10"], "--size 10x10");
}

fn read_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).expect("png exists")));
    let mut reader = decoder.read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut buf).expect("png frame");
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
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
        let (w, h, pixels) = read_png(&png);
        assert_eq!((w, h), (480, 360));
        assert!(pixels.chunks_exact(4).any(|p| p != &pixels[..4]), "uniform PNG");
    }
}
