//! Trajectory laws: the shipped TVLQR preset swings up within the trajectory's length,
//! bad trajectory files are refused naming the row, and scenarios without a trajectory
//! are unchanged.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use std::process::Output;

use pendubot_batch::{Axis, CellRun, CellSetups, CpuLanes, LanePath, MapSpec, group_paths, simulate_cells_with};
use pendubot_core::control::{Controller, Mode, SwingUp};
use pendubot_core::scenario::Scenario;

mod common;
use common::{assert_rejected_with, pendubot, stderr};

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

const HEADER: &str = "time,pos1,pos2,vel1,vel2,tau1,tau2\n";

/// `simulate` on dfki-tvlqr with the trajectory replaced by `body` must exit 2 with
/// exactly `message` (the file's path in front).
#[track_caller]
fn assert_file_rejected(body: &str, message: &str) {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("traj.csv");
    std::fs::write(&path, body).expect("write");
    let path = path.to_str().expect("utf-8");
    let set = format!("swing.trajectory={path:?}");
    assert_rejected_with(
        &["simulate", "--scenario", "dfki-tvlqr", "--set", &set],
        &[("--csv", "out.csv")],
        &format!("swing.trajectory {path}: {message}"),
    );
}

#[test]
fn malformed_short_unordered_or_acrobot_files_are_refused_naming_the_row() {
    let mut long = String::from(HEADER);
    for i in 0..200 {
        long.push_str(&format!("{},0,0,0,0,0,0\n", f64::from(i) * 0.01));
    }
    let cases = [
        (
            "t,q1\n0,0\n".to_string(),
            "row 1: the header is 't,q1'; expected 'time,pos1,pos2,vel1,vel2,tau1,tau2', optionally followed by ',K11,K12,K13,K14,K21,K22,K23,K24,k1,k2'",
        ),
        (
            format!("{HEADER}0,0,0,0,0,0,0\n0.001,0,0,zero,0,0,0\n"),
            "row 3: vel1 = 'zero' is not a number",
        ),
        (
            format!("{HEADER}0,0,0,0,0,0,0\n0.001,0,0,0\n"),
            "row 3: 4 fields, but the header has 7",
        ),
        (
            format!("{HEADER}0,0,0,0,0,0,0\n"),
            "row 2: the file has 1 sample(s); a trajectory needs at least 2",
        ),
        (
            format!("{HEADER}0,0,0,0,0,0,0\n0.002,0,0,0,0,0,0\n0.002,0,0,0,0,0,0\n"),
            "row 4: time 0.002 s does not come after the previous row's 0.002 s; times must increase",
        ),
        (
            format!("{HEADER}0,0,0,0,0,0,0\n0.001,0,0,0,0,0,0.5\n"),
            "row 3: a torque or gain on the elbow (tau2, K21..K24, k2 not 0): this trajectory is for a robot with a motor at the elbow (an acrobot or a double pendulum), and the pendubot's elbow is passive",
        ),
    ];
    for (body, message) in &cases {
        assert_file_rejected(body, message);
    }
    // Too few samples for the cubic sections is the sections' fault, not the file's.
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("short.csv");
    std::fs::write(&path, format!("{HEADER}0,0,0,0,0,0,0\n0.1,0,0,0,0,0,0\n")).expect("write");
    let set = format!("swing.trajectory={:?}", path.to_str().expect("utf-8"));
    assert_rejected_with(
        &["simulate", "--scenario", "dfki-tvlqr", "--set", &set],
        &[("--csv", "out.csv")],
        "tracking.sections: 40 cubic sections need at least 160 samples (4 each); the trajectory has 2: give fewer sections, or 0 for linear interpolation",
    );
    // A file without gain columns cannot be tracked with the file's gains.
    std::fs::write(&path, &long).expect("write");
    let path = path.to_str().expect("utf-8");
    let set = format!("swing.trajectory={path:?}");
    assert_rejected_with(
        &[
            "simulate",
            "--scenario",
            "dfki-tvlqr",
            "--set",
            &set,
            "--set",
            "tracking.gains=file",
        ],
        &[("--csv", "out.csv")],
        &format!("tracking.gains: {path} has no gain columns K11..K14,K21..K24,k1,k2; use tracking.gains = \"tvlqr\""),
    );
    assert_rejected_with(
        &[
            "simulate",
            "--scenario",
            "dfki-tvlqr",
            "--set",
            "swing.trajectory=no/such.csv",
        ],
        &[("--csv", "out.csv")],
        "swing.trajectory: cannot read no/such.csv: No such file or directory (os error 2) (give a built-in trajectory, dfki-ilqr-pendubot, or a CSV file's path)",
    );
    assert_rejected_with(
        &["simulate", "--set", "swing.law=trajectory"],
        &[("--csv", "out.csv")],
        "swing.trajectory: swing.law = \"trajectory\" needs a trajectory: a built-in one (dfki-ilqr-pendubot) or a CSV file's path",
    );
}

