//! The picture of a leaderboard: one panel per criterion (and one for the score), a bar
//! per entry, ours coloured apart from the published ones, drawn with egui_plot as the
//! robustness picture is.

use egui::{Color32, RichText, vec2};
use egui_plot::{Bar, BarChart, GridMark, Plot};

use pendubot_batch::robustness::leaderboard::{Board, Origin, Row};

/// One panel: a title and a value per entry (None: no value, no bar).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct BarPanel {
    pub(crate) title: String,
    pub(crate) values: Vec<Option<f64>>,
}

/// What the picture shows: the entries' names, whether each is ours, the panels.
#[derive(Debug, Clone, PartialEq)]
pub struct BoardPicture {
    pub(crate) caption: String,
    pub(crate) names: Vec<String>,
    pub(crate) ours: Vec<bool>,
    pub(crate) panels: Vec<BarPanel>,
}

impl BoardPicture {
    /// The picture of `board`'s ranked `rows`, the columns titled by `titles`.
    pub fn new(board: &Board, rows: &[Row], titles: &[String]) -> BoardPicture {
        let mut panels: Vec<BarPanel> = titles
            .iter()
            .enumerate()
            .map(|(c, title)| BarPanel {
                title: title.clone(),
                values: rows.iter().map(|r| r.values.get(c).copied().flatten()).collect(),
            })
            .collect();
        panels.push(BarPanel {
            title: "Score".to_string(),
            values: rows.iter().map(|r| Some(r.score)).collect(),
        });
        BoardPicture {
            caption: format!(
                "{} ({}): published rows in blue ({}), ours in orange, computed here",
                board.title, board.board, board.source
            ),
            names: rows.iter().map(|r| r.name.clone()).collect(),
            ours: rows.iter().map(|r| matches!(r.origin, Origin::Ours { .. })).collect(),
            panels,
        }
    }
}

const PUBLISHED: Color32 = Color32::from_rgb(0, 90, 180);
const OURS: Color32 = Color32::from_rgb(220, 100, 0);

/// The picture as a whole frame (the headless path): white for print unless dark.
pub fn board_frame_ui(ui: &mut egui::Ui, picture: &BoardPicture) {
    super::look::print_frame_ui(ui, |ui| board_ui(ui, picture));
}

/// The caption, then the panels four to a row, each a horizontal bar per entry (the
/// best first, on top).
fn board_ui(ui: &mut egui::Ui, picture: &BoardPicture) {
    let size = ui.available_size();
    let spacing = ui.spacing().item_spacing;
    ui.vertical(|ui| {
        let caption = ui.label(RichText::new(&picture.caption).size(14.0).strong());
        let columns = 4usize.min(picture.panels.len().max(1));
        let rows = picture.panels.len().div_ceil(columns).max(1);
        let height = (size.y - caption.rect.height() - spacing.y) / rows as f32 - spacing.y;
        let cell = vec2(
            ((size.x - spacing.x * (columns as f32 - 1.0)) / columns as f32).max(80.0),
            height.max(80.0),
        );
        for (r, row) in picture.panels.chunks(columns).enumerate() {
            ui.horizontal(|ui| {
                for (c, panel) in row.iter().enumerate() {
                    let index = r * columns + c;
                    ui.allocate_ui(cell, |ui| panel_ui(ui, picture, panel, index, cell));
                }
            });
        }
    });
}

fn panel_ui(ui: &mut egui::Ui, picture: &BoardPicture, panel: &BarPanel, index: usize, cell: egui::Vec2) {
    ui.vertical(|ui| {
        let label = ui.label(RichText::new(&panel.title).strong());
        let height = (cell.y - label.rect.height() - ui.spacing().item_spacing.y).max(40.0);
        let n = picture.names.len();
        let names = picture.names.clone();
        // The entry names on the first panel of each row only would leave the others
        // unreadable alone: every panel names its bars.
        Plot::new(("leaderboard", index))
            .width(cell.x)
            .height(height)
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .allow_boxed_zoom(false)
            .allow_double_click_reset(false)
            .show_x(false)
            .show_y(false)
            .include_x(0.0)
            .y_grid_spacer(move |_| {
                (0..n)
                    .map(|i| GridMark {
                        value: i as f64,
                        step_size: 1.0,
                    })
                    .collect()
            })
            .y_axis_formatter(move |mark, _| {
                let row = mark.value.round();
                if (row - mark.value).abs() > 1e-9 || row < 0.0 || row as usize >= names.len() {
                    return String::new();
                }
                names[names.len() - 1 - row as usize].clone()
            })
            .y_axis_min_width(110.0)
            .show(ui, |plot| {
                let bars: Vec<Bar> = panel
                    .values
                    .iter()
                    .enumerate()
                    .filter_map(|(i, v)| {
                        v.map(|v| {
                            let colour = if picture.ours[i] { OURS } else { PUBLISHED };
                            Bar::new((n - 1 - i) as f64, v)
                                .name(&picture.names[i])
                                .fill(colour)
                                .width(0.7)
                        })
                    })
                    .collect();
                plot.bar_chart(BarChart::new(panel.title.clone(), bars).horizontal());
            });
    });
}
