//! `basin --lanes`: every kind of CPU lanes writes the same CSV as the scalar step, byte
//! for byte (the runs themselves, lane against scalar, are compared bit for bit in
//! `crates/batch/tests/lanes.rs`).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use pendubot_batch::CpuLanes;

mod common;
use common::{pendubot, stderr};

const START: (&str, &str) = ("initial.q1:-3.1416:3.1416", "initial.q2:-3.1416:3.1416");

#[test]
fn basin_lanes_give_the_same_csv_as_the_scalar_step() {
    let dir = tempfile::tempdir().expect("temp dir");
    let run = |lanes: Option<&str>| {
        let csv = dir.path().join(format!("{}.csv", lanes.unwrap_or("default")));
        let mut args = vec![
            "basin",
            "--x",
            START.0,
            "--y",
            START.1,
            "--grid",
            "9x7",
            "--duration",
            "2",
            "--backend",
            "cpu",
        ];
        if let Some(kind) = lanes {
            args.extend(["--lanes", kind]);
        }
        let csv_arg = csv.to_str().expect("utf-8").to_string();
        args.extend(["--csv", &csv_arg]);
        let o = pendubot(&args);
        assert!(o.status.success(), "{lanes:?}: {}", stderr(&o));
        let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
        (std::fs::read(&csv).expect("csv"), stdout)
    };
    let (scalar, said) = run(Some("scalar"));
    assert!(said.contains("63 cells on CPU f64 (the scalar step)"), "{said}");
    let (best, said) = run(None);
    assert_eq!(best, scalar, "the default lanes");
    assert!(said.contains("63 cells on CPU f64 ("), "{said}");
    for (kind, lanes) in [("avx2", CpuLanes::Avx2), ("avx512", CpuLanes::Avx512)] {
        if lanes.is_available() {
            let (csv, said) = run(Some(kind));
            assert_eq!(csv, scalar, "--lanes {kind}");
            assert!(said.contains(&format!("({} lanes)", lanes.as_str())), "{said}");
        } else {
            // Refused in words, with what the CPU has instead.
            let o = pendubot(&[
                "basin",
                "--x",
                START.0,
                "--y",
                START.1,
                "--grid",
                "2",
                "--backend",
                "cpu",
                "--lanes",
                kind,
            ]);
            assert_eq!(o.status.code(), Some(2));
            assert!(
                stderr(&o).contains(&format!("--lanes {kind}: this CPU has no")),
                "{}",
                stderr(&o)
            );
        }
    }
}
