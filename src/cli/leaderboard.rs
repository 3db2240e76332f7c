//! `pendubot leaderboard`: the DFKI platform's pendubot simulation boards, each with its
//! published rows (named as published, with the board's source) and ours computed now,
//! ranked by score, as Markdown tables and pictures (a bar per entry, per criterion).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;

use super::pictures::{Painter, parse_size};
use super::{Reports, Stdout, check_output, is_stdout};
use pendubot_batch::robustness::leaderboard::{Board, BoardKind, Origin, Row, board_names, our_row, ranked};
use pendubot_batch::robustness::performance::Measure;
use pendubot_core::output::{Staged, commit, stage_png, write_atomic};
use pendubot_core::scenario::Scenario;

#[derive(Debug, Args)]
pub struct LeaderboardArgs {
    /// The board: dfki-v1, dfki-v2 (robustness), dfki-perf-v1, dfki-perf-v2
    /// (performance), or all (repeatable).
    #[arg(long, value_name = "NAME|all", default_value = "all")]
    pub board: Vec<String>,
    /// A scenario whose controller is scored and ranked in (a preset name or a TOML
    /// file; repeatable).
    #[arg(long, value_name = "NAME|FILE", default_value = "dfki-pendubot")]
    pub scenario: Vec<String>,
    /// Write the tables as Markdown here as well, or to standard output only with -.
    #[arg(long, value_name = "FILE.md|-")]
    pub markdown: Option<PathBuf>,
    /// Draw each board here: a panel per criterion and one for the score, a bar per
    /// entry; with several boards, FILE-BOARD.png for each.
    #[arg(long, value_name = "FILE.png")]
    pub out: Option<PathBuf>,
    /// The picture's size in pixels.
    #[arg(long, value_name = "WxH", default_value = "1600x900")]
    pub size: String,
    /// The adapter the pictures are drawn on, by (part of) its name.
    #[arg(long, value_name = "NAME")]
    pub adapter: Option<String>,
}

/// Where board `name`'s picture goes: `out` itself for one board, else `stem-name.png`.
fn picture_path(out: &std::path::Path, name: &str, several: bool) -> PathBuf {
    if !several {
        return out.to_path_buf();
    }
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    out.with_file_name(format!("{stem}-{name}.png"))
}

/// A column's title on `board`.
fn title(board: &Board, column: &str) -> String {
    match board.kind {
        BoardKind::Performance => Measure::ALL
            .iter()
            .find(|m| m.name() == column)
            .map_or(column.to_string(), |m| m.title().to_string()),
        BoardKind::Robustness => {
            let mut t = column.replace('_', " ");
            if let Some(first) = t.get(..1) {
                t = first.to_uppercase() + &t[1..];
            }
            format!("{t} [%]")
        }
    }
}

/// A cell of Markdown: bars and line breaks cannot end it.
fn cell(text: &str) -> String {
    text.replace('|', "\\|").replace(['\n', '\r'], " ")
}

/// One board's table: rank, controller, whose row it is, each column, the score.
pub fn table(board: &Board, rows: &[Row]) -> String {
    let mut out = format!("### {} (`{}`)\n\n", board.title, board.board);
    let mut header = vec!["Rank".to_string(), "Controller".to_string(), "Row".to_string()];
    header.extend(board.columns.iter().map(|c| title(board, c)));
    header.push("Score".to_string());
    out += &format!("| {} |\n", header.join(" | "));
    out += &format!("|{}\n", " --- |".repeat(header.len()));
    for (rank, row) in rows.iter().enumerate() {
        let whose = match &row.origin {
            Origin::Published { user } => format!("published ({})", cell(user)),
            Origin::Ours { .. } => "**ours, computed here**".to_string(),
        };
        let name = match &row.origin {
            Origin::Published { .. } => cell(&row.name),
            Origin::Ours { .. } => format!("**{}**", cell(&row.name)),
        };
        let mut cells = vec![(rank + 1).to_string(), name, whose];
        cells.extend(row.values.iter().map(|v| match (v, board.kind) {
            (None, _) => "-".to_string(),
            (Some(v), BoardKind::Robustness) => format!("{v:.1}"),
            (Some(v), BoardKind::Performance) => format!("{v:.3}"),
        }));
        cells.push(format!("{:.3}", row.score));
        out += &format!("| {} |\n", cells.join(" | "));
    }
    out += &format!(
        "\nPublished rows: {} (as the board prints them, rounded there). Rows marked ours: computed by this program on protocol `{}`, seed 0, from the scenario named.\n",
        board.source, board.board
    );
    out
}

