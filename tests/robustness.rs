//! The robustness protocol: each criterion's perturbation as specified (a hand-checked
//! run setup each), the success test, the score arithmetic, seeds, and the command.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use std::f64::consts::FRAC_PI_2;

use pendubot_batch::robustness::{Engine, Judge, Protocol, RunRecord, RunSpec, Success, SuccessKind, scores};
use pendubot_core::model::State;
use pendubot_core::scenario::Scenario;
use pendubot_core::sim::Joint;

mod common;
use common::{assert_rejected_with, pendubot, stderr};

/// Design A.0, model 2.0 (docs/physics.md, "The DFKI pendubot"), as the DFKI platform
/// gives it.
const M1: f64 = 0.5593806151425046;
const M2: f64 = 0.6043459469186889;
const L1: f64 = 0.3;
const R1: f64 = 0.3;
const R2: f64 = 0.18377686083653508;
const I1: f64 = 0.053470810264216295;
const I2: f64 = 0.02392374528789766;
/// Its thetas, from docs/physics.md.
const THETA: [f64; 5] = [
    0.10786194548689829,
    0.02392374528789766,
    0.033319440295199974,
    0.3491179686183581,
    0.11106480098399991,
];

/// The dfki-pendubot preset's controller (kP 3, kD 0.2, kE 0.05, Riccati, reswing).
fn controller() -> Scenario {
    let mut s = Scenario::preset("book-sim").expect("preset");
    for set in ["gains.kp=3", "gains.kd=0.2", "gains.ke=0.05", "switch.reswing=true"] {
        s.set(set).expect("key");
    }
    s
}

fn engine(protocol: &str) -> Engine {
    Engine::new(Protocol::load(protocol).expect("protocol"), &controller(), 7).expect("engine")
}

/// The spec of criterion `name`, sweep `sweep`, level, repetition.
fn spec(engine: &Engine, name: &str, sweep: usize, level: u32, repetition: u32) -> RunSpec {
    let c = engine
        .protocol()
        .criteria
        .iter()
        .position(|c| c.name == name)
        .expect("criterion");
    *engine
        .specs()
        .iter()
        .find(|s| s.criterion == c && s.sweep == sweep && s.level == level && s.repetition == repetition)
        .expect("run")
}

#[track_caller]
fn close(a: f64, b: f64) {
    assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0), "{a} != {b}");
}

#[test]
fn every_run_keeps_the_nominal_model_the_step_the_hold_the_limit_and_the_start() {
    let e = engine("dfki-v1");
    assert_eq!(e.specs().len(), 672);
    for spec in e.specs().iter().step_by(37) {
        let s = e.setup(spec).expect("setup");
        for (t, want) in s.control_params.theta.iter().zip(THETA) {
            close(*t, want);
        }
        assert_eq!(s.config.dt, 0.002);
        assert_eq!(s.config.hold_steps, Some(1));
        assert_eq!(s.config.torque_limit, Some(6.0));
        assert_eq!(s.initial, State::new(-FRAC_PI_2, 0.0, 0.0, 0.0));
        assert_eq!(s.duration, 10.0);
    }
}

#[test]
fn a_lower_torque_limit_of_the_controller_stays_a_higher_one_is_cut() {
    for (limit, want) in [(3.0, 3.0), (10.0, 6.0), (0.0, 6.0)] {
        let mut s = controller();
        s.set(&format!("actuator.torque_limit={limit}")).expect("key");
        let e = Engine::new(Protocol::load("dfki-v1").expect("v1"), &s, 0).expect("engine");
        let setup = e.setup(&e.specs()[0]).expect("setup");
        assert_eq!(setup.config.torque_limit, Some(want), "{limit}");
    }
}

