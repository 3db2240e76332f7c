//! The app's Book window: the book's figures 5.2-5.4 for the current run (drawn by
//! `figure_ui`, as `pendubot figure` draws them), with a compared run over it.

use super::compare::ComparePanel;
use super::figure::{Figure, FigureData, figure_ui};
use super::{Action, Shared};

/// The app's Book window: which figure it shows.
#[derive(Debug, Clone, PartialEq)]
pub struct BookPanel {
    pub open: bool,
    pub figure: Figure,
}

impl Default for BookPanel {
    fn default() -> Self {
        Self {
            open: false,
            figure: Figure::Angles,
        }
    }
}

impl BookPanel {
    /// The Book window: the chosen figure of the book for the current run, `compare`'s
    /// run over it.
    pub(super) fn window_ui(&mut self, ui: &mut egui::Ui, shared: &mut Shared, compare: &ComparePanel) {
        let mut open = self.open;
        let mut load = None;
        egui::Window::new("Book")
            .open(&mut open)
            .default_size([900.0, 680.0])
            .show(ui.ctx(), |ui| {
                ui.horizontal(|ui| {
                    for f in Figure::ALL {
                        let text = format!("Figure {}", f.number());
                        if ui.selectable_label(self.figure == f, text).clicked() {
                            self.figure = f;
                        }
                    }
                    ui.separator();
                    let preset = self.figure.preset();
                    if ui
                        .button(format!("Run {preset}"))
                        .on_hover_text("load the preset the book's figure shows")
                        .clicked()
                    {
                        load = Some(preset);
                    }
                });
                let figure = self.figure;
                match FigureData::new(figure, figure.span(), &shared.data, &shared.edited.scenario) {
                    Ok(mut data) => {
                        data.compared = compare.overlay();
                        figure_ui(ui, &data);
                    }
                    Err(e) => {
                        ui.label(format!("The scenario is not valid: {e}"));
                    }
                }
            });
        self.open = open;
        if let Some(preset) = load {
            shared.act(Action::LoadPreset(preset));
        }
    }
}
