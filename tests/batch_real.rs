//! The GPU batch simulates the real plant as the CPU does: the plant apart
//! from the controller's model, Coulomb friction and a rotor, sensors with the core's
//! noise, delay and speed estimation, the motor, pulses and the re-engaging swing-up.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use std::collections::HashSet;

use pendubot_batch::{self as batch, Axis, BatchError, Map, MapSpec, OutcomeClass, run_cpu, run_gpu};
use pendubot_core::control::Mode;
use pendubot_core::scenario::Scenario;
use pendubot_core::sim::{Channel, gaussians, pcg4d};

mod common;
use common::{gpu_map_whole_and_split, gpu_map_whole_and_split_in, software_gpu};

fn axis(text: &str) -> Axis {
    Axis::parse(text).expect("a valid axis")
}

/// A start map near the top for the real plant's tests: some starts are caught at once,
/// some swing through the box first, some never reach it.
fn near_top_map(n: usize, duration: f64) -> MapSpec {
    MapSpec {
        x: axis("initial.q1:1.1:2.0"),
        y: axis("initial.q2:-0.7:0.7"),
        width: n,
        height: n,
        duration,
    }
}

/// book-sim with the keys set.
fn book_sim_with(keys: &[&str]) -> Scenario {
    let mut scenario = Scenario::preset("book-sim").expect("preset");
    for key in keys {
        scenario.set(key).unwrap_or_else(|e| panic!("{key}: {e}"));
    }
    scenario
}

/// CPU and GPU classes agree on nearly every cell, and every cell that differs lies
/// at a boundary between outcomes; returns the CPU's map.
#[track_caller]
fn assert_maps_agree(on_gpu: &Map, on_cpu: &Map, at_least: f64) {
    let a = batch::agreement(on_gpu, on_cpu);
    assert!(
        a.fraction() >= at_least,
        "GPU and CPU agree on only {:.1}% of cells: {:?} (GPU {:?}, CPU {:?})",
        100.0 * a.fraction(),
        a.differing,
        on_gpu.counts(),
        on_cpu.counts()
    );
    assert_eq!(
        a.differing_at_boundary,
        a.differing.len(),
        "cells that differ away from any boundary: {:?}",
        a.differing
    );
}

/// The GPU simulates the same real plant as the CPU. A plant 5% heavier in
/// link 2 than the controller thinks, with Coulomb friction at the shoulder, read by
/// 4096-count encoders with noisy speeds 3 control periods late (1 kHz control, 2 kHz
/// integration), driven by a lagging motor that saturates at 2.5 N m.
#[test]
fn gpu_and_cpu_agree_on_a_noisy_delayed_saturated_plant() {
    let limit = 2.5;
    let scenario = book_sim_with(&[
        "sim.dt=0.0005",
        "sim.control_period=0.001",
        "sensor.delay=0.003",
        "sensor.noise_dq1=0.01",
        "sensor.encoder_counts=4096",
        "actuator.response=0.8",
        &format!("actuator.torque_limit={limit}"),
        "friction.coulomb_shoulder=0.002",
        "plant.scale.theta5=1.05",
    ]);
    let spec = near_top_map(24, 5.0);
    let gpu = software_gpu();
    let on_gpu = run_gpu(&gpu, &scenario, &spec).expect("GPU map");
    let on_cpu = run_cpu(&scenario, &spec).expect("CPU map");
    // Not trivially one class: three classes, none with more than 90% of the cells.
    let c = on_cpu.counts();
    let classes: HashSet<OutcomeClass> = on_cpu.cells.iter().map(|o| o.class()).collect();
    let largest = c.balanced.max(c.lost).max(c.never).max(c.diverged);
    assert!(
        classes.len() >= 3 && largest <= 518,
        "the test map is too uniform: {c:?}"
    );
    assert_maps_agree(&on_gpu, &on_cpu, 0.97);
    // The effects act on the GPU: the same map of the book's plant differs.
    let book = run_gpu(&gpu, &Scenario::preset("book-sim").expect("preset"), &spec).expect("GPU map");
    let changed = batch::agreement(&on_gpu, &book).differing.len();
    assert!(changed >= 20, "only {changed} cells differ from the book's plant");
    // The motor saturates on both, and never beyond its limit.
    for (backend, map) in [("GPU", &on_gpu), ("CPU", &on_cpu)] {
        let saturated = map.cells.iter().filter(|o| o.peak_tau >= limit - 1e-6).count();
        assert!(
            saturated >= 50,
            "{backend}: only {saturated} cells reach the torque limit"
        );
        assert!(
            map.cells.iter().all(|o| o.peak_tau <= limit + 1e-6),
            "{backend}: a torque beyond the limit"
        );
    }
    // Where both switched soon, they switched at about the same control instant.
    for (g, c) in on_gpu.cells.iter().zip(&on_cpu.cells) {
        if let (Some(tg), Some(tc)) = (g.switch_time, c.switch_time)
            && tc < 1.0
        {
            assert!((tg - tc).abs() < 0.05, "switch at {tg} on the GPU, {tc} on the CPU");
        }
    }
}

