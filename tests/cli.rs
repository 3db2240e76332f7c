//! `pendubot simulate` and `pendubot scenarios` through the real binary.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use std::path::Path;
use std::process::Output;

mod common;
use common::{assert_rejected_with, pendubot, stderr};

/// A bad input: exit code 2, the message, and no CSV file left behind.
#[track_caller]
fn assert_rejected(args: &[&str], message: &str) {
    assert_rejected_with(args, &[("--csv", "out.csv")], message);
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn scenarios_lists_every_preset_one_line_each() {
    let o = pendubot(&["scenarios"]);
    assert!(o.status.success());
    let out = stdout(&o);
    let names: Vec<&str> = out.lines().map(|l| l.split_whitespace().next().unwrap_or("")).collect();
    assert_eq!(
        names,
        [
            "book-sim",
            "book-sim-book-k",
            "book-experiment",
            "hanging",
            "pfl",
            "dfki-pendubot",
            "dfki-pendubot-friction",
            "dfki-energy-pfl",
            "dfki-tvlqr",
            "dfki-book-law-v1",
            "dfki-book-law-v2",
            "dfki-book-law-perf-v1",
            "dfki-book-law-perf-v2"
        ]
    );
    // The descriptions start in one column, past the longest name.
    let columns: Vec<usize> = out
        .lines()
        .map(|l| {
            let name = l.split_whitespace().next().unwrap_or("");
            name.len() + l[name.len()..].len() - l[name.len()..].trim_start().len()
        })
        .collect();
    assert!(columns.windows(2).all(|w| w[0] == w[1]), "{out}");
}

#[test]
fn simulate_summarizes_book_sim() {
    let o = pendubot(&["simulate", "--duration", "170"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("(5.29) no singularity      holds"), "{out}");
    assert!(out.contains("V(0) < kE c^2 / 2   fails: V(0) = 21.1892"), "{out}");
    assert!(out.contains("V(0)            21.189218"), "{out}");
    let switched = out.lines().find(|l| l.starts_with("switched")).expect("switch line");
    assert!(switched.contains("at t = 159."), "{switched}");
    assert!(out.contains("peak |tau|"));
    assert!(out.contains("final E - E_top"));
}

#[test]
fn csv_has_the_header_and_full_precision_rows() {
    let dir = tempfile::tempdir().expect("temp dir");
    let csv = dir.path().join("trace.csv");
    let o = pendubot(&[
        "simulate",
        "--duration",
        "1",
        "--every",
        "10",
        "--set",
        "gains.ke=6",
        "--csv",
        csv.to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv).expect("csv written");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,q1,dq1,q2,dq2,tau,E_minus_Etop,V,mode"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 101, "t = 0, 0.01, ..., 1");
    assert_eq!(rows[0][0], "0");
    assert_eq!(rows[1][0], "0.01");
    assert_eq!(rows[100][0], "1");
    assert!(rows.iter().all(|r| r.len() == 9 && r[8] == "swing"));
    // V(0) with kE = 6: the change took effect, and the number round-trips exactly.
    let v0: f64 = rows[0][7].parse().expect("number");
    let e0: f64 = rows[0][6].parse().expect("number");
    assert_eq!(format!("{v0}"), rows[0][7]);
    assert!((v0 - (3.0 * e0 * e0 + 0.5 * (std::f64::consts::FRAC_PI_2).powi(2))).abs() < 1e-12);
}

#[test]
fn csv_to_stdout_moves_the_summary_to_stderr() {
    let o = pendubot(&["simulate", "--duration", "0.003", "--csv", "-"]);
    assert!(o.status.success());
    let out = stdout(&o);
    assert_eq!(out.lines().count(), 1 + 4);
    assert!(stderr(&o).contains("switched        never"));
}

#[test]
fn unknown_key_is_rejected() {
    assert_rejected(
        &["simulate", "--set", "gains.kx=1"],
        "--set gains.kx=1: unknown key 'gains.kx'",
    );
}

#[test]
fn bad_value_is_rejected() {
    assert_rejected(
        &["simulate", "--set", "gains.ke=abc"],
        "--set gains.ke=abc: not a number; gains.ke is a number in (0, 1e6]",
    );
    assert_rejected(
        &["simulate", "--set", "gains.kd=-1"],
        "--set gains.kd=-1: out of range; gains.kd must be in (0, 1e6]",
    );
    assert_rejected(&["simulate", "--set", "gains.ke"], "expected KEY=VALUE");
    assert_rejected(
        &["simulate", "--dt", "0"],
        "--dt 0: out of range; sim.dt must be in [1e-9, 0.05] s",
    );
    assert_rejected(
        &["simulate", "--duration", "-3"],
        "--duration -3: out of range; sim.duration must be in [0, 1e12] s",
    );
    assert_rejected(
        &["simulate", "--set", "sim.control_period=0.0015"],
        "must be a whole multiple of sim.dt",
    );
}

#[test]
fn invalid_parameters_are_rejected() {
    assert_rejected(&["simulate", "--set", "params.theta3=0.05"], "theta1 * theta2");
    assert_rejected(
        &["simulate", "--set", "params.theta2=0"],
        "--set params.theta2=0: out of range; params.theta2 must be in [1e-6, 1e3] kg m^2",
    );
}

#[test]
fn unreadable_or_missing_scenarios_are_rejected() {
    assert_rejected(
        &["simulate", "--scenario", "no-such-thing"],
        "unknown scenario 'no-such-thing'",
    );
    let dir = tempfile::tempdir().expect("temp dir");
    // A directory cannot be read as a file.
    assert_rejected(
        &["simulate", "--scenario", dir.path().to_str().expect("utf-8")],
        "cannot read scenario file",
    );
}

#[test]
fn malformed_file_names_the_line() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, "[gains]\nkp = 1.0\nkd = = 2\n").expect("write");
    assert_rejected(&["simulate", "--scenario", path.to_str().expect("utf-8")], "line 3");
    std::fs::write(&path, "[gains]\nkq = 1.0\n").expect("write");
    assert_rejected(
        &["simulate", "--scenario", path.to_str().expect("utf-8")],
        "unknown field `kq`",
    );
}

#[test]
fn unwritable_csv_is_an_error_and_leaves_nothing() {
    let o = pendubot(&["simulate", "--duration", "0.01", "--csv", "/nonexistent-dir/x.csv"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("/nonexistent-dir"), "{}", stderr(&o));
    assert!(!Path::new("/nonexistent-dir/x.csv").exists());
}

#[test]
fn a_copied_preset_file_runs_like_the_preset() {
    let a = pendubot(&["simulate", "--duration", "5"]);
    let b = pendubot(&[
        "simulate",
        "--duration",
        "5",
        "--scenario",
        "assets/scenarios/book-sim.toml",
    ]);
    assert!(a.status.success() && b.status.success());
    assert_eq!(stdout(&a), stdout(&b));
}

#[test]
fn a_diverging_run_says_so_and_exits_1() {
    let dir = tempfile::tempdir().expect("temp dir");
    let csv = dir.path().join("run.csv");
    let o = pendubot(&[
        "simulate",
        "--set",
        "initial.dq2=2000",
        "--duration",
        "1",
        "--csv",
        csv.to_str().expect("utf-8"),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("DIVERGED        runaway at t = 0.00"), "{out}");
    assert!(out.contains("exceeds 1000 rad/s"), "{out}");
    // The trace up to the divergence is kept, and every row in it is finite.
    let text = std::fs::read_to_string(&csv).expect("csv");
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert!((1..=3).contains(&rows.len()), "{} rows", rows.len());
    for r in rows {
        for v in r.split(',').take(8) {
            assert!(v.parse::<f64>().expect("number").is_finite(), "{r}");
        }
    }
}

/// The completions and the man page come from the parser's own definitions: every
/// command and option the binary takes is in them.
#[test]
fn completions_and_the_man_page_name_every_command() {
    for shell in ["bash", "zsh", "fish"] {
        let o = pendubot(&["completions", shell]);
        assert_eq!(o.status.code(), Some(0), "{shell}: {}", stderr(&o));
        let script = stdout(&o);
        for word in ["basin-merge", "robustness", "scenario", "protocol", "completions"] {
            assert!(script.contains(word), "{shell} completions lack {word}");
        }
    }
    let o = pendubot(&["man"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let page = stdout(&o);
    assert!(
        page.starts_with(".ie") || page.contains(".TH pendubot"),
        "not roff: {}",
        &page[..80.min(page.len())]
    );
    for word in ["basin\\-merge", "robustness", "simulate"] {
        assert!(page.contains(word), "the man page lacks {word}");
    }
    let o = pendubot(&["completions", "tcsh"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("invalid value 'tcsh'"), "{}", stderr(&o));
}

/// A completions script into a closed pipe ends quietly, as every report does.
#[test]
fn completions_into_a_closed_pipe_end_quietly() {
    let mut child = common::command(&["completions", "bash"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    drop(child.stdout.take());
    let o = child.wait_with_output().expect("wait");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
}
