//! The picture of a protocol run: one panel per criterion, the fraction of runs that
//! succeeded against the level, drawn with egui_plot (the headless path renders it
//! offscreen as the other figures; a window can show the same routine).

use egui::{Color32, RichText, vec2};
use egui_plot::{GridMark, HLine, Line, Plot, PlotPoints, Points};

use pendubot_batch::robustness::{Perturbation, Protocol, RunRecord, ScoreRule, Scores, level_counts};

/// One curve of a panel: a sweep's label and its (x, fraction) points.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Curve {
    pub(crate) label: String,
    pub(crate) points: Vec<[f64; 2]>,
}

/// One criterion's panel.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Panel {
    pub(crate) title: String,
    pub(crate) x_label: String,
    pub(crate) curves: Vec<Curve>,
    /// The more-than-half line of a majority rule.
    pub(crate) majority: bool,
}

/// What the picture shows, made from a run's records.
#[derive(Debug, Clone, PartialEq)]
pub struct Picture {
    pub(crate) caption: String,
    pub(crate) panels: Vec<Panel>,
}

impl Picture {
    pub fn new(protocol: &Protocol, scenario: &str, records: &[RunRecord], scores: &Scores) -> Picture {
        let mut panels = Vec::with_capacity(protocol.criteria.len());
        for (c, criterion) in protocol.criteria.iter().enumerate() {
            let score = scores.criteria.get(c).map_or(0.0, |s| s.score);
            let title = format!("{}: {:.1}%", criterion.title, 100.0 * score);
            let (x_label, curves) = match &criterion.perturbation {
                Perturbation::Pulses(_) => {
                    let points = records
                        .iter()
                        .filter(|r| r.spec.criterion == c)
                        .map(|r| [f64::from(r.spec.repetition + 1), f64::from(u8::from(r.success))])
                        .collect();
                    (
                        "run".to_string(),
                        vec![Curve {
                            label: "success".to_string(),
                            points,
                        }],
                    )
                }
                Perturbation::Sweeps(sweeps) => {
                    let counts = level_counts(protocol, c, records);
                    let fraction = |s: usize, n: usize| if n == 0 { 0.0 } else { s as f64 / n as f64 };
                    // One parameter: against its value; several (the model criterion):
                    // against the level's place in its own range, 0 to 1.
                    let single = sweeps.len() == 1;
                    let curves = sweeps
                        .iter()
                        .zip(&counts)
                        .map(|(sweep, levels)| Curve {
                            label: if single {
                                sweep.label.clone()
                            } else {
                                format!("{} {}..{}", sweep.label, sweep.from, sweep.to)
                            },
                            points: levels
                                .iter()
                                .enumerate()
                                .map(|(i, &(v, s, n))| {
                                    let x = if single {
                                        v
                                    } else {
                                        i as f64 / f64::from(sweep.levels.saturating_sub(1).max(1))
                                    };
                                    [x, fraction(s, n)]
                                })
                                .collect(),
                        })
                        .collect();
                    let x_label = if single {
                        sweeps[0].label.clone()
                    } else {
                        "level in its range (0: first, 1: last)".to_string()
                    };
                    (x_label, curves)
                }
            };
            panels.push(Panel {
                title,
                x_label,
                curves,
                majority: criterion.score == ScoreRule::Majority,
            });
        }
        let mut caption = format!(
            "{} on {}: overall {:.1}%",
            protocol.name,
            scenario,
            100.0 * scores.overall
        );
        if !protocol.description.is_empty() {
            caption += &format!(" ({})", protocol.description);
        }
        Picture { caption, panels }
    }
}

/// Distinct colours for the curves of a panel.
const COLOURS: [Color32; 10] = [
    Color32::from_rgb(0, 90, 180),
    Color32::from_rgb(220, 100, 0),
    Color32::from_rgb(0, 150, 70),
    Color32::from_rgb(200, 30, 40),
    Color32::from_rgb(130, 70, 180),
    Color32::from_rgb(140, 90, 60),
    Color32::from_rgb(220, 90, 170),
    Color32::from_rgb(100, 100, 100),
    Color32::from_rgb(170, 170, 0),
    Color32::from_rgb(0, 170, 190),
];

