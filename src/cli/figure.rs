//! `pendubot figure 5.2|5.3|5.4|all`: the book's figures redrawn from a run of the
//! preset they show, offscreen, to PNG files, with the text's claims beside ours.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;

use super::{Stdout, check_output, step_progress};
use pendubot_app::headless::{FrameMaker, Recording, map_frame_scale, parse_size};
use pendubot_app::ui::figure::{Claim, Figure, FigureData, figure_frame_ui};
use pendubot_core::output::write_png;
use pendubot_core::scenario::Scenario;

#[derive(Debug, Args)]
pub struct FigureArgs {
    /// Which figure of the book: 5.2, 5.3, 5.4, or all (one PNG each).
    #[arg(value_name = "5.2|5.3|5.4|all")]
    pub figure: String,
    /// The PNG to write; for `all`, a folder to write figure-5.2.png etc. into
    /// (default: figure-N.png in the current folder).
    #[arg(long, value_name = "FILE.png|DIR")]
    pub out: Option<PathBuf>,
    /// Picture size in pixels (text and lines grow with it).
    #[arg(long, value_name = "WxH", default_value = "1280x960")]
    pub size: String,
    /// Light theme, for print (the default).
    #[arg(long, conflicts_with = "dark")]
    pub light: bool,
    /// Dark theme, as the app.
    #[arg(long)]
    pub dark: bool,
    /// Use the adapter whose name contains this (default: a software adapter first).
    #[arg(long, value_name = "NAME")]
    pub adapter: Option<String>,
}

/// Which figures a command line asks for.
fn figures(text: &str) -> Result<Vec<Figure>> {
    if text == "all" {
        return Ok(Figure::ALL.to_vec());
    }
    match Figure::parse(text) {
        Some(f) => Ok(vec![f]),
        None => bail!("unknown figure {text}: give 5.2, 5.3, 5.4 or all"),
    }
}

/// Where each figure goes, checked before any work.
fn outputs(figures: &[Figure], out: Option<&Path>) -> Result<Vec<PathBuf>> {
    let name = |f: &Figure| format!("figure-{}.png", f.number());
    let paths: Vec<PathBuf> = match (figures, out) {
        ([f], None) => vec![PathBuf::from(name(f))],
        ([_], Some(path)) => {
            if path.is_dir() {
                bail!("--out {}: is a folder; give a file name ending in .png", path.display());
            }
            if !path.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")) {
                bail!("--out {}: give a file name ending in .png", path.display());
            }
            vec![path.to_path_buf()]
        }
        (all, dir) => {
            let dir = dir.unwrap_or(Path::new("."));
            if !dir.is_dir() {
                bail!(
                    "--out {}: `figure all` writes one PNG per figure into a folder; give an existing folder",
                    dir.display()
                );
            }
            all.iter().map(|f| dir.join(name(f))).collect()
        }
    };
    for p in &paths {
        check_output("--out", p)?;
    }
    Ok(paths)
}

/// A run of `figure`'s preset over `span` seconds, polling the stop flag.
pub fn record(figure: Figure, span: f64) -> Result<(Scenario, Recording)> {
    let scenario = Scenario::preset(figure.preset())?;
    let mut recording = Recording::new(scenario.clone())?;
    let steps = recording.sim.steps_until(span);
    let progress = step_progress(&format!("figure {}", figure.number()), steps);
    recording.advance_polling(span, &progress)?;
    progress.finish_and_clear();
    Ok((scenario, recording))
}

/// The picture of `figure` from `recording` (a run of `scenario`) over `span`
/// seconds, and its claims: RGBA8, rows packed.
pub fn draw(
    maker: &mut FrameMaker,
    figure: Figure,
    span: f64,
    (scenario, recording): (&Scenario, &Recording),
    size: [u32; 2],
    dark: bool,
) -> Result<(Vec<u8>, Vec<Claim>)> {
    let data = FigureData::new(figure, span, recording.app.data(), scenario)?;
    // The figure's theme, then the theme as it was (an app's frames set theirs only
    // when it changes), as `FrameMaker::render_map` does.
    let ctx = maker.context().clone();
    let theme = ctx.options(|o| o.theme_preference);
    ctx.set_theme(if dark { egui::Theme::Dark } else { egui::Theme::Light });
    let rgba = maker.render_ui(size, map_frame_scale(size), |ui| figure_frame_ui(ui, &data));
    ctx.set_theme(theme);
    Ok((rgba?, data.claims))
}

pub(crate) fn run(args: FigureArgs) -> Result<i32> {
    let figures = figures(&args.figure)?;
    let size = parse_size(&args.size)?;
    let paths = outputs(&figures, args.out.as_deref())?;
    let mut maker = FrameMaker::new(args.adapter.as_deref())?;
    maker.check_size(size, map_frame_scale(size))?;
    // Every picture is made before any is written: a failed run or an interrupt
    // leaves nothing behind.
    let mut pictures = Vec::new();
    let mut runs: Vec<(&str, (Scenario, Recording))> = Vec::new();
    for &figure in &figures {
        if !runs.iter().any(|(p, _)| *p == figure.preset()) {
            runs.push((figure.preset(), record(figure, figure.span())?));
        }
        let Some((_, (scenario, recording))) = runs.iter().find(|(p, _)| *p == figure.preset()) else {
            bail!("no run of {} for figure {}", figure.preset(), figure.number());
        };
        pictures.push(draw(
            &mut maker,
            figure,
            figure.span(),
            (scenario, recording),
            size,
            args.dark,
        )?);
    }
    let mut written: Vec<&Path> = Vec::new();
    let mut report = String::new();
    for ((figure, path), (rgba, claims)) in figures.iter().zip(&paths).zip(&pictures) {
        // A failed write leaves that file as it was; the figures written before it
        // are whole and stay (removing them would lose the files they replaced).
        if let Err(e) = write_png(path, size[0], size[1], rgba) {
            let before: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
            return Err(e).context(if before.is_empty() {
                "--out".to_string()
            } else {
                format!("--out (already written: {})", before.join(", "))
            });
        }
        written.push(path);
        report += &format!(
            "figure {} ({}, 0-{} s) -> {}\n",
            figure.number(),
            figure.preset(),
            figure.span(),
            path.display()
        );
        for c in claims {
            report += &format!("  {}\n", c.line());
        }
    }
    super::say(format_args!(
        "wrote {} figure(s) ({}x{}, {})\n",
        written.len(),
        size[0],
        size[1],
        maker.adapter_name()
    ));
    Stdout::print(report)?;
    Ok(0)
}
