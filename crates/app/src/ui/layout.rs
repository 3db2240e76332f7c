//! Where the panels go in the frame: the full frame (toolbar, controls, indicators, the
//! arm beside the phase plot over the traces), presentation mode (the arm large beside
//! one trace), and the arm view alone.

use egui::Vec2;

use super::look::bare;
use super::{LabApp, indicators, plots, presentation, toolbar};

impl LabApp {
    /// The arm view, the compared run's arm over it and the lesson's caption under it.
    pub(super) fn arm_ui(&mut self, ui: &mut egui::Ui) {
        self.arm
            .ui(ui, &mut self.shared, self.compare.pose(), self.lesson.as_ref());
    }

    pub(super) fn full_ui(&mut self, ui: &mut egui::Ui) {
        let width = ui.available_width();
        egui::Panel::top("toolbar")
            .frame(bare(egui::Frame::side_top_panel(ui.style())))
            .show(ui, |ui| toolbar::toolbar_ui(ui, &mut self.shared, &self.compare));
        self.run_actions();
        // Side panels take at most a quarter of the width each, so a small window
        // (or a small headless frame) still leaves room for the arm and the plots.
        let side = (0.25 * width).clamp(120.0, 300.0);
        if width >= 640.0 {
            egui::Panel::left("controls")
                .frame(bare(egui::Frame::side_top_panel(ui.style())))
                .resizable(true)
                .default_size(side.min(280.0))
                .max_size(0.4 * width)
                .show(ui, |ui| {
                    egui::ScrollArea::vertical().show(ui, |ui| self.controls.ui(ui, &mut self.shared));
                });
            // An edit is validated before the indicators show its problem, if any.
            self.run_actions();
            egui::Panel::right("indicators")
                .frame(bare(egui::Frame::side_top_panel(ui.style())))
                .resizable(true)
                .default_size(side.min(270.0))
                .max_size(0.4 * width)
                .show(ui, |ui| {
                    egui::ScrollArea::vertical().show(ui, |ui| {
                        indicators::indicators_ui(ui, &mut self.shared, &self.link, &self.compare)
                    });
                });
        }
        egui::CentralPanel::default()
            .frame(bare(egui::Frame::central_panel(ui.style())))
            .show(ui, |ui| {
                let total = ui.available_height();
                let top = (total * 0.5).max(60.0);
                let w = ui.available_width().max(1.0);
                ui.allocate_ui(Vec2::new(w, top), |ui| {
                    if w >= 160.0 {
                        ui.columns(2, |cols| {
                            self.arm_ui(&mut cols[0]);
                            plots::phase_plot_ui(&mut cols[1], &self.shared, &self.compare);
                        });
                    } else {
                        self.arm_ui(ui);
                    }
                });
                plots::traces_plot_ui(ui, &self.shared, &self.compare);
            });
    }

    /// The whole frame in presentation mode.
    pub(super) fn presentation_ui(&mut self, ui: &mut egui::Ui) {
        egui::Panel::top("presentation bar")
            .frame(bare(egui::Frame::side_top_panel(ui.style())))
            .show(ui, |ui| {
                presentation::bar_ui(ui, &mut self.shared, self.lesson.as_ref())
            });
        self.run_actions();
        egui::CentralPanel::default()
            .frame(bare(egui::Frame::central_panel(ui.style())))
            .show(ui, |ui| {
                let size = ui.available_size();
                // The arm square-ish and as large as the height allows; the trace gets
                // the rest of the width (at least 40 %).
                let arm_width = size.x.min(size.y * 1.1).min(0.6 * size.x);
                ui.horizontal_top(|ui| {
                    ui.allocate_ui(Vec2::new(arm_width, size.y), |ui| self.arm_ui(ui));
                    let rest = Vec2::new(ui.available_width(), size.y);
                    ui.allocate_ui(rest, |ui| presentation::trace_ui(ui, &self.shared, &self.compare));
                });
            });
    }
}
