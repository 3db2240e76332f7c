//! The performance protocols: the DFKI platform's Energy PFL entry reproduces its
//! published row of the simulation performance leaderboard v1, measure by measure.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use pendubot_batch::robustness::performance::{Measure, performance};
use pendubot_batch::robustness::{Engine, Protocol};
use pendubot_core::scenario::Scenario;

mod common;
use common::{assert_rejected_with, pendubot};

/// The published measures of Energy PFL (pflcol_lqr) on the pendubot simulation
/// performance leaderboard v1, in full: real_ai_gym_leaderboard,
/// data/pendubot/simulation/pflcol_lqr/scores.csv (the board's row rounds them: 4.8,
/// 53.75, 3.0, 12.28, 33.06, 0.136, 870.16, score 0.594).
const ENERGY_PFL_V1: [(Measure, f64); 7] = [
    (Measure::SwingUpTime, 4.803999999999693),
    (Measure::Energy, 53.75143174819061),
    (Measure::MaxTorque, 3.0),
    (Measure::IntegratedTorque, 12.283886153403476),
    (Measure::TorqueCost, 33.05626146018781),
    (Measure::TorqueSmoothness, 0.1358392938407423),
    (Measure::VelocityCost, 870.1566319158671),
];
const ENERGY_PFL_V1_SCORE: f64 = 0.594217815198905;

#[test]
fn energy_pfl_reproduces_its_published_performance_v1_row() {
    let protocol = Protocol::load("dfki-perf-v1").unwrap();
    let rule = protocol.performance().unwrap().clone();
    let scenario = Scenario::preset("dfki-energy-pfl").unwrap();
    let engine = Engine::new(protocol, &scenario, 0).unwrap();
    let p = performance(&engine, &rule).unwrap();
    assert!(p.success);
    // The same simulation to round-off: every measure to 1e-9 of itself (the swing-up
    // time is a row's time, accumulated in steps of 2 ms there).
    for (measure, published) in ENERGY_PFL_V1 {
        let ours = p.value(measure).unwrap();
        assert!(
            (ours - published).abs() <= 1e-9 * published,
            "{}: {ours} vs {published}",
            measure.name()
        );
    }
    assert!((p.score - ENERGY_PFL_V1_SCORE).abs() <= 1e-9, "{}", p.score);
}

#[test]
fn a_robustness_score_named_or_left_out_is_the_same_protocol() {
    let text = include_str!("../assets/protocols/dfki-v1.toml");
    let named = Protocol::from_toml(&format!("{text}\n[score]\nkind = \"robustness\"\n"), "t.toml").unwrap();
    assert_eq!(named, Protocol::load("dfki-v1").unwrap());
    assert!(named.performance().is_none());
}

#[test]
fn a_performance_protocol_refuses_criteria_and_unknown_measures_with_the_line() {
    let text = include_str!("../assets/protocols/dfki-perf-v1.toml");
    let with_criterion = format!("{text}\n[[criterion]]\nname = \"a\"\ntitle = \"A\"\nscore = \"successes\"\n");
    let e = Protocol::from_toml(&with_criterion, "t.toml").unwrap_err().to_string();
    assert!(e.contains("a performance protocol scores its nominal run only"), "{e}");
    let line = text.lines().count() + 2;
    assert!(e.contains(&format!("line {line}")), "{e}");
    let unknown = text.replace("swing_up_time = 0.2", "swingup_time = 0.2");
    let e = Protocol::from_toml(&unknown, "t.toml").unwrap_err().to_string();
    assert!(e.contains("unknown measure \"swingup_time\""), "{e}");
    let zero = text.replace("velocity_cost = 1000.0", "velocity_cost = 0.0");
    let e = Protocol::from_toml(&zero, "t.toml").unwrap_err().to_string();
    assert!(
        e.contains("score.normalizers.velocity_cost = 0: a normalizer is a positive number"),
        "{e}"
    );
}

#[test]
fn the_v2_board_scores_by_tanh_over_its_five_measures() {
    let protocol = Protocol::load("dfki-perf-v2").unwrap();
    let rule = protocol.performance().unwrap();
    let weighted: Vec<&str> = rule.weighted().map(|t| t.measure.name()).collect();
    assert_eq!(
        weighted,
        [
            "swing_up_time",
            "energy",
            "torque_cost",
            "torque_smoothness",
            "velocity_cost"
        ]
    );
    // History SAC's published measures give its published 0.682.
    let values: Vec<(Measure, f64)> = rule
        .terms
        .iter()
        .map(|t| {
            let v = match t.measure {
                Measure::SwingUpTime => 1.15,
                Measure::Energy => 7.67,
                Measure::TorqueCost => 2.36,
                Measure::TorqueSmoothness => 0.007,
                Measure::VelocityCost => 62.07,
                _ => 0.0,
            };
            (t.measure, v)
        })
        .collect();
    assert!(
        (rule.combine(&values) - 0.682).abs() < 0.002,
        "{}",
        rule.combine(&values)
    );
}