/// The platform's TVLQR entry swings the arm up along its 6 s trajectory: its LQR
/// catches the arm before the trajectory ends, and balances it.
#[test]
fn tvlqr_on_the_shipped_trajectory_swings_dfki_pendubot_up_within_the_trajectory() {
    let setup = Scenario::preset("dfki-tvlqr").expect("preset").setup().expect("valid");
    let SwingUp::Trajectory(law) = &setup.supervisor.swing else {
        panic!("a trajectory law");
    };
    assert!((law.end() - 5.998).abs() < 1e-12);
    let mut sim = setup.simulation();
    sim.run_until(10.0, |_, _| {}).expect("no divergence");
    let (t, _) = sim.switched().expect("the LQR takes over");
    assert!(t < law.end(), "switched at {t} s");
    assert_eq!(sim.controller.mode(), Mode::Balance);
    let e = sim.state().error_from_top();
    assert!(e.iter().all(|e| e.abs() < 1e-3), "{e:?}");
    assert!(sim.peak_tau() <= 6.0);

    let o = pendubot(&["simulate", "--scenario", "dfki-tvlqr"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("swing-up        trajectory dfki-ilqr-pendubot, 5.998 s, tracked with TVLQR, Q = diag(0.64, 0.13, 0.56, 0.037), R = 0.82, Qf = the balancer's Riccati P"),
        "{out}"
    );
    let switched = out.lines().find(|l| l.starts_with("switched")).expect("switch line");
    assert!(switched.contains(&format!("at t = {t:.3}")), "{switched} vs {t}");
}

/// The trajectory law runs in the CPU lanes as its own scalar code, lane by lane: every
/// run of a small start map is the scalar step's to the bit.
#[test]
fn a_trajectory_map_in_lanes_is_the_scalar_steps_to_the_bit() {
    let scenario = Scenario::preset("dfki-tvlqr").expect("preset");
    let spec = MapSpec {
        x: Axis::parse("initial.q1:-1.7:-1.4").expect("axis"),
        y: Axis::parse("initial.q2:-0.2:0.2").expect("axis"),
        width: 4,
        height: 4,
        duration: 6.0,
    };
    let mut cells = CellSetups::new(&scenario, &spec).expect("valid map");
    let setups = cells.setups(0..spec.cells()).expect("setups");
    let bits = |r: &CellRun| {
        (
            r.state.to_array().map(f64::to_bits),
            r.steps,
            r.switch_time.map(f64::to_bits),
            r.peak_tau.to_bits(),
        )
    };
    let scalar: Vec<_> = simulate_cells_with(CpuLanes::Scalar, &setups, spec.duration)
        .iter()
        .map(bits)
        .collect();
    assert!(
        simulate_cells_with(CpuLanes::Scalar, &setups, spec.duration)
            .iter()
            .any(|r| r.switch_time.is_some()),
        "some cell is caught"
    );
    for lanes in [CpuLanes::Avx2, CpuLanes::Avx512] {
        if lanes.is_available() {
            assert!(group_paths(lanes, &setups).iter().all(|p| *p != LanePath::Scalar));
            let got: Vec<_> = simulate_cells_with(lanes, &setups, spec.duration)
                .iter()
                .map(bits)
                .collect();
            assert_eq!(got, scalar, "{lanes:?}");
        }
    }
}

/// Trajectory keys set on a scenario whose law is not a trajectory change nothing.
#[test]
fn without_a_trajectory_law_the_trajectory_keys_change_nothing() {
    let plain = pendubot(&[
        "simulate",
        "--scenario",
        "dfki-pendubot",
        "--duration",
        "12",
        "--csv",
        "-",
    ]);
    let with_keys = pendubot(&[
        "simulate",
        "--scenario",
        "dfki-pendubot",
        "--duration",
        "12",
        "--csv",
        "-",
        "--set",
        "swing.trajectory=dfki-ilqr-pendubot",
        "--set",
        "tracking.q1=5",
        "--set",
        "tracking.sections=0",
    ]);
    assert!(plain.status.success() && with_keys.status.success());
    assert_eq!(plain.stdout, with_keys.stdout);
    assert_eq!(stderr(&plain), stderr(&with_keys));
    // And a scenario file without them is written without them.
    for name in ["book-sim", "dfki-pendubot", "dfki-energy-pfl"] {
        let toml = Scenario::preset(name).expect("preset").to_toml().expect("toml");
        assert!(!toml.contains("tracking") && !toml.contains("trajectory"), "{toml}");
    }
}

/// docs/controllers.md's worked example runs as it stands and prints what the page
/// shows.
#[test]
fn the_worked_example_of_a_csv_trajectory_runs_as_documented() {
    let page = std::fs::read_to_string("docs/controllers.md").expect("docs/controllers.md");
    let after = page
        .split_once("<!-- example: csv-trajectory -->\n```toml\n")
        .expect("the example's marker")
        .1;
    let toml = after.split_once("```").expect("the block's end").0;
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("my-trajectory.toml");
    std::fs::write(&path, toml).expect("write");
    let o = pendubot(&["simulate", "--scenario", path.to_str().expect("utf-8")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    let switched = out.lines().find(|l| l.starts_with("switched")).expect("switch line");
    assert!(page.contains(switched), "the page should show: {switched}");
}
