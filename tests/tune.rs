//! `pendubot tune`: CMA-ES over scenario keys for the highest robustness score.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

mod common;
use common::{pendubot, stderr};

/// A small protocol: the DFKI pendubot, 10 s from hanging, one criterion of five
/// motor responses, so that a tune of a few evaluations runs in seconds.
const SMALL: &str = r#"
name = "small"
description = "five motor responses of the DFKI pendubot"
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
name = "torque_step_response"
title = "Torque step response"
score = "successes"

[[criterion.sweep]]
label = "k"
keys = ["actuator.response"]
from = 0.6
to = 1.4
levels = 5
"#;

fn run(args: &[&str]) -> (i32, String, String) {
    let o = pendubot(args);
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        stderr(&o),
    )
}

#[test]
fn a_tune_finds_a_score_at_least_the_starts_is_deterministic_and_writes_a_scenario() {
    let dir = tempfile::tempdir().expect("temp dir");
    let protocol = dir.path().join("small.toml");
    std::fs::write(&protocol, SMALL).expect("protocol");
    let protocol = protocol.to_str().expect("utf-8");
    let out = dir.path().join("best.toml");
    let out = out.to_str().expect("utf-8");
    let args = [
        "tune",
        "--scenario",
        "dfki-energy-pfl",
        "--protocol",
        protocol,
        "--keys",
        "swing.pfl_energy_kpos:0.2:5,swing.pfl_energy_ken:0.05:2",
        "--budget",
        "8",
        "--seed",
        "3",
        "--out",
        out,
    ];
    let (code, first, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    let score = |line: &str, prefix: &str| -> f64 {
        let after = &line[line.find(prefix).unwrap_or_else(|| panic!("{prefix} in {line}")) + prefix.len()..];
        after
            .split_whitespace()
            .next()
            .expect("a number")
            .parse()
            .expect("a number")
    };
    let lines: Vec<&str> = first.lines().collect();
    // The start (generation 0) is the scenario as it is; whole generations of 6 (CMA-ES's
    // population for two keys) follow while they fit in the budget: 1 + 6 <= 8.
    assert!(lines[1].starts_with("generation   0,    1 runs"), "{first}");
    assert!(lines[2].starts_with("generation   1,    7 runs"), "{first}");
    assert!(lines[3].starts_with("best overall"), "{first}");
    let (start, best) = (score(lines[1], "best "), score(lines[3], "best overall "));
    assert!(best >= start, "{first}");
    // The scenario written is a valid one with the best values.
    let text = std::fs::read_to_string(out).expect("the best scenario");
    assert!(text.contains("pfl_energy_kpos"), "{text}");
    let (code, _, err) = run(&["simulate", "--scenario", out, "--duration", "1"]);
    assert_eq!(code, 0, "{err}");
    // The same seed: the same search, line by line (times aside).
    let (_, second, _) = run(&args[..args.len() - 2]);
    let strip = |t: &str| -> Vec<String> {
        t.lines()
            .filter(|l| l.starts_with("generation") || l.starts_with("best overall"))
            .map(|l| l.split(" s: ").last().unwrap_or(l).to_string())
            .collect()
    };
    assert_eq!(strip(&first), strip(&second));
}

#[test]
fn bad_tune_input_is_refused_with_what_to_do() {
    for (keys, message) in [
        ("gains.kx", "--keys unknown key 'gains.kx'"),
        (
            "swing.law",
            "--keys swing.law is one of energy, pfl, pfl-energy, trajectory, none and cannot be swept",
        ),
        ("gains.ke:5:1", "--keys gains.ke:5:1: the interval 5..1 is empty"),
        (
            "gains.ke:0:3",
            "--keys gains.ke:0:3: 0 is outside gains.ke's range (0, 1e6]",
        ),
        ("gains.ke:1", "--keys gains.ke:1: expected KEY or KEY:MIN:MAX"),
    ] {
        let (code, _, err) = run(&["tune", "--keys", keys, "--budget", "20"]);
        assert_eq!(code, 2, "{keys}: {err}");
        assert!(err.contains(message), "{keys}: expected '{message}' in: {err}");
    }
    let (code, _, err) = run(&["tune", "--keys", "gains.ke", "--budget", "4"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--budget 4: give at least 5 runs for 1 key(s): the scenario as it is, and one generation of 4"),
        "{err}"
    );
}

/// SMALL in a file of a fresh folder, and the folder.
fn small_protocol() -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("small.toml");
    std::fs::write(&path, SMALL).expect("protocol");
    let path = path.to_string_lossy().into_owned();
    (dir, path)
}

#[test]
fn keys_the_protocol_owns_or_given_twice_are_refused() {
    for key in [
        "initial.q1",
        "sensor.noise_dq1",
        "params.m1",
        "sim.dt",
        "plant.seed",
        "friction.elbow",
    ] {
        let (code, _, err) = run(&["tune", "--keys", key, "--budget", "20"]);
        assert_eq!(code, 2, "{key}: {err}");
        assert!(
            err.contains(&format!("--keys {key}: the protocol owns it")),
            "{key}: {err}"
        );
        assert!(
            err.contains("tune the controller's keys: gains.kp, gains.kd, gains.ke, swing."),
            "{err}"
        );
        assert!(
            err.contains("actuator.torque_limit"),
            "the torque limit is the controller's: {err}"
        );
    }
    let (code, _, err) = run(&[
        "tune",
        "--keys",
        "gains.ke,gains.kd:0.1:1,gains.ke:1:2",
        "--budget",
        "20",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--keys gains.ke,gains.kd:0.1:1,gains.ke:1:2: gains.ke is given twice; give each key once"),
        "{err}"
    );
}

#[test]
fn a_tune_where_every_scenario_is_refused_fails_and_writes_nothing() {
    let (dir, protocol) = small_protocol();
    let out = dir.path().join("best.toml");
    // The lost box must be at least the switching box: every q1 tried here is wider.
    let (code, stdout, err) = run(&[
        "tune",
        "--protocol",
        &protocol,
        "--set",
        "switch.reswing=true",
        "--keys",
        "switch.q1:2:5",
        "--budget",
        "5",
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, 2, "{stdout}{err}");
    assert!(
        err.contains("no valid scenario: all 5 scenarios tried were refused, so there is no best to write; the first was refused with: switch.lost_q1"),
        "{err}"
    );
    assert!(!stdout.contains("best overall"), "{stdout}");
    assert!(!out.exists(), "--out was written");
}

#[test]
fn dash_is_standard_output_for_the_best_scenario_and_other_extensions_are_refused() {
    let (_dir, protocol) = small_protocol();
    let args = [
        "tune",
        "--scenario",
        "dfki-energy-pfl",
        "--protocol",
        &protocol,
        "--keys",
        "swing.pfl_energy_kpos:0.2:5",
        "--budget",
        "5",
        "--seed",
        "3",
    ];
    let o = pendubot(&[&args[..], &["--out", "-"]].concat());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // Standard output is the scenario alone; the reports went to standard error.
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let best = pendubot_core::scenario::Scenario::from_toml(&text, "stdout").expect("a scenario on standard output");
    assert!(
        best.swing.pfl_energy_kpos >= 0.2 && best.swing.pfl_energy_kpos <= 5.0,
        "{text}"
    );
    assert!(stderr(&o).contains("best overall"), "{}", stderr(&o));
    assert!(!std::path::Path::new("-").exists(), "a file named - was written");
    let dir = tempfile::tempdir().expect("temp dir");
    let txt = dir.path().join("best.txt");
    let o = pendubot(&[&args[..], &["--out", txt.to_str().expect("utf-8")]].concat());
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains(
            "best.txt: the best scenario is a TOML file; give a name ending in .toml, or - for standard output"
        ),
        "{}",
        stderr(&o)
    );
}

#[test]
fn two_protocols_weighted_restarts_trials_and_their_pareto_front() {
    let (dir, protocol) = small_protocol();
    // A second protocol: the same runs, counted only where the motor is slow.
    let slow = dir.path().join("slow.toml");
    std::fs::write(
        &slow,
        SMALL
            .replace("from = 0.6", "from = 0.3")
            .replace("to = 1.4", "to = 0.7"),
    )
    .unwrap();
    let slow = slow.to_str().unwrap();
    let trials = dir.path().join("trials.csv");
    let pareto = dir.path().join("front.png");
    let (code, stdout, err) = run(&[
        "tune",
        "--protocol",
        &protocol,
        "--protocol",
        slow,
        "--weights",
        "0.75,0.25",
        "--keys",
        "gains.kp:0.3:30,gains.ke:0.005:5",
        "--budget",
        "14",
        "--restarts",
        "1",
        "--trials",
        trials.to_str().unwrap(),
        "--pareto",
        pareto.to_str().unwrap(),
        "--size",
        "600x450",
    ]);
    assert_eq!(code, 0, "{stdout}{err}");
    assert!(
        stdout.contains("tune on 0.75 x small + 0.25 x small by CMA-ES, at most 14 protocol runs in 2 searches"),
        "{stdout}"
    );
    assert!(stdout.contains("search 2, generation   1"), "{stdout}");
    // Every trial is a row: its search, the keys, both scores and the weighted sum.
    let csv = std::fs::read_to_string(&trials).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("search,gains.kp,gains.ke,small,small,objective"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|f| f.parse::<f64>().unwrap()).collect())
        .collect();
    // Two searches of seven (the start and one generation of six) each.
    assert_eq!(rows.len(), 14, "{csv}");
    assert_eq!(rows.iter().filter(|r| r[0] == 2.0).count(), 7);
    for r in &rows {
        assert!((r[5] - (0.75 * r[3] + 0.25 * r[4])).abs() < 1e-12, "{r:?}");
    }
    // The best is the row with the highest objective, and it is on the front.
    let best = rows.iter().map(|r| r[5]).fold(f64::NEG_INFINITY, f64::max);
    assert!(stdout.contains(&format!("best objective {best:.4}")), "{stdout}");
    let front_line = stdout
        .lines()
        .find(|l| l.starts_with("Pareto front ("))
        .expect("the front");
    let dominated = |a: &[f64]| {
        rows.iter()
            .any(|b| b[3] >= a[3] && b[4] >= a[4] && (b[3] > a[3] || b[4] > a[4]))
    };
    let on_front: Vec<&Vec<f64>> = rows.iter().filter(|r| !dominated(r)).collect();
    for r in &on_front {
        assert!(
            front_line.contains(&format!("({:.4}, {:.4})", r[3], r[4])),
            "{front_line} lacks {r:?}"
        );
    }
    let png = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&pareto).unwrap()));
    let info = png.read_info().unwrap().info().clone();
    assert_eq!((info.width, info.height), (600, 450));
}