/// The picture filling `ui`: the caption, then the panels three to a row.
pub(crate) fn picture_ui(ui: &mut egui::Ui, picture: &Picture) {
    let size = ui.available_size();
    let spacing = ui.spacing().item_spacing;
    ui.vertical(|ui| {
        let caption = ui.label(RichText::new(&picture.caption).size(15.0).strong());
        let columns = 3usize.min(picture.panels.len().max(1));
        let rows = picture.panels.len().div_ceil(columns).max(1);
        let height = (size.y - caption.rect.height() - spacing.y) / rows as f32 - spacing.y;
        let cell = vec2(
            ((size.x - spacing.x * (columns as f32 - 1.0)) / columns as f32).max(80.0),
            height.max(80.0),
        );
        for (r, row) in picture.panels.chunks(columns).enumerate() {
            ui.horizontal(|ui| {
                for (c, panel) in row.iter().enumerate() {
                    ui.allocate_ui(cell, |ui| panel_ui(ui, panel, r * columns + c, cell));
                }
            });
        }
    });
}

/// The picture as a whole frame (the headless path): white for print unless dark.
pub fn picture_frame_ui(ui: &mut egui::Ui, picture: &Picture) {
    super::look::print_frame_ui(ui, |ui| picture_ui(ui, picture));
}

fn panel_ui(ui: &mut egui::Ui, panel: &Panel, index: usize, cell: egui::Vec2) {
    ui.vertical(|ui| {
        let label = ui.label(RichText::new(&panel.title).strong());
        let height = (cell.y - label.rect.height() - ui.spacing().item_spacing.y).max(40.0);
        let plot = Plot::new(("robustness", index))
            .width(cell.x)
            .height(height)
            .x_axis_label(panel.x_label.clone())
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .allow_boxed_zoom(false)
            .allow_double_click_reset(false)
            .show_x(false)
            .show_y(false);
        if panel.curves.len() > 1 {
            rows_ui(ui, plot, panel);
        } else {
            curve_ui(ui, plot, panel);
        }
    });
}

/// One parameter: the fraction of successes against the level.
fn curve_ui(ui: &mut egui::Ui, plot: Plot, panel: &Panel) {
    plot.y_axis_label("success")
        .include_y(0.0)
        .include_y(1.05)
        .show(ui, |plot| {
            if panel.majority {
                plot.hline(HLine::new("more than half", 0.5).color(Color32::GRAY).width(1.0));
            }
            for curve in &panel.curves {
                let colour = COLOURS[0];
                plot.line(
                    Line::new(curve.label.clone(), PlotPoints::from(curve.points.clone()))
                        .color(colour)
                        .width(1.5),
                );
                plot.points(
                    Points::new(curve.label.clone(), PlotPoints::from(curve.points.clone()))
                        .color(colour)
                        .radius(2.5),
                );
            }
        });
}

/// Several parameters (the model criterion): a row of dots each, the first on top,
/// filled green where the level succeeded (its fraction, with repetitions) and red
/// where it failed.
fn rows_ui(ui: &mut egui::Ui, plot: Plot, panel: &Panel) {
    let n = panel.curves.len();
    let labels: Vec<String> = panel.curves.iter().map(|c| c.label.clone()).collect();
    plot.y_grid_spacer(move |_| {
        (0..n)
            .map(|i| GridMark {
                value: i as f64,
                step_size: 1.0,
            })
            .collect()
    })
    .y_axis_formatter(move |mark, _| {
        let row = mark.value.round();
        if (row - mark.value).abs() > 1e-9 || row < 0.0 || row as usize >= labels.len() {
            return String::new();
        }
        labels[labels.len() - 1 - row as usize].clone()
    })
    .y_axis_min_width(150.0)
    .include_y(-0.6)
    .include_y(n as f64 - 0.4)
    .include_x(-0.03)
    .include_x(1.03)
    .show(ui, |plot| {
        let (mut good, mut bad) = (Vec::new(), Vec::new());
        for (i, curve) in panel.curves.iter().enumerate() {
            let y = (n - 1 - i) as f64;
            for &[x, fraction] in &curve.points {
                if fraction > 0.5 {
                    good.push([x, y]);
                } else {
                    bad.push([x, y]);
                }
            }
        }
        plot.points(
            Points::new("success", PlotPoints::from(good))
                .color(Color32::from_rgb(0, 150, 70))
                .radius(3.5),
        );
        plot.points(
            Points::new("failure", PlotPoints::from(bad))
                .color(Color32::from_rgb(200, 30, 40))
                .radius(3.5),
        );
    });
}