pub(crate) fn run(args: LeaderboardArgs) -> Result<i32> {
    let mut names: Vec<String> = Vec::new();
    for b in &args.board {
        if b == "all" {
            names.extend(board_names().into_iter().map(str::to_string));
        } else if board_names().contains(&b.as_str()) {
            names.push(b.clone());
        } else {
            bail!(
                "--board {b}: not a board; give one of {}, or all",
                board_names().join(", ")
            );
        }
    }
    names.dedup();
    if let Some(path) = &args.markdown {
        if !is_stdout(path) && !path.extension().is_some_and(|e| e.eq_ignore_ascii_case("md")) {
            bail!(
                "--markdown {}: give a file name ending in .md, or - for standard output",
                path.display()
            );
        }
        check_output("--markdown", path)?;
    }
    let size = parse_size(&args.size)?;
    let several = names.len() > 1;
    let mut painter = match &args.out {
        Some(out) => {
            if !out.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")) {
                bail!("--out {}: give a file name ending in .png", out.display());
            }
            for name in &names {
                check_output("--out", &picture_path(out, name, several))?;
            }
            Some(Painter::for_size(args.adapter.as_deref(), "leaderboard", size)?)
        }
        None => None,
    };
    let scenarios = args
        .scenario
        .iter()
        .map(|s| {
            let scenario = Scenario::load(s).with_context(|| format!("--scenario {s}"))?;
            scenario.setup().with_context(|| format!("--scenario {s}"))?;
            Ok((s.clone(), scenario))
        })
        .collect::<Result<Vec<_>>>()?;
    let reports = Reports {
        to_stderr: args.markdown.as_deref().is_some_and(is_stdout),
    };
    let mut text = String::new();
    let mut staged: Vec<Staged> = Vec::new();
    let mut written: Vec<PathBuf> = Vec::new();
    for name in &names {
        let board = Board::load(name)?;
        let ours = scenarios
            .iter()
            .map(|(arg, s)| {
                let shown = if s.name.is_empty() {
                    arg.as_str()
                } else {
                    s.name.as_str()
                };
                our_row(&board, shown, s)
            })
            .collect::<Result<Vec<_>, _>>()?;
        let rows = ranked(&board, &ours);
        text += &table(&board, &rows);
        text += "\n";
        if let (Some(out), Some(painter)) = (&args.out, &mut painter) {
            let titles: Vec<String> = board.columns.iter().map(|c| title(&board, c)).collect();
            let rgba = painter.leaderboard(size, &board, &rows, &titles).context("--out")?;
            let path = picture_path(out, name, several);
            staged.push(stage_png(&path, size[0], size[1], &rgba).context("--out")?);
            written.push(path);
        }
    }
    match &args.markdown {
        Some(path) if is_stdout(path) => Stdout::print(&text).context("--markdown -")?,
        Some(path) => {
            reports.print(&text)?;
            write_atomic(path, |w| Ok(std::io::Write::write_all(w, text.as_bytes())?))
                .with_context(|| format!("--markdown {}", path.display()))?;
            reports.print(format_args!("wrote {}\n", path.display()))?;
        }
        None => reports.print(&text)?,
    }
    commit(staged)?;
    for path in written {
        reports.print(format_args!("wrote {}\n", path.display()))?;
    }
    Ok(0)
}
