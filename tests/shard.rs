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

/// The parts of the 12x9 map in `shards` shards on the CPU, in `dir`.
fn parts(dir: &Path, shards: usize) -> Vec<String> {
    (0..shards)
        .map(|i| {
            let part = path(dir, &format!("part{i}.toml"));
            let shard = format!("{i}/{shards}");
            let mut args = vec!["basin", "--backend", "cpu", "--shard", &shard, "--part", &part];
            args.extend(MAP);
            run(&args);
            part
        })
        .collect()
}

/// A part with `from` replaced by `to` (once), refused with `message`.
#[track_caller]
fn refused_edit(parts: &[String], which: usize, from: &str, to: &str, message: &str) {
    let text = std::fs::read_to_string(&parts[which]).expect("part");
    assert!(text.contains(from), "{from} in {text}");
    let dir = tempfile::tempdir().expect("temp dir");
    let edited = path(dir.path(), "edited.toml");
    std::fs::write(&edited, text.replacen(from, to, 1)).expect("write");
    let out = path(dir.path(), "map.csv");
    let mut args = vec!["basin-merge", "--csv", &out];
    for (i, p) in parts.iter().enumerate() {
        args.push(if i == which { &edited } else { p });
    }
    let started = std::time::Instant::now();
    let o = pendubot(&args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{from} -> {to}: {err}");
    assert!(err.contains(message), "{from} -> {to}: expected '{message}' in: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        started.elapsed().as_secs() < 20,
        "{from} -> {to}: refused only after work"
    );
    assert!(!Path::new(&out).exists());
}

#[test]
fn a_part_is_checked_as_strictly_as_the_command_line_and_its_totals_are_bounded() {
    let dir = tempfile::tempdir().expect("temp dir");
    let parts = parts(dir.path(), 3);
    // Shard counts no map of 9 rows has: no list of every missing shard is built.
    for shards in ["100000000", "9223372036854775807", "0", "10"] {
        refused_edit(
            &parts,
            0,
            "shards = 3",
            &format!("shards = {shards}"),
            &format!("shards = {shards}: a map of 9 rows has 1 to 9 shards (a shard is whole rows)"),
        );
    }
    let row = |i: usize| -> String {
        let text = std::fs::read_to_string(&parts[1]).expect("part");
        let cells = &text[text.find("cells = ").expect("cells")..];
        cells.lines().nth(1 + i).expect("a row").to_string()
    };
    // A cell's numbers: as the CSV writes them, and in their ranges.
    let first = row(0);
    let fields: Vec<&str> = first.split(',').collect();
    let with = |i: usize, value: &str| {
        let mut f = fields.clone();
        f[i] = value;
        f.join(",")
    };
    for (edit, message) in [
        (with(5, "NaN"), "peak_tau = NaN: must be 0 or more"),
        (with(5, "-1"), "peak_tau = -1: must be 0 or more"),
        (
            with(2, "4.5"),
            "switch_time = 4.5: must be a time from 0 to the map's duration",
        ),
        (with(6, "inf "), "min_denominator 'inf ' is not a number"),
        (
            with(5, "1.50"),
            "peak_tau '1.50' is not written as the map's CSV writes it (1.5)",
        ),
    ] {
        refused_edit(&parts, 1, &first, &edit, message);
    }
    // The header: the grid as WxH, within the map limit; the duration its scenario's;
    // a backend basin names.
    refused_edit(
        &parts,
        0,
        "grid = \"12x9\"",
        "grid = \"12 x 9\"",
        "grid = \"12 x 9\": a part names its grid as WxH",
    );
    refused_edit(
        &parts,
        0,
        "grid = \"12x9\"",
        "grid = \"100000x100000\"",
        "grid 100000x100000 has 10000000000 cells, more than the 16777216 a map may have",
    );
    refused_edit(
        &parts,
        0,
        "grid = \"12x9\"\nduration = 4.0",
        "grid = \"12x9\"\nduration = 5.0",
        "duration = 5: its scenario's sim.duration is 4; a part's are the same",
    );
    refused_edit(
        &parts,
        0,
        "backend = \"CPU f64\"",
        "backend = \"abacus\"",
        "backend = \"abacus\": a part's backend is one of \"GPU f32\", \"GPU f64\", \"CPU f64\"",
    );
}

#[test]
fn a_merge_to_standard_output_is_the_single_machines_csv() {
    let dir = tempfile::tempdir().expect("temp dir");
    let d = dir.path();
    let parts = parts(d, 3);
    let single = path(d, "single.csv");
    let mut args = vec!["basin", "--backend", "cpu", "--csv", &single];
    args.extend(MAP);
    run(&args);
    let o = pendubot(
        &[
            &["basin-merge", "--csv", "-"][..],
            &parts.iter().map(String::as_str).collect::<Vec<_>>(),
        ]
        .concat(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        o.stdout,
        std::fs::read(&single).expect("single"),
        "the CSV alone on standard output"
    );
    assert!(stderr(&o).starts_with("108 cells from 3 parts"), "{}", stderr(&o));
    // And a map's own CSV, the same.
    let o = pendubot(&[&["basin", "--backend", "cpu", "--csv", "-"][..], &MAP[..]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(o.stdout, std::fs::read(&single).expect("single"));
}

/// Ctrl+C while the merge draws its picture, after its CSV is written: neither output
/// is left (the CSV stays as it was: absent here).
#[test]
fn ctrl_c_while_the_picture_is_drawn_leaves_neither_output() {
    let dir = tempfile::tempdir().expect("temp dir");
    let d = dir.path();
    let parts = parts(d, 3);
    let (csv, png) = (path(d, "merged.csv"), path(d, "merged.png"));
    let mut args = vec!["basin-merge", "--csv", &csv, "--out", &png, "--size", "8192x8192"];
    args.extend(parts.iter().map(String::as_str));
    let child = common::command(&args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    // The CSV is done (in place, or in its temporary beside it) while the picture is drawn.
    let written = || {
        common::names_in(d)
            .iter()
            .any(|n| n == "merged.csv" || n.starts_with(".merged.csv.tmp-"))
    };
    assert!(common::wait_until(written), "the CSV was never written");
    common::send_signal(child.id(), "INT");
    let o = child.wait_with_output().expect("wait");
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    let left: Vec<String> = common::names_in(d)
        .into_iter()
        .filter(|n| n.contains("merged"))
        .collect();
    assert!(left.is_empty(), "left {left:?}");
}
