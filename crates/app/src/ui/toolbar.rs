//! The toolbar: play, step, reset, the preset, the time scale, the history and the
//! look of the UI.

use super::compare::ComparePanel;
use super::{Action, History, Shared, Window};
use pendubot_core::scenario::PRESETS;

/// The toolbar; the scenario menu lists `compare`'s choices too.
pub(super) fn toolbar_ui(ui: &mut egui::Ui, shared: &mut Shared, compare: &ComparePanel) {
    ui.horizontal_wrapped(|ui| {
        let running = shared.running();
        if ui
            .button(if running { "Pause" } else { "Play" })
            .on_hover_text("Space")
            .clicked()
        {
            shared.act(Action::TogglePlay);
        }
        if ui.button("Step").on_hover_text("S: one step of dt").clicked() {
            shared.act(Action::Step);
        }
        if ui.button("Reset").on_hover_text("R").clicked() {
            shared.act(Action::Reset);
        }
        ui.separator();
        let mut chosen = None;
        egui::ComboBox::from_label("scenario")
            .selected_text(if shared.edited.scenario.name.is_empty() {
                "scenario"
            } else {
                &shared.edited.scenario.name
            })
            .show_ui(ui, |ui| {
                for (name, _) in PRESETS {
                    if ui.selectable_label(shared.edited.scenario.name == name, name).clicked() {
                        chosen = Some(name);
                    }
                }
                // The Compare menu (also the C window): only in the open list, so
                // the toolbar looks as before.
                ui.separator();
                ui.label("compare with (C)");
                compare.menu_ui(ui, shared);
            });
        if let Some(name) = chosen {
            shared.act(Action::LoadPreset(name));
        }
        ui.separator();
        ui.label("time scale");
        let mut scale = shared.settings.time_scale;
        let (low, high) = pendubot_core::scenario::lesson::TIME_SCALES;
        let slider = egui::Slider::new(&mut scale, low..=high).logarithmic(true).suffix("x");
        if ui.add_enabled(!shared.settings.as_fast_as_possible, slider).changed() {
            shared.act(Action::SetTimeScale(scale));
        }
        if ui
            .checkbox(&mut shared.settings.as_fast_as_possible, "as fast as possible")
            .changed()
        {
            shared.act(Action::TimeScaleChanged);
        }
        ui.separator();
        let mut everything = shared.settings.history == History::Everything;
        ui.label("history");
        if ui.selectable_label(!everything, "last 30 s").clicked() {
            everything = false;
            shared.settings.history = History::LastSeconds(30.0);
        }
        if ui.selectable_label(everything, "everything").clicked() {
            shared.settings.history = History::Everything;
        }
        ui.checkbox(&mut shared.settings.log_v, "log V");
        ui.separator();
        if ui.button(if shared.settings.dark { "Light" } else { "Dark" }).clicked() {
            shared.settings.dark = !shared.settings.dark;
        }
        ui.label("UI scale");
        ui.add(
            egui::DragValue::new(&mut shared.settings.ui_scale)
                .range(0.5..=3.0)
                .speed(0.01),
        );
        if ui.button("Maps (M)").clicked() {
            shared.act(Action::Toggle(Window::Maps));
        }
        if ui
            .button("Robustness (U)")
            .on_hover_text("the score under a robustness protocol (dfki-v1, dfki-v2, book)")
            .clicked()
        {
            shared.act(Action::Toggle(Window::Robustness));
        }
        if ui
            .button("Book (B)")
            .on_hover_text("the book's figures for this run")
            .clicked()
        {
            shared.act(Action::Toggle(Window::Book));
        }
        if ui
            .button("Plant (T)")
            .on_hover_text("the plant beside the controller's model, its sensors and motor")
            .clicked()
        {
            shared.act(Action::Toggle(Window::Plant));
        }
        if ui.button("Help (H)").clicked() {
            shared.settings.show_help = !shared.settings.show_help;
        }
    });
}
