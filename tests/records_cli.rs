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

#[test]
fn a_cutoff_that_the_record_cannot_carry_or_that_is_not_a_frequency_exits_2() {
    let record = "assets/records/dfki-a0-174435.csv.gz";
    let cases = [
        (
            "300",
            format!("error: --cutoff 300: {record} is sampled at 400 Hz; give a cut-off under half that, 200 Hz\n"),
        ),
        (
            "-1",
            "error: --cutoff -1: give a positive frequency in Hz\n".to_string(),
        ),
        (
            "nan",
            "error: --cutoff NaN: give a positive frequency in Hz\n".to_string(),
        ),
    ];
    for (cutoff, message) in cases {
        let o = pendubot(&["identify", record, "--cutoff", cutoff]);
        assert_eq!(o.status.code(), Some(2), "{cutoff}");
        assert_eq!(stderr(&o), message);
    }
    // Sample by sample the DFKI records make no plant, and the error says what does.
    let o = pendubot(&["identify", record]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).ends_with("fit below it with a low-pass: --cutoff HZ (4 for the DFKI pendubot's records)\n"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn replay_draws_its_picture_and_refuses_a_picture_that_is_no_png() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("replay.png");
    let png = png.to_str().unwrap();
    let record = "assets/records/dfki-a0-174435.csv.gz";
    let o = pendubot(&[
        "replay",
        record,
        "--every",
        "40",
        "--horizon",
        "0.2",
        "--out",
        png,
        "--size",
        "720x450",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains(&format!("wrote {png}")));
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(png).unwrap()));
    let info = decoder.read_info().unwrap().info().clone();
    assert_eq!((info.width, info.height), (720, 450));
    let bad = dir.path().join("replay.jpg");
    let o = pendubot(&["replay", record, "--out", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(
        stderr(&o),
        format!("error: --out {}: give a file name ending in .png\n", bad.display())
    );
    assert!(!bad.exists());
}
