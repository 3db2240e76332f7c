//! Known answers: the hashes of three outputs, pinned, so that no change of a single bit
//! of the physics goes unseen. The step's elementary functions are the program's own
//! (`pendubot_core::math`), so these bytes are the same on every machine, operating
//! system and lane width; a change of them is a change of the physics or of the
//! numbers' output, and its commit says which outputs changed.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

mod common;
use common::{pendubot, stderr};

/// FNV-1a, 64 bits: a fixed, documented hash (the standard library's may change).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The standard output of `args`, which must succeed.
fn output(args: &[&str]) -> Vec<u8> {
    let o = pendubot(args);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    o.stdout
}

#[track_caller]
fn pinned(what: &str, bytes: &[u8], hash: u64) {
    let got = fnv1a(bytes);
    assert_eq!(
        got,
        hash,
        "{what}: the bytes changed (FNV-1a {got:#018x}, pinned {hash:#018x}, {} bytes); if the change is meant, pin the new hash and say in the commit which outputs changed",
        bytes.len()
    );
}

#[test]
fn the_hash_is_fnv1a() {
    // The published test vectors of FNV-1a 64.
    assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
    assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
    assert_eq!(fnv1a(b"foobar"), 0x8594_4171_f739_67e8);
}

#[test]
fn a_simulate_csv_of_book_sim() {
    let csv = output(&["simulate", "--duration", "30", "--csv", "-", "--every", "10"]);
    pinned("simulate book-sim 30 s", &csv, SIMULATE);
}

#[test]
fn a_start_map_of_a_real_plant() {
    let csv = output(&[
        "basin",
        "--scenario",
        "dfki-pendubot-friction",
        "--backend",
        "cpu",
        "--x",
        "initial.q1:-3.1416:3.1416",
        "--y",
        "initial.q2:-3.1416:3.1416",
        "--grid",
        "12",
        "--duration",
        "8",
        "--csv",
        "-",
    ]);
    pinned("basin dfki-pendubot-friction 12x12 x 8 s", &csv, START_MAP);
}

#[test]
fn a_robustness_score() {
    let json = output(&[
        "robustness",
        "--protocol",
        "dfki-v1",
        "--scenario",
        "dfki-pendubot",
        "--json",
        "-",
    ]);
    pinned("robustness dfki-v1 of dfki-pendubot", &json, ROBUSTNESS);
}

const SIMULATE: u64 = 0x33c5_7b06_2ed4_4c0a;
const START_MAP: u64 = 0x8e12_5116_0744_539e;
const ROBUSTNESS: u64 = 0x1ae2_b582_45d7_a6f1;
