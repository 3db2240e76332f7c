//! Maps beyond one machine: `basin --shard I/N --part FILE` and `basin-merge`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use std::path::Path;

mod common;
use common::{pendubot, stderr};

const MAP: [&str; 8] = [
    "--x",
    "initial.q1:-3.1416:3.1416",
    "--y",
    "initial.q2:-3.1416:3.1416",
    "--grid",
    "12x9",
    "--duration",
    "4",
];

fn run(args: &[&str]) -> String {
    let o = pendubot(args);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn path(dir: &Path, name: &str) -> String {
    dir.join(name).to_string_lossy().into_owned()
}

/// Four shards, merged in any order, give the single machine's CSV and picture byte
/// for byte, on both backends.
#[test]
fn four_shards_merged_are_the_single_machines_map_byte_for_byte() {
    for backend in ["cpu", "gpu"] {
        let dir = tempfile::tempdir().expect("temp dir");
        let d = dir.path();
        let mut parts = Vec::new();
        for i in 0..4 {
            let part = path(d, &format!("part{i}.toml"));
            let shard = format!("{i}/4");
            let mut args = vec!["basin", "--backend", backend, "--shard", &shard, "--part", &part];
            args.extend(MAP);
            let out = run(&args);
            assert!(out.contains(&format!("shard {i} of 4")), "{out}");
            parts.push(part);
        }
        let (single_csv, single_png) = (path(d, "single.csv"), path(d, "single.png"));
        let mut args = vec![
            "basin",
            "--backend",
            backend,
            "--csv",
            &single_csv,
            "--out",
            &single_png,
        ];
        args.extend(MAP);
        run(&args);
        let (merged_csv, merged_png) = (path(d, "merged.csv"), path(d, "merged.png"));
        let mut args = vec!["basin-merge", "--csv", &merged_csv, "--out", &merged_png];
        // Out of order: the merge orders them.
        args.extend([&parts[2], &parts[0], &parts[3], &parts[1]].map(String::as_str));
        let out = run(&args);
        assert!(out.starts_with("108 cells from 4 parts"), "{out}");
        let read = |p: &str| std::fs::read(p).expect("output");
        assert_eq!(read(&single_csv), read(&merged_csv), "{backend}: the CSVs differ");
        assert_eq!(read(&single_png), read(&merged_png), "{backend}: the pictures differ");
    }
}

#[test]
fn a_missing_duplicated_or_foreign_part_is_refused() {
    let dir = tempfile::tempdir().expect("temp dir");
    let d = dir.path();
    let part = |i: usize, duration: &str| {
        let p = path(d, &format!("p{i}-{duration}.toml"));
        let shard = format!("{i}/3");
        let mut args = vec!["basin", "--backend", "cpu", "--shard", &shard, "--part", &p];
        args.extend(&MAP[..6]);
        args.extend(["--duration", duration]);
        run(&args);
        p
    };
    let (p0, p1, p2, foreign) = (part(0, "2"), part(1, "2"), part(2, "2"), part(1, "3"));
    let out = path(d, "map.csv");
    let nope = path(d, "nope.toml");
    let cases: [(Vec<&str>, String); 5] = [
        (
            vec![&p0, &p2],
            "the map has 3 shards and these are missing: 1 (each is basin --shard I/3 --part FILE)".to_string(),
        ),
        (
            vec![&p0, &p1, &p1, &p2],
            format!("shard 1 of 3 is given twice: {p1} and {p1}"),
        ),
        (
            vec![&p0, &foreign, &p2],
            format!("{foreign} belongs to another map than {p0}: the duration differs"),
        ),
        (vec![&nope], format!("cannot read part {nope}")),
        (
            vec![&out],
            format!("--csv {out} and a part {out} are the same file; give each its own"),
        ),
    ];
    for (parts, message) in cases {
        let mut args = vec!["basin-merge", "--csv", &out];
        args.extend(parts.iter().copied());
        let o = pendubot(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{parts:?}: {err}");
        assert!(err.contains(&message), "expected '{message}' in: {err}");
        assert!(!Path::new(&out).exists(), "{parts:?} wrote the CSV");
    }
    // A shard beyond the count, a shard without its part, and outputs on a shard.
    let p = path(d, "x.toml");
    for (extra, message) in [
        (
            vec!["--shard", "3/3", "--part", &p],
            "--shard 3/3: expected I/N with 0 <= I < N",
        ),
        (
            vec!["--shard", "1/3"],
            "--shard computes a part of the map: give --part FILE for it",
        ),
        (
            vec!["--shard", "1/3", "--part", &p, "--csv", &out],
            "--shard writes only its --part; drop --out, --csv and --compare here",
        ),
        (
            vec!["--shard", "1/99", "--part", &p],
            "--shard 1/99: 99 shards of a map of 9 rows",
        ),
    ] {
        let mut args = vec!["basin", "--backend", "cpu"];
        args.extend(MAP);
        args.extend(extra.iter().copied());
        let o = pendubot(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(message), "expected '{message}' in: {err}");
        assert!(!Path::new(&p).exists());
    }
}
