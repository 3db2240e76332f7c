//! The DFKI platform's four pendubot simulation leaderboards (robustness v1 and v2,
//! performance v1 and v2) as data: each published row as the board prints it, with the
//! board's source (repository, file, commit), and each board's protocol, so that a
//! controller of ours is scored now and ranked among them, marked as ours.

use serde::Deserialize;

use super::performance::performance;
use super::{Engine, Protocol, RobustnessError, scores};
use pendubot_core::scenario::Scenario;

/// The boards: (name, TOML text), the files under `assets/leaderboards/`; each board's
/// protocol has the same name.
const BOARDS: [(&str, &str); 4] = [
    ("dfki-v1", include_str!("../../../../assets/leaderboards/dfki-v1.toml")),
    ("dfki-v2", include_str!("../../../../assets/leaderboards/dfki-v2.toml")),
    (
        "dfki-perf-v1",
        include_str!("../../../../assets/leaderboards/dfki-perf-v1.toml"),
    ),
    (
        "dfki-perf-v2",
        include_str!("../../../../assets/leaderboards/dfki-perf-v2.toml"),
    ),
];

pub fn board_names() -> Vec<&'static str> {
    BOARDS.iter().map(|(n, _)| *n).collect()
}

/// What a board ranks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BoardKind {
    /// Criteria in percent, the overall score a fraction.
    Robustness,
    /// Measures in their units, the score a fraction.
    Performance,
}

/// A published row.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Entry {
    pub name: String,
    pub user: String,
    pub description: String,
    /// Performance boards: successful runs of runs, as printed ("1/1").
    pub success: Option<String>,
    /// One per column, as the board prints them.
    pub values: Vec<f64>,
    pub score: f64,
}

/// A board: its published rows and where they come from.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Board {
    pub board: String,
    pub title: String,
    /// Repository, file and commit of the published rows.
    pub source: String,
    pub kind: BoardKind,
    /// The criteria's or measures' names (the protocol's keys), in the board's order.
    pub columns: Vec<String>,
    #[serde(rename = "entry")]
    pub entries: Vec<Entry>,
}

impl Board {
    /// A board by name.
    pub fn load(name: &str) -> Result<Board, RobustnessError> {
        let (_, text) = BOARDS
            .iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| RobustnessError::Board { name: name.to_string() })?;
        let board: Board = toml::from_str(text).map_err(|e| RobustnessError::Malformed {
            origin: format!("leaderboard {name}"),
            line: None,
            message: e.message().to_string(),
        })?;
        Ok(board)
    }

    /// The board's protocol (of the same name).
    pub fn protocol(&self) -> Result<Protocol, RobustnessError> {
        Protocol::load(&self.board)
    }
}

/// Whether a row is the board's or computed here.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// Published on the board, by this user.
    Published { user: String },
    /// Computed by this program, on this scenario.
    Ours { scenario: String },
}

/// A row of the ranked table: the published ones as printed, ours as computed.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub name: String,
    pub origin: Origin,
    /// One per column (criteria in percent, measures in their units); None where a
    /// measure has no value (a swing-up that never came).
    pub values: Vec<Option<f64>>,
    pub score: f64,
}

/// Our row for `scenario` on `board`: its protocol's score, computed now (seed 0, as
/// `pendubot robustness` gives it).
pub fn our_row(board: &Board, name: &str, scenario: &Scenario) -> Result<Row, RobustnessError> {
    let protocol = board.protocol()?;
    let engine = Engine::new(protocol, scenario, 0)?;
    let protocol = engine.protocol();
    let origin = Origin::Ours {
        scenario: name.to_string(),
    };
    if let Some(rule) = protocol.performance() {
        let p = performance(&engine, rule)?;
        let values = board
            .columns
            .iter()
            .map(|c| {
                p.values
                    .iter()
                    .find(|(m, _)| m.name() == c)
                    .map(|(_, v)| *v)
                    .filter(|v| v.is_finite())
            })
            .collect();
        return Ok(Row {
            name: name.to_string(),
            origin,
            values,
            score: p.score,
        });
    }
    let records = engine.run_cpu(&mut |_| Ok(()))?;
    let s = scores(protocol, &records);
    let values = board
        .columns
        .iter()
        .map(|c| s.criteria.iter().find(|k| &k.name == c).map(|k| 100.0 * k.score))
        .collect();
    Ok(Row {
        name: name.to_string(),
        origin,
        values,
        score: s.overall,
    })
}

/// The board's published rows and `ours`, best score first (published first among equals).
pub fn ranked(board: &Board, ours: &[Row]) -> Vec<Row> {
    let mut rows: Vec<Row> = board
        .entries
        .iter()
        .map(|e| Row {
            name: e.name.clone(),
            origin: Origin::Published { user: e.user.clone() },
            values: e.values.iter().map(|v| Some(*v)).collect(),
            score: e.score,
        })
        .chain(ours.iter().cloned())
        .collect();
    rows.sort_by(|a, b| b.score.total_cmp(&a.score));
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_board_loads_with_a_value_per_column_and_its_protocol() {
        for name in board_names() {
            let board = Board::load(name).expect("board");
            assert_eq!(board.board, name);
            assert!(board.source.contains("real_ai_gym_leaderboard"), "{}", board.source);
            assert!(board.entries.len() >= 7, "{name}");
            for e in &board.entries {
                assert_eq!(e.values.len(), board.columns.len(), "{name} {}", e.name);
            }
            let protocol = board.protocol().expect("protocol");
            match board.kind {
                BoardKind::Robustness => {
                    let names: Vec<&str> = protocol.criteria.iter().map(|c| c.name.as_str()).collect();
                    assert_eq!(names, board.columns, "{name}");
                }
                BoardKind::Performance => {
                    let rule = protocol.performance().expect("a performance protocol");
                    let names: Vec<&str> = rule.weighted().map(|t| t.measure.name()).collect();
                    assert_eq!(names, board.columns, "{name}");
                }
            }
        }
    }

    #[test]
    fn the_ranking_puts_ours_by_score_among_the_published() {
        let board = Board::load("dfki-perf-v1").expect("board");
        let ours = Row {
            name: "x".into(),
            origin: Origin::Ours { scenario: "x".into() },
            values: vec![None; 7],
            score: 0.85,
        };
        let rows = ranked(&board, std::slice::from_ref(&ours));
        // Published above 0.85: mcpilco 0.891, SAC LQR 0.876, iLQR MPC 0.861.
        assert_eq!(rows.iter().position(|r| r == &ours), Some(3));
        assert!(rows.windows(2).all(|w| w[0].score >= w[1].score));
    }
}