#[test]
fn the_model_criterion_perturbs_the_plant_as_published() {
    let e = engine("dfki-v1");
    // Ir level 5 of 21: 5 x 1e-4 / 20 = 2.5e-5, with gr = 6.
    let s = e.setup(&spec(&e, "model", 0, 5, 0)).expect("setup");
    close(s.model.rotor.inertia, 2.5e-5);
    assert_eq!(s.model.rotor.gear_ratio, 6.0);
    // m1 r1 through r1, level 20: r1 x 1.25, only theta4 changes.
    let s = e.setup(&spec(&e, "model", 1, 20, 0)).expect("setup");
    let p = s.model.params.theta;
    close(p[3], M1 * R1 * 1.25 + M2 * L1);
    for i in [0, 1, 2, 4] {
        close(p[i], THETA[i]);
    }
    // I1 level 0: 0.75 I1 about the joint.
    let p = e.setup(&spec(&e, "model", 2, 0, 0)).expect("setup").model.params.theta;
    close(p[0], 0.75 * I1 + M2 * L1 * L1);
    // m2 r2 through r2, level 0.
    let p = e.setup(&spec(&e, "model", 3, 0, 0)).expect("setup").model.params.theta;
    close(p[2], M2 * L1 * R2 * 0.75);
    close(p[4], M2 * R2 * 0.75);
    close(p[1], I2);
    // m2 level 0: 0.75 m2 with r2 and I2 kept.
    let p = e.setup(&spec(&e, "model", 4, 0, 0)).expect("setup").model.params.theta;
    let m2 = 0.75 * M2;
    close(p[0], I1 + m2 * L1 * L1);
    close(p[1], I2);
    close(p[2], m2 * L1 * R2);
    close(p[3], M1 * R1 + m2 * L1);
    close(p[4], m2 * R2);
    // I2 level 20: 1.25 I2.
    let p = e.setup(&spec(&e, "model", 5, 20, 0)).expect("setup").model.params.theta;
    close(p[1], 1.25 * I2);
    // b1 level 0 = -0.1, b2 level 20 = 0.1, cf1 level 0 = -0.2, cf2 level 15 = 0.1.
    assert_eq!(
        e.setup(&spec(&e, "model", 6, 0, 0)).expect("setup").model.friction,
        [-0.1, 0.0]
    );
    assert_eq!(
        e.setup(&spec(&e, "model", 7, 20, 0)).expect("setup").model.friction,
        [0.0, 0.1]
    );
    assert_eq!(
        e.setup(&spec(&e, "model", 8, 0, 0)).expect("setup").model.coulomb,
        [-0.2, 0.0]
    );
    let cf = e.setup(&spec(&e, "model", 9, 15, 0)).expect("setup").model.coulomb;
    close(cf[1], 0.1);
    assert_eq!(cf[0], 0.0);
    // The middle level of a scale is the nominal plant itself.
    let p = e.setup(&spec(&e, "model", 4, 10, 0)).expect("setup").model.params.theta;
    for (t, want) in p.iter().zip(THETA) {
        close(*t, want);
    }
}

#[test]
fn the_noise_step_and_delay_criteria_perturb_the_measurement_and_the_motor() {
    let e = engine("dfki-v1");
    // Velocity noise level 3: sigma 0.075 on both measured speeds, a seed per repetition.
    let a = e.setup(&spec(&e, "velocity_noise", 0, 3, 0)).expect("setup");
    let b = e.setup(&spec(&e, "velocity_noise", 0, 3, 1)).expect("setup");
    let n = a.hardware.sensor.noise;
    assert_eq!([n[0], n[1]], [0.0, 0.0]);
    close(n[2], 0.075);
    close(n[3], 0.075);
    assert_ne!(a.hardware.seed, b.hardware.seed);
    // Torque noise level 20: 1.1 N m on the applied torque.
    let s = e.setup(&spec(&e, "torque_noise", 0, 20, 9)).expect("setup");
    assert_eq!(s.hardware.motor.torque_noise, 1.1);
    assert_eq!(s.hardware.sensor.noise, [0.0; 4]);
    // Torque step response level 0: k = 0.1.
    let s = e.setup(&spec(&e, "torque_step_response", 0, 0, 0)).expect("setup");
    assert_eq!(s.hardware.motor.response, 0.1);
    // Time delay level 7: 0.014 s, seven periods of 2 ms.
    let s = e.setup(&spec(&e, "time_delay", 0, 7, 0)).expect("setup");
    assert_eq!(s.hardware.sensor.delay_periods, 7);
    let s = e.setup(&spec(&e, "time_delay", 0, 20, 0)).expect("setup");
    assert_eq!(s.hardware.sensor.delay_periods, 20);
}

