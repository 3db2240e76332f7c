//! The look of the UI: the theme (dark, light, presentation mode's high contrast) and
//! the zoom, applied to the context when the settings change; and the panels' frames.

use super::Settings;
use super::presentation::{PRESENTATION_ZOOM, high_contrast};

/// The look last applied to the context.
#[derive(Default)]
pub(super) struct Look {
    zoom: f32,
    /// (dark, presentation).
    theme: Option<(bool, bool)>,
    /// The dark theme's look before presentation mode, put back when it ends.
    saved_visuals: Option<egui::Visuals>,
}

impl Look {
    /// Applies `settings`' look to `ctx` where it changed.
    pub(super) fn apply(&mut self, ctx: &egui::Context, settings: &Settings) {
        let theme = (settings.dark, settings.presentation);
        if self.theme != Some(theme) {
            if settings.presentation {
                let saved = self
                    .saved_visuals
                    .get_or_insert_with(|| ctx.style_of(egui::Theme::Dark).visuals.clone());
                ctx.set_visuals_of(egui::Theme::Dark, high_contrast(saved.clone()));
            } else if let Some(saved) = self.saved_visuals.take() {
                // Back from presentation mode: the look it found.
                ctx.set_visuals_of(egui::Theme::Dark, saved);
            }
            ctx.set_theme(if settings.dark || settings.presentation {
                egui::Theme::Dark
            } else {
                egui::Theme::Light
            });
            self.theme = Some(theme);
        }
        let zoom = if settings.presentation {
            settings.ui_scale * PRESENTATION_ZOOM
        } else {
            settings.ui_scale
        };
        if self.zoom != zoom {
            ctx.set_zoom_factor(zoom);
            self.zoom = zoom;
        }
    }
}

/// A panel's frame without its fill: the frame routine clears the target to the same
/// colour (`panel_fill`), and a software rasterizer pays for every pixel painted twice
/// (the panels' fills alone covered the whole frame once more).
pub(super) fn bare(frame: egui::Frame) -> egui::Frame {
    frame.fill(egui::Color32::TRANSPARENT)
}

/// `draw` as a whole frame of the headless path's pictures (figures, scores, boards,
/// replays, fronts): a central panel, white for print unless the theme is dark.
pub(crate) fn print_frame_ui(ui: &mut egui::Ui, draw: impl FnOnce(&mut egui::Ui)) {
    let mut frame = egui::Frame::central_panel(ui.style());
    if !ui.visuals().dark_mode {
        frame = frame.fill(egui::Color32::WHITE);
    }
    egui::CentralPanel::default().frame(frame).show(ui, draw);
}