#[test]
fn weights_restarts_and_a_pareto_front_that_do_not_fit_are_refused_in_words() {
    let (_dir, protocol) = small_protocol();
    let cases: [(&[&str], &str); 4] = [
        (
            &["--protocol", &protocol, "--protocol", &protocol, "--weights", "1"],
            "error: --weights: 1 weight(s) for 2 protocol(s); give one for each --protocol, in their order\n",
        ),
        (
            &["--protocol", &protocol, "--weights", "-1"],
            "error: --weights: -1: give positive weights\n",
        ),
        (
            &["--protocol", &protocol, "--restarts", "2"],
            "error: --budget 12: give at least 15 runs for 1 key(s) and 3 searches: each its start and one generation of 4\n",
        ),
        (
            &["--protocol", &protocol, "--pareto", "front.png"],
            "error: --pareto draws two protocols' scores against each other; give --protocol twice (here 1)\n",
        ),
    ];
    for (extra, message) in cases {
        let args = [&["tune", "--keys", "gains.ke", "--budget", "12"][..], extra].concat();
        let (code, _, err) = run(&args);
        assert_eq!((code, err.as_str()), (2, message), "{extra:?}");
    }
    assert!(!std::path::Path::new("front.png").exists());
}

#[test]
fn a_best_at_a_bound_is_named_with_how_to_widen_it() {
    let (_dir, protocol) = small_protocol();
    // The energy gain pinned to a sliver of its range: the best lies on an end of it.
    let (code, stdout, err) = run(&[
        "tune",
        "--protocol",
        &protocol,
        "--keys",
        "gains.kp:0.3:30,gains.ke:0.001:0.0011",
        "--budget",
        "8",
    ]);
    assert_eq!(code, 0, "{stdout}{err}");
    let line = stdout
        .lines()
        .find(|l| l.starts_with("gains.ke = "))
        .unwrap_or_else(|| panic!("{stdout}"));
    assert!(line.contains("lies at its bound 0.00"), "{line}");
    assert!(
        line.ends_with("widen it (--keys gains.ke:MIN:MAX) where the key's range allows"),
        "{line}"
    );
}