#[test]
fn the_command_prints_the_boards_row_and_writes_the_measures_as_json() {
    let o = pendubot(&[
        "robustness",
        "--protocol",
        "dfki-perf-v2",
        "--scenario",
        "dfki-energy-pfl",
        "--json",
        "-",
    ]);
    assert_eq!(o.status.code(), Some(0));
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // The v2 board's columns, in its order: no peak nor integrated torque.
    let text = String::from_utf8(o.stdout.clone()).unwrap();
    let at: Vec<usize> = [
        "success",
        "swing_up_time",
        "energy",
        "torque_cost",
        "torque_smoothness",
        "velocity_cost",
        "score",
    ]
    .iter()
    .map(|k| text.find(&format!("\"{k}\": ")).unwrap())
    .collect();
    assert!(at.windows(2).all(|w| w[0] < w[1]), "{text}");
    assert_eq!(json.as_object().unwrap().len(), 7, "{text}");
    // On design C.1 the Energy PFL entry of design A.0 does not stay up: no swing-up, score 0.
    assert_eq!(json["success"], false);
    assert_eq!(json["score"], 0.0);
    assert_rejected_with(
        &[
            "robustness",
            "--protocol",
            "dfki-perf-v1",
            "--scenario",
            "dfki-energy-pfl",
        ],
        &[("--out", "p.png")],
        "scores one run: write it with --csv",
    );
}

#[test]
fn the_leaderboard_names_its_source_and_marks_our_rows() {
    let o = pendubot(&[
        "leaderboard",
        "--board",
        "dfki-perf-v1",
        "--scenario",
        "dfki-energy-pfl",
    ]);
    assert_eq!(o.status.code(), Some(0));
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(text.contains("real_ai_gym_leaderboard archived_leaderboards/pendubot_simulation_performance_leaderboard_v1.csv at 81ea5bc877d4"), "{text}");
    assert!(
        text.contains("| Energy PFL | published (fwiebe) | 4.800 | 53.750 |"),
        "{text}"
    );
    assert!(
        text.contains("| **dfki-energy-pfl** | **ours, computed here** | 4.804 | 53.751 |"),
        "{text}"
    );
    assert_rejected_with(
        &["leaderboard", "--board", "dfki-v3"],
        &[],
        "--board dfki-v3: not a board; give one of dfki-v1, dfki-v2, dfki-perf-v1, dfki-perf-v2, or all",
    );
}

/// The book's law tuned for each board: each preset scores on its own board what
/// docs/robustness.md's table says (its bold entry, as `pendubot leaderboard` rounds it).
#[test]
fn each_book_law_preset_scores_on_its_board_what_the_docs_say() {
    use pendubot_batch::robustness::scores;
    let docs = std::fs::read_to_string("docs/robustness.md").unwrap();
    for (column, board) in ["dfki-v1", "dfki-v2", "dfki-perf-v1", "dfki-perf-v2"]
        .into_iter()
        .enumerate()
    {
        let preset = format!("dfki-book-law-{}", board.trim_start_matches("dfki-"));
        let row = docs
            .lines()
            .find(|l| l.starts_with(&format!("| `{preset}` |")))
            .unwrap_or_else(|| panic!("no row for {preset}"));
        let cell = row.split('|').nth(2 + column).unwrap().trim();
        let protocol = Protocol::load(board).unwrap();
        let scenario = Scenario::preset(&preset).unwrap();
        let engine = Engine::new(protocol.clone(), &scenario, 0).unwrap();
        let shown = match protocol.performance() {
            Some(rule) => format!("{:.3}", performance(&engine, rule).unwrap().score),
            None => {
                let records = engine.run_cpu(&mut |_| Ok(())).unwrap();
                format!("{:.1} %", 100.0 * scores(&protocol, &records).overall)
            }
        };
        assert!(
            cell.starts_with(&format!("**{shown},")),
            "{preset} on {board}: {shown}, the docs say {cell}"
        );
    }
}