/// The effects the map above leaves out: speeds from the encoders by a low-passed
/// backward difference, torque noise, a rotor the controller does not know, Coulomb
/// friction at the elbow, a kick on link 2 and the re-engaging swing-up.
#[test]
fn gpu_and_cpu_agree_on_the_other_effects() {
    let scenario = book_sim_with(&[
        "sim.control_period=0.002",
        "sensor.speed=difference",
        "sensor.speed_cutoff=20",
        "sensor.encoder_counts=65536",
        "actuator.torque_noise=0.02",
        "plant.rotor_inertia=1e-5",
        "plant.gear_ratio=6",
        "friction.coulomb_elbow=0.001",
        "disturbance.pulse=[{ joint = \"elbow\", t = 2, width = 0.05, amplitude = 0.2 }]",
        "switch.reswing=true",
    ]);
    let spec = near_top_map(16, 5.0);
    let gpu = software_gpu();
    let on_gpu = run_gpu(&gpu, &scenario, &spec).expect("GPU map");
    let on_cpu = run_cpu(&scenario, &spec).expect("CPU map");
    let c = on_cpu.counts();
    assert!(c.lost >= 20 && c.never >= 20, "the test map is too uniform: {c:?}");
    assert_maps_agree(&on_gpu, &on_cpu, 0.97);
    let book = run_gpu(&gpu, &Scenario::preset("book-sim").expect("preset"), &spec).expect("GPU map");
    let changed = batch::agreement(&on_gpu, &book).differing.len();
    assert!(changed >= 20, "only {changed} cells differ from the book's plant");
}

/// Over a short swing-up, before f32 and f64 part, the GPU's real plant follows the
/// CPU's closely: the peak torque and the smallest denominator of (5.33) are numbers
/// of the whole trajectory, and each effect moves them far more than f32 does.
#[test]
fn short_runs_of_a_real_plant_follow_the_cpus() {
    let spec = MapSpec {
        x: axis("initial.q1:-0.5:0.5"),
        y: axis("initial.q2:-0.5:0.5"),
        width: 4,
        height: 4,
        duration: 1.0,
    };
    let gpu = software_gpu();
    let book = run_cpu(&Scenario::preset("book-sim").expect("preset"), &spec).expect("CPU map");
    let pulses = "disturbance.pulse=[{ joint = \"shoulder\", t = 0.3, width = 0.05, amplitude = 0.5 }, \
                  { joint = \"elbow\", t = 0.6, width = 0.03, amplitude = -0.3 }]";
    for keys in [
        // Continuous feedback on a plant the controller does not know in full.
        vec![
            "plant.scale.theta3=0.95",
            "plant.rotor_inertia=7.659297952841183e-05",
            "plant.gear_ratio=6",
            "friction.shoulder=0.001",
            "friction.coulomb_shoulder=0.01",
            "friction.coulomb_elbow=0.01",
            pulses,
        ],
        // Sampled, through noisy, late, differenced sensors and a noisy, lagging motor.
        vec![
            "sim.control_period=0.002",
            "sensor.delay=0.004",
            "sensor.speed=difference",
            "sensor.speed_cutoff=50",
            "sensor.noise_q1=0.001",
            "sensor.noise_dq2=0.05",
            "actuator.torque_noise=0.1",
            "actuator.response=0.6",
            "plant.seed=3",
        ],
    ] {
        let scenario = book_sim_with(&keys);
        let on_gpu = run_gpu(&gpu, &scenario, &spec).expect("GPU map");
        let on_cpu = run_cpu(&scenario, &spec).expect("CPU map");
        let mut moved = 0;
        for ((g, c), b) in on_gpu.cells.iter().zip(&on_cpu.cells).zip(&book.cells) {
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-3 * (1.0 + b.abs());
            assert!(
                close(g.peak_tau, c.peak_tau) && close(g.min_denominator, c.min_denominator),
                "{keys:?}: GPU {g:?}, CPU {c:?}"
            );
            // Ten times the tolerance.
            let apart = |a: f64, b: f64| (a - b).abs() > 1e-2 * (1.0 + b.abs());
            if apart(c.peak_tau, b.peak_tau) || apart(c.min_denominator, b.min_denominator) {
                moved += 1;
            }
        }
        assert!(
            moved >= 12,
            "{keys:?}: only {moved} of 16 cells differ from the book's plant"
        );
    }
}

