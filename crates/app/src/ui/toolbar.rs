//! The toolbar: play, step, reset, the preset, the time scale, the history and the
//! look of the UI.

use super::{Action, History, LabApp};
use pendubot_core::scenario::PRESETS;

impl LabApp {
    pub(super) fn toolbar_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            let running = self.running();
            if ui
                .button(if running { "Pause" } else { "Play" })
                .on_hover_text("Space")
                .clicked()
            {
                self.act(Action::TogglePlay);
            }
            if ui.button("Step").on_hover_text("S: one step of dt").clicked() {
                self.act(Action::Step);
            }
            if ui.button("Reset").on_hover_text("R").clicked() {
                self.act(Action::Reset);
            }
            ui.separator();
            let mut chosen = None;
            egui::ComboBox::from_label("scenario")
                .selected_text(if self.scenario.name.is_empty() {
                    "scenario"
                } else {
                    &self.scenario.name
                })
                .show_ui(ui, |ui| {
                    for (name, _) in PRESETS {
                        if ui.selectable_label(self.scenario.name == name, name).clicked() {
                            chosen = Some(name);
                        }
                    }
                    // The Compare menu (also the C window): only in the open list, so
                    // the toolbar looks as before.
                    ui.separator();
                    ui.label("compare with (C)");
                    self.compare_menu_ui(ui);
                });
            if let Some(name) = chosen {
                self.act(Action::LoadPreset(name));
            }
            ui.separator();
            ui.label("time scale");
            let mut scale = self.settings.time_scale;
            let (low, high) = pendubot_core::scenario::lesson::TIME_SCALES;
            let slider = egui::Slider::new(&mut scale, low..=high).logarithmic(true).suffix("x");
            if ui.add_enabled(!self.settings.as_fast_as_possible, slider).changed() {
                self.act(Action::SetTimeScale(scale));
            }
            if ui
                .checkbox(&mut self.settings.as_fast_as_possible, "as fast as possible")
                .changed()
            {
                self.act(Action::TimeScaleChanged);
            }
            ui.separator();
            let mut everything = self.settings.history == History::Everything;
            ui.label("history");
            if ui.selectable_label(!everything, "last 30 s").clicked() {
                everything = false;
                self.settings.history = History::LastSeconds(30.0);
            }
            if ui.selectable_label(everything, "everything").clicked() {
                self.settings.history = History::Everything;
            }
            ui.checkbox(&mut self.settings.log_v, "log V");
            ui.separator();
            if ui.button(if self.settings.dark { "Light" } else { "Dark" }).clicked() {
                self.settings.dark = !self.settings.dark;
            }
            ui.label("UI scale");
            ui.add(
                egui::DragValue::new(&mut self.settings.ui_scale)
                    .range(0.5..=3.0)
                    .speed(0.01),
            );
            if ui.button("Maps (M)").clicked() {
                self.maps.open = !self.maps.open;
            }
            if ui
                .button("Robustness (U)")
                .on_hover_text("the score under a robustness protocol (dfki-v1, dfki-v2)")
                .clicked()
            {
                self.robustness.open = !self.robustness.open;
            }
            if ui
                .button("Book (B)")
                .on_hover_text("the book's figures for this run")
                .clicked()
            {
                self.book.open = !self.book.open;
            }
            if ui
                .button("Plant (T)")
                .on_hover_text("the plant beside the controller's model, its sensors and motor")
                .clicked()
            {
                self.plant_open = !self.plant_open;
            }
            if ui.button("Help (H)").clicked() {
                self.settings.show_help = !self.settings.show_help;
            }
        });
    }
}
