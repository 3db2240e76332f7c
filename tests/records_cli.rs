//! `pendubot replay` and `pendubot identify` as a user runs them: a bad record exits 2
//! naming its line, a simulation's own trace replays to round-off, and the identified
//! plant is a scenario the other commands take.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

mod common;
use common::{pendubot, stderr};

#[test]
fn a_bad_record_exits_2_naming_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.csv");
    std::fs::write(
        &path,
        "time,pos_meas1,pos_meas2,vel_meas1,vel_meas2,tau_con1,tau_meas1\n0,0,0,0,0,0,0\n0.01,0,0,0,0,0,0\n0.005,0,0,0,0,0,0\n",
    )
    .unwrap();
    let p = path.to_str().unwrap();
    for command in ["replay", "identify"] {
        let o = pendubot(&[command, p]);
        assert_eq!(o.status.code(), Some(2), "{command}");
        assert_eq!(
            stderr(&o),
            format!(
                "error: {p}, line 4: the time 0.005 s does not come after 0.01 s on the line before; a record's clock must increase at every row\n"
            )
        );
    }
}

#[test]
fn our_own_trace_replays_to_round_off_and_the_identified_plant_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("run.csv");
    let csv = csv.to_str().unwrap();
    let o = pendubot(&[
        "simulate",
        "--scenario",
        "dfki-pendubot-friction",
        "--duration",
        "6",
        "--every",
        "2",
        "--csv",
        csv,
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let json = dir.path().join("replay.json");
    let o = pendubot(&[
        "replay",
        csv,
        "--scenario",
        "dfki-pendubot-friction",
        "--every",
        "50",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(report["angle_horizon"].is_null());
    for h in report["horizons"].as_array().unwrap() {
        for w in h["worst"].as_array().unwrap() {
            assert!(w.as_f64().unwrap() < 1e-9, "{h}");
        }
    }
    let plant = dir.path().join("plant.toml");
    let o = pendubot(&[
        "identify",
        csv,
        "--scenario",
        "dfki-pendubot-friction",
        "--keys",
        "plant.theta4,plant.theta5",
        "--out",
        plant.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = pendubot(&["simulate", "--scenario", plant.to_str().unwrap(), "--duration", "1"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // A key the dynamics are not linear in is refused by name.
    let o = pendubot(&["identify", csv, "--keys", "plant.m1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("plant.m1 is not a parameter the dynamics are linear in"),
        "{}",
        stderr(&o)
    );
}