/// A kick knocks the balanced arm out of the balancer's reach: without re-engaging it
/// runs away in balance mode; with `switch.reswing` the swing-up takes over instead,
/// on the GPU as on the CPU.
#[test]
fn the_swing_up_re_engages_on_the_gpu_as_on_the_cpu() {
    let spec = MapSpec {
        x: axis("initial.q1:1.5:1.65"),
        y: axis("initial.q2:-0.1:0.1"),
        width: 4,
        height: 4,
        duration: 3.0,
    };
    let gpu = software_gpu();
    let kick = "disturbance.pulse=[{ joint = \"elbow\", t = 1, width = 0.05, amplitude = 0.6 }]";
    // The lost box, or a lost box too large to matter and a level of e^T P e instead.
    let by_level = [
        "switch.lost_q1=1000",
        "switch.lost_q2=1000",
        "switch.lost_dq1=10000",
        "switch.lost_dq2=10000",
        "switch.lost_level=10",
    ];
    for (reswing, rule) in [(false, &[][..]), (true, &[][..]), (true, &by_level[..])] {
        let mut keys = vec![kick.to_string(), format!("switch.reswing={reswing}")];
        keys.extend(rule.iter().map(|k| k.to_string()));
        let keys: Vec<&str> = keys.iter().map(String::as_str).collect();
        let scenario = book_sim_with(&keys);
        for (backend, map) in [
            ("CPU", run_cpu(&scenario, &spec).expect("CPU map")),
            ("GPU", run_gpu(&gpu, &scenario, &spec).expect("GPU map")),
        ] {
            for o in &map.cells {
                // Every start lies in the box: balanced from t = 0 until the kick.
                assert_eq!(o.switch_time, Some(0.0), "{backend}: {o:?}");
                assert_eq!(o.class(), OutcomeClass::Lost, "{backend}: {o:?}");
                let expected = (!reswing).then_some(Mode::Balance);
                assert_eq!(o.diverged_in, expected, "{backend}, reswing {reswing}: {o:?}");
            }
        }
    }
}

/// Through a sensor, the supervisor decides at each control instant on what it reads,
/// before the torque: a start in the box is balanced from the first instant, and the
/// swing-up law never runs.
#[test]
fn through_a_sensor_the_switch_comes_before_the_torque() {
    let spec = MapSpec {
        x: axis("initial.q1:1.5:1.65"),
        y: axis("initial.q2:-0.1:0.1"),
        width: 2,
        height: 2,
        duration: 0.5,
    };
    let scenario = book_sim_with(&["sim.control_period=0.002", "sensor.delay=0.006", "sensor.noise_q1=1e-4"]);
    let gpu = software_gpu();
    for (backend, map) in [
        ("CPU", run_cpu(&scenario, &spec).expect("CPU map")),
        ("GPU", run_gpu(&gpu, &scenario, &spec).expect("GPU map")),
    ] {
        for o in &map.cells {
            assert_eq!(o.switch_time, Some(0.0), "{backend}: {o:?}");
            assert_eq!(o.min_denominator, f64::INFINITY, "{backend}: the swing-up ran: {o:?}");
        }
    }
}

/// The GPU draws the core's noise: the same pcg4d words for the same seed, instant and
/// channel, and the same Box-Muller normals of them (to f32).
#[test]
fn the_gpu_draws_the_cores_noise() {
    let gpu = software_gpu();
    for (seed, first, channel) in [
        (0, 0, Channel::Sensor),
        (7, 0, Channel::Torque),
        (0xdead_beef, u32::MAX - 999, Channel::Sensor),
    ] {
        let drawn = batch::noise_on_gpu(&gpu, seed, first, 1000, channel).expect("noise");
        assert_eq!(drawn.len(), 1000);
        for (k, draw) in drawn.iter().enumerate() {
            let (words, z) = (&draw.words, &draw.normals);
            let instant = first + k as u32;
            let want = pcg4d([seed, instant, channel as u32, 0x9e37_79b9]);
            assert_eq!(*words, want, "seed {seed}, instant {instant}");
            let cpu = gaussians(seed, u64::from(instant), channel);
            for (g, c) in z.iter().zip(cpu) {
                assert!(
                    (f64::from(*g) - c).abs() < 2e-4 * (1.0 + c.abs()),
                    "seed {seed}, instant {instant}: {z:?} on the GPU, {cpu:?} on the CPU"
                );
            }
        }
    }
}