#[test]
fn v2_has_its_plant_its_final_test_and_pulses_drawn_from_the_seed() {
    let e = engine("dfki-v2");
    assert_eq!(e.protocol().success.kind, SuccessKind::Final);
    assert_eq!(e.protocol().success.tolerance, [0.35, 0.35, 1.0, 1.0]);
    let s = e.setup(&e.specs()[0]).expect("setup");
    // Design C.1, model 1.0: theta2 = I2 about the joint, theta5 = m2 r2.
    close(s.control_params.theta[1], 0.05086984812807257);
    close(s.control_params.theta[4], 0.6255677234174437 * 0.25569305436052964);
    let runs: Vec<RunSpec> = e
        .specs()
        .into_iter()
        .filter(|r| e.protocol().criteria[r.criterion].name == "perturbations")
        .collect();
    assert_eq!(runs.len(), 50);
    let a = e.setup(&runs[0]).expect("setup").hardware.pulses;
    let b = e.setup(&runs[1]).expect("setup").hardware.pulses;
    assert_eq!(a.len(), 6);
    assert_eq!(a.iter().filter(|p| p.joint == Joint::Shoulder).count(), 3);
    assert_ne!(a, b);
    assert_eq!(a, engine("dfki-v2").setup(&runs[0]).expect("setup").hardware.pulses);
    // Other criteria have no pulses.
    assert!(s.hardware.pulses.is_empty());
}

#[test]
fn any_judges_every_state_final_only_the_last() {
    let success = |kind| Success {
        kind,
        tolerance: [0.1, 0.1, 0.5, 0.5],
    };
    let top = State::new(FRAC_PI_2 + 0.05, 0.4, -0.05, -0.4);
    let away = State::new(FRAC_PI_2 + 0.05, 0.6, 0.0, 0.0);
    // Through the box at t = 2 and out again.
    let through = [(0.0, away), (1.0, away), (2.0, top), (3.0, away)];
    let mut any = Judge::new(success(SuccessKind::Any));
    let mut fin = Judge::new(success(SuccessKind::Final));
    let mut stopped_at = None;
    for (t, x) in through {
        if any.observe(t, &x) && stopped_at.is_none() {
            stopped_at = Some(t);
        }
        fin.observe(t, &x);
    }
    assert!(any.success(false));
    assert_eq!(any.first_inside, Some(2.0));
    assert_eq!(stopped_at, Some(2.0), "any may stop at its first success");
    assert!(!fin.success(false), "final: the last state is outside");
    assert_eq!(fin.first_inside, Some(2.0));
    // Ending inside: both succeed, unless the run diverged before its end.
    let mut fin = Judge::new(success(SuccessKind::Final));
    fin.observe(0.0, &away);
    fin.observe(1.0, &top);
    assert!(fin.success(false));
    assert!(!fin.success(true));
    // Never inside.
    let mut any = Judge::new(success(SuccessKind::Any));
    any.observe(0.0, &away);
    assert!(!any.success(false));
}

/// Records of every run of `engine`, with success from `ok`.
fn records(engine: &Engine, ok: impl Fn(&RunSpec) -> bool) -> Vec<RunRecord> {
    engine
        .specs()
        .into_iter()
        .map(|spec| RunRecord {
            spec,
            success: ok(&spec),
            swing_up_time: None,
            peak_torque: 0.0,
        })
        .collect()
}

#[test]
fn the_scores_follow_each_rule_over_21_levels() {
    let e = engine("dfki-v2");
    let p = e.protocol();
    let name = |r: &RunSpec| p.criteria[r.criterion].name.as_str();
    let s = scores(
        p,
        &records(&e, |r| match name(r) {
            // 11 of the 21 levels of each of the ten parameters.
            "model" => r.level % 2 == 0,
            // Level L: min(L, 10) of 10 repetitions succeed; 5 of 10 fails, 6 passes.
            "velocity_noise" | "torque_noise" => r.repetition < r.level.min(10),
            "torque_step_response" => r.level < 7,
            "time_delay" => r.level == 0,
            "perturbations" => r.repetition < 20,
            other => panic!("{other}"),
        }),
    );
    let got: Vec<(&str, usize, usize)> = s.criteria.iter().map(|c| (c.name.as_str(), c.passed, c.of)).collect();
    assert_eq!(
        got,
        [
            ("model", 110, 210),
            ("velocity_noise", 15, 21),
            ("torque_noise", 15, 21),
            ("torque_step_response", 7, 21),
            ("time_delay", 1, 21),
            ("perturbations", 20, 50),
        ]
    );
    let mean = (110.0 / 210.0 + 2.0 * 15.0 / 21.0 + 7.0 / 21.0 + 1.0 / 21.0 + 0.4) / 6.0;
    close(s.overall, mean);
}

/// A small protocol (noise on the speeds, 3 levels of 4 repetitions) for real runs.
const SMALL: &str = r#"
name = "small"
horizon = 10.0
dt = 0.002
torque_limit = 6.0
[nominal]
"params.inertia_about" = "joint"
"params.m1" = 0.5593806151425046
"params.m2" = 0.6043459469186889
"params.l1" = 0.3
"params.l2" = 0.2
"params.lc1" = 0.3
"params.lc2" = 0.18377686083653508
"params.i1" = 0.053470810264216295
"params.i2" = 0.02392374528789766
"initial.q1" = -1.5707963267948966
[success]
kind = "any"
tolerance = [0.1, 0.1, 0.5, 0.5]
[[criterion]]
name = "velocity_noise"
title = "Velocity noise"
score = "majority"
repetitions = 4
[[criterion.sweep]]
keys = ["sensor.noise_dq1", "sensor.noise_dq2"]
from = 0.3
to = 0.5
levels = 3
"#;

#[test]
fn the_same_seed_gives_the_same_runs_another_seed_other_runs() {
    let protocol = Protocol::from_toml(SMALL, "small").expect("protocol");
    let run = |seed| {
        let e = Engine::new(protocol.clone(), &controller(), seed).expect("engine");
        e.run_cpu(&mut |_| Ok(())).expect("runs")
    };
    let a = run(1);
    assert_eq!(a.len(), 12);
    assert_eq!(a, run(1));
    assert_eq!(scores(&protocol, &a), scores(&protocol, &run(1)));
    // Noise this large moves the swing-up: another seed gives other times.
    let b = run(2);
    let times = |r: &[RunRecord]| r.iter().map(|r| r.swing_up_time).collect::<Vec<_>>();
    assert_ne!(times(&a), times(&b));
}

#[test]
fn a_malformed_protocol_file_is_exit_2_with_its_file_and_line() {
    let dir = tempfile::tempdir().expect("dir");
    // Each mistake, and the text on the line it is reported at.
    for (bad, at) in [
        // An unknown field.
        (SMALL.replace("levels = 3", "levels = 3\nlevles = 4"), "levles"),
        // A key that is not a scenario key.
        (SMALL.replace("\"params.l2\"", "\"params.l3\""), "params.l3"),
        // A value out of its key's range: the sweep's table.
        (SMALL.replace("from = 0.3", "from = -0.3"), "[[criterion.sweep]]"),
        // Not TOML.
        (SMALL.replace("[success]", "[success"), "[success"),
    ] {
        let line = bad[..bad.find(at).expect("marker")].matches('\n').count() + 1;
        let path = dir.path().join("bad.toml");
        std::fs::write(&path, bad).expect("write");
        let file = path.to_string_lossy().into_owned();
        let o = pendubot(&["robustness", "--protocol", &file]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(&file), "{err}");
        assert!(err.contains(&format!("line {line}")), "line {line}: {err}");
    }
    assert_rejected_with(
        &["robustness", "--protocol", "dfki-v9"],
        &[("--csv", "out.csv")],
        "unknown protocol 'dfki-v9'",
    );
    assert_rejected_with(
        &["robustness", "--precision", "f64"],
        &[("--csv", "out.csv")],
        "--precision f64: it chooses the GPU batch's float type; use it with --backend gpu (the CPU batch is always f64)",
    );
}