/// The shader keeps a fixed number of pulses and a bounded delay ring: more is refused
/// with the reason, before anything runs.
#[test]
fn a_real_plant_beyond_the_shaders_limits_is_refused() {
    let gpu = software_gpu();
    let spec = near_top_map(2, 0.1);
    let pulse = "{ joint = \"elbow\", t = 1.0, width = 0.05, amplitude = 0.1 }";
    let pulses = [pulse; batch::MAX_GPU_PULSES + 1].join(", ");
    let scenario = book_sim_with(&[&format!("disturbance.pulse=[{pulses}]")]);
    let err = run_gpu(&gpu, &scenario, &spec).unwrap_err();
    assert!(matches!(err, BatchError::TooManyPulses { pulses: 9 }), "{err}");
    // The CPU takes them.
    run_cpu(&scenario, &spec).expect("CPU map");
    let periods = batch::MAX_GPU_DELAY_PERIODS;
    let at = |periods: u32| {
        book_sim_with(&[
            "sim.control_period=0.002",
            &format!("sensor.delay={}", 0.002 * f64::from(periods)),
        ])
    };
    run_gpu(&gpu, &at(periods), &spec).expect("the longest delay");
    let err = run_gpu(&gpu, &at(periods + 1), &spec).unwrap_err();
    assert!(matches!(err, BatchError::DelayTooLong { periods: 65 }), "{err}");
    assert!(err.to_string().contains("at most 64"), "{err}");
}

/// A real plant's state between dispatches and batches (the delay ring, the filter)
/// stays the cell's own: split runs give the same map.
#[test]
fn split_batches_of_a_real_plant_give_the_same_map() {
    let scenario = book_sim_with(&[
        "sim.control_period=0.002",
        "sensor.delay=0.01",
        "sensor.speed=difference",
        "sensor.speed_cutoff=30",
        "sensor.noise_q1=0.001",
        "actuator.response=0.7",
    ]);
    let spec = MapSpec {
        x: axis("gains.ke:2:30"),
        y: axis("initial.q2:-1:1"),
        width: 9,
        height: 7,
        duration: 1.0,
    };
    let gpu = software_gpu();
    let whole = gpu_map_whole_and_split(&gpu, &scenario, &spec);
    // And the delay matters: without it the map differs.
    let undelayed = {
        let mut s = scenario.clone();
        s.set("sensor.delay=0").expect("delay");
        run_gpu(&gpu, &s, &spec).expect("GPU map")
    };
    assert_ne!(whole.cells, undelayed.cells);
}

/// In f64 the GPU batch follows the CPU to round-off: for the book's loop and for a real
/// plant with every effect on, every cell has the CPU's outcome and switch step, and
/// its peak torque and smallest denominator agree to 1e-9 (measured on lavapipe: 4e-12
/// at most; the shader's operations are not the CPU's in the same order, so the last
/// bits differ in most cells); whole and split alike.
#[test]
fn in_f64_the_gpu_map_follows_the_cpu_to_round_off() {
    let gpu = software_gpu();
    let real = book_sim_with(&[
        "plant.scale.theta5=1.05",
        "plant.rotor_inertia=1e-5",
        "friction.coulomb_shoulder=0.002",
        "friction.elbow=0.001",
        "sim.control_period=0.002",
        "sensor.encoder_counts=4096",
        "sensor.speed=difference",
        "sensor.speed_cutoff=50",
        "sensor.noise_q1=0.0005",
        "sensor.noise_dq2=0.01",
        "sensor.delay=0.004",
        "actuator.response=0.8",
        "actuator.torque_noise=0.02",
        "actuator.torque_limit=2.5",
        "disturbance.pulse=[{ joint = \"elbow\", t = 0.5, width = 0.05, amplitude = 0.2 }]",
        "switch.reswing=true",
        "plant.seed=3",
    ]);
    let near = |a: f64, b: f64| a == b || ((a - b) / b).abs() < 1e-9;
    for (name, scenario, duration) in [("book-sim", book_sim_with(&[]), 4.0), ("real", real, 2.0)] {
        let spec = near_top_map(8, duration);
        let on_gpu = gpu_map_whole_and_split_in(&gpu, &scenario, &spec, batch::Precision::F64);
        let on_cpu = run_cpu(&scenario, &spec).expect("CPU map");
        let classes: HashSet<OutcomeClass> = on_cpu.cells.iter().map(|o| o.class()).collect();
        assert!(classes.len() >= 2, "{name}: one class only, {:?}", on_cpu.counts());
        for (i, (g, c)) in on_gpu.cells.iter().zip(&on_cpu.cells).enumerate() {
            let same = g.class() == c.class()
                && g.switch_time == c.switch_time
                && near(g.peak_tau, c.peak_tau)
                && near(g.min_denominator, c.min_denominator);
            assert!(same, "{name}, cell {i}: GPU {g:?}, CPU {c:?}");
        }
    }
}