#[test]
fn the_command_writes_one_csv_row_per_run_and_the_scores_as_json() {
    let dir = tempfile::tempdir().expect("dir");
    let protocol = dir.path().join("small.toml");
    std::fs::write(&protocol, SMALL).expect("write");
    let csv = dir.path().join("runs.csv");
    let json = dir.path().join("scores.json");
    let p = |p: &std::path::Path| p.to_string_lossy().into_owned();
    let o = pendubot(&[
        "robustness",
        "--set",
        "gains.kp=3",
        "--set",
        "gains.kd=0.2",
        "--set",
        "gains.ke=0.05",
        "--protocol",
        &p(&protocol),
        "--csv",
        &p(&csv),
        "--json",
        &p(&json),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("| Velocity noise | Overall |"), "{out}");
    let rows: Vec<String> = std::fs::read_to_string(&csv)
        .expect("csv")
        .lines()
        .map(str::to_string)
        .collect();
    assert_eq!(
        rows[0],
        "criterion,parameter,level,value,repetition,success,swing_up_time,peak_torque"
    );
    assert_eq!(rows.len(), 13);
    let json = std::fs::read_to_string(&json).expect("json");
    assert!(json.starts_with("{\"velocity_noise\": "), "{json}");
    assert!(json.contains(", \"overall\": "), "{json}");
}

#[test]
fn ctrl_c_stops_the_runs_and_leaves_no_output() {
    let dir = tempfile::tempdir().expect("dir");
    let protocol = dir.path().join("long.toml");
    // Runs of 3000 s judged on their final state: minutes in all.
    let long = SMALL
        .replace("horizon = 10.0", "horizon = 3000.0")
        .replace("kind = \"any\"", "kind = \"final\"");
    std::fs::write(&protocol, long).expect("write");
    let csv = dir.path().join("runs.csv");
    let p = |p: &std::path::Path| p.to_string_lossy().into_owned();
    let child = common::command(&["robustness", "--protocol", &p(&protocol), "--csv", &p(&csv)])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    // The handlers are in place once the signal thread runs beside the main one.
    let pid = child.id();
    let threads = || {
        std::fs::read_to_string(format!("/proc/{pid}/status"))
            .ok()
            .and_then(|s| {
                s.lines()
                    .find_map(|l| l.strip_prefix("Threads:").map(|n| n.trim().to_string()))
            })
            .and_then(|n| n.parse::<u32>().ok())
            .unwrap_or(0)
    };
    assert!(common::wait_until(|| threads() >= 2), "never started");
    std::thread::sleep(std::time::Duration::from_millis(300));
    common::send_signal(pid, "INT");
    let started = std::time::Instant::now();
    let o = child.wait_with_output().expect("wait");
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(started.elapsed().as_secs() < 10, "stopped within the runs");
    assert!(!csv.exists());
}

#[test]
fn runs_in_parallel_and_in_turn_are_the_runs_alone() {
    let protocol = Protocol::from_toml(SMALL, "small").expect("protocol");
    let e = Engine::new(protocol, &controller(), 3).expect("engine");
    let all = e.run_cpu(&mut |_| Ok(())).expect("runs");
    let alone: Vec<RunRecord> = e.specs().into_iter().map(|s| e.run_one(s).expect("run")).collect();
    assert_eq!(all, alone);
}

/// `robustness` on the protocol `text` (written to a file), with `args` after it.
fn robustness_on(text: &str, args: &[&str]) -> std::process::Output {
    let dir = tempfile::tempdir().expect("dir");
    let protocol = dir.path().join("p.toml");
    std::fs::write(&protocol, text).expect("write");
    let mut all = vec![
        "robustness".to_string(),
        "--protocol".to_string(),
        protocol.to_string_lossy().into_owned(),
    ];
    all.extend(args.iter().map(|a| a.to_string()));
    let all: Vec<&str> = all.iter().map(String::as_str).collect();
    pendubot(&all)
}

/// The line of the first `marker` in `text`, from 1.
fn line_of(text: &str, marker: &str) -> usize {
    text[..text.find(marker).expect("marker")].matches('\n').count() + 1
}

#[test]
fn a_protocol_asking_for_more_runs_or_steps_than_it_may_is_refused_at_load_with_the_figure() {
    // Within every per-field limit (levels, repetitions), 10^10 runs: 3.2e11 bytes of
    // run specs alone.
    let many = SMALL
        .replace("repetitions = 4", "repetitions = 100000")
        .replace("levels = 3", "levels = 100000");
    let started = std::time::Instant::now();
    let o = robustness_on(&many, &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("10000000000 runs (levels x repetitions: velocity_noise 100000 x 100000), more than the 1000000 a protocol may have"),
        "{err}"
    );
    // 10^8 runs, the limit's hundredfold: refused as fast, no list of setups built.
    let hundred_million = SMALL
        .replace("repetitions = 4", "repetitions = 1000")
        .replace("levels = 3", "levels = 100000");
    let o = robustness_on(&hundred_million, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("100000000 runs"), "{}", stderr(&o));
    assert!(started.elapsed().as_secs() < 20, "refused only after work");
    // Steps: 12 runs of 10^12 steps.
    let long = SMALL
        .replace("horizon = 10.0", "horizon = 1e6")
        .replace("dt = 0.002", "dt = 1e-6");
    let e = Protocol::from_toml(&long, "long.toml").expect_err("too many steps");
    assert!(
        e.to_string().contains("12 runs of 1000000000000 steps (horizon 1000000 s at dt = 0.000001 s) is 1.200e13 steps, more than the 1.100e12 (2^40) a protocol may take"),
        "{e}"
    );
}

#[test]
fn a_sweep_of_a_key_the_protocol_owns_is_refused_naming_the_keys_a_sweep_may_name() {
    for key in ["sim.dt", "sim.duration", "sim.control_period", "plant.seed"] {
        let text = SMALL.replace(
            "keys = [\"sensor.noise_dq1\", \"sensor.noise_dq2\"]\nfrom = 0.3\nto = 0.5",
            &format!("keys = [\"{key}\"]\nfrom = 0.001\nto = 0.002"),
        );
        let e = Protocol::from_toml(&text, "p.toml").expect_err(key).to_string();
        assert!(
            e.contains(&format!(
                "line {}: criterion velocity_noise: {key} cannot be swept: the protocol owns it",
                line_of(&text, "[[criterion.sweep]]")
            )),
            "{e}"
        );
        assert!(e.contains("a sweep may name params.theta1, "), "{e}");
        assert!(e.contains(", sensor.noise_dq1, "), "{e}");
        let listed = &e[e.find("a sweep may name").expect("the list")..];
        assert!(!listed.contains("sim.") && !listed.contains("plant.seed"), "{e}");
        // The same key set with every level, or in the nominal plant.
        let text = SMALL.replace("levels = 3", &format!("levels = 3\nset = {{ \"{key}\" = 0.001 }}"));
        let e = Protocol::from_toml(&text, "p.toml").expect_err(key).to_string();
        assert!(e.contains(&format!("set: {key} cannot be swept")), "{e}");
        let text = SMALL.replace("[success]", &format!("\"{key}\" = 0.001\n[success]"));
        let e = Protocol::from_toml(&text, "p.toml").expect_err(key).to_string();
        assert!(
            e.contains(&format!(
                "line {}: nominal \"{key}\": ",
                line_of(&text, &format!("\"{key}\" = 0.001"))
            )),
            "{e}"
        );
    }
}

/// Names, titles and labels that break a format written by hand: a quote, a comma, a
/// backslash, a bar, non-ASCII text.
const HOSTILE: [(&str, &str); 3] = [
    ("name = \"velocity_noise\"", "name = 'a\"b,c\\d é'"),
    ("title = \"Velocity noise\"", "title = 'Velocity | noise \"x\"'"),
    (
        "keys = [\"sensor.noise_dq1\"",
        r#"label = "k, \"quoted\"\nnext"
keys = ["sensor.noise_dq1""#,
    ),
];

fn hostile() -> String {
    let mut text = SMALL.to_string();
    for (from, to) in HOSTILE {
        text = text.replace(from, to);
    }
    text
}

#[test]
fn hostile_names_come_out_as_valid_json_csv_and_markdown() {
    // The label spans two lines in the TOML but is one label: refused below. First
    // the one-line names.
    let text = hostile().replace(r#""k, \"quoted\"\nnext""#, r#""k, \"quoted\"""#);
    let o = robustness_on(&text, &["--json", "-"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).expect("valid JSON on standard output");
    let keys: Vec<&String> = json.as_object().expect("an object").keys().collect();
    assert_eq!(keys, ["a\"b,c\\d é", "overall"], "{json}");
    // The report went to standard error: the JSON is alone on standard output.
    let err = stderr(&o);
    let table: Vec<&str> = err.lines().filter(|l| l.starts_with('|')).collect();
    assert_eq!(table[0], "| Velocity \\| noise \"x\" | Overall |", "{err}");
    // A Markdown row has as many cells as its header: the bar is escaped.
    let cells = |l: &str| l.replace("\\|", "").matches('|').count();
    assert_eq!(cells(table[0]), cells(table[1]), "{err}");
    let o = robustness_on(&text, &["--csv", "-"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let mut reader = csv::Reader::from_reader(&o.stdout[..]);
    let rows: Vec<csv::StringRecord> = reader.records().map(|r| r.expect("a CSV row")).collect();
    assert_eq!(rows.len(), 12);
    for row in &rows {
        assert_eq!(row.len(), 8, "{row:?}");
        assert_eq!(&row[0], "a\"b,c\\d é");
        assert_eq!(&row[1], "k, \"quoted\"");
    }
    // A line break breaks every one of them: refused at load, with its line.
    let text = hostile();
    let o = robustness_on(&text, &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!(
            "line {}: criterion a\\\"b,c\\\\d é: label \"k, \\\"quoted\\\"\\nnext\" holds the control character '\\n'",
            line_of(&text, "[[criterion.sweep]]")
        )),
        "{err}"
    );
}

#[test]
fn dash_is_standard_output_for_the_csv_and_the_json_and_only_one_of_them() {
    let o = robustness_on(SMALL, &["--csv", "-", "--set", "gains.kp=3"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.starts_with("criterion,parameter,level,value,"), "{out}");
    assert_eq!(out.lines().count(), 13, "{out}");
    assert!(stderr(&o).contains("| Velocity noise | Overall |"), "{}", stderr(&o));
    assert!(!std::path::Path::new("-").exists(), "a file named - was written");
    let o = robustness_on(SMALL, &["--csv", "-", "--json", "-"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("--csv - and --json - both name standard output; give one of them a file"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn hold_true_is_the_default_and_hold_false_feeds_back_at_every_stage() {
    let text = include_str!("../assets/protocols/dfki-v1.toml");
    assert_eq!(text.matches("dt = 0.002\n").count(), 1);
    let mut held = Protocol::from_toml(&text.replace("dt = 0.002\n", "dt = 0.002\nhold = true\n"), "t.toml").unwrap();
    // The same protocol but for the nominal keys' lines, one further down.
    for (_, line) in &mut held.nominal {
        *line -= 1;
    }
    assert_eq!(held, Protocol::load("dfki-v1").unwrap());
    assert_eq!(engine("dfki-v1").nominal().sim.control_period, 0.002);
    let free = Protocol::from_toml(&text.replace("dt = 0.002\n", "dt = 0.002\nhold = false\n"), "t.toml").unwrap();
    let e = Engine::new(free, &controller(), 7).unwrap();
    assert_eq!(e.nominal().sim.control_period, 0.0);
    // The book's protocol feeds back continuously, on the book's plant, from figure 5.2's start.
    let book = engine("book");
    assert!(!book.protocol().hold);
    assert_eq!(book.nominal().sim.control_period, 0.0);
    assert_eq!(book.nominal().params.theta1, Some(0.034));
    assert_eq!(book.nominal().initial.q1, 0.0);
    assert_eq!(book.protocol().runs(), 7 * 11 + 11 * 5 + 11 * 5 + 11 + 11);
}
