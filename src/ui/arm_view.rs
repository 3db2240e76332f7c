//! The arm view, drawn by our pipeline through a paint callback; drag a link to pose
//! the initial state.

use egui::Vec2;

use super::{Action, LabApp};
use crate::render::{ArmCallback, ArmLayout, ArmPalette, ArmScene};

/// Which joint the user is dragging in the arm view.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Drag {
    Link1,
    Link2,
}

impl LabApp {
    pub(super) fn arm_ui(&mut self, ui: &mut egui::Ui) {
        let size = ui.available_size().max(Vec2::splat(32.0));
        let (rect, response) = ui.allocate_exact_size(size, egui::Sense::drag());
        let lengths = self
            .scenario
            .model()
            .map(|m| m.lengths)
            .unwrap_or(crate::model::Params::BOOK.default_lengths());
        let layout = ArmLayout::new(glam::Vec2::new(rect.width(), rect.height()), lengths);
        let (mut q1, mut q2, tau) = match self.data.latest {
            Some(s) => (s.state.q1, s.state.q2, s.tau),
            None => (self.scenario.initial.q1, self.scenario.initial.q2, 0.0),
        };
        // Dragging poses the initial state: near the elbow moves link 1, else link 2.
        if let Some(pos) = response.interact_pointer_pos() {
            let p = glam::Vec2::new(pos.x - rect.left(), pos.y - rect.top());
            if response.drag_started() {
                // Start from the pose on screen: grab the link nearer the pointer.
                self.scenario.initial.q1 = crate::model::wrap_angle(q1);
                self.scenario.initial.q2 = crate::model::wrap_angle(q2);
                let (elbow, tip) = layout.joints(lengths, q1, q2);
                self.drag = Some(if p.distance(elbow) < p.distance(tip) {
                    Drag::Link1
                } else {
                    Drag::Link2
                });
                self.act(Action::Pause);
            }
            let d = (p - layout.shoulder) / layout.scale;
            let world = glam::DVec2::new(f64::from(d.x), -f64::from(d.y));
            match self.drag {
                Some(Drag::Link1) => self.scenario.initial.q1 = world.y.atan2(world.x),
                Some(Drag::Link2) => {
                    let q1 = self.scenario.initial.q1;
                    let e = glam::DVec2::from(crate::model::joints(lengths, q1, 0.0).0);
                    let rel = world - e;
                    self.scenario.initial.q2 = crate::model::wrap_angle(rel.y.atan2(rel.x) - q1);
                }
                None => {}
            }
            self.scenario.initial.dq1 = 0.0;
            self.scenario.initial.dq2 = 0.0;
        }
        if self.drag.is_some() {
            q1 = self.scenario.initial.q1;
            q2 = self.scenario.initial.q2;
            if response.drag_stopped() {
                self.drag = None;
                self.act(Action::Edited);
                self.act(Action::Play);
            }
        }
        let visuals = ui.visuals();
        ui.painter().rect_filled(rect, 4.0, visuals.extreme_bg_color);
        let trail: Vec<[f64; 2]> = if self.drag.is_some() {
            Vec::new()
        } else {
            self.data.trail.iter().map(|p| [p[1], p[2]]).collect()
        };
        let scene = ArmScene {
            lengths,
            q1,
            q2,
            tau,
            tau_full_scale: 5.0,
            trail,
            palette: ArmPalette::new(visuals.dark_mode),
            show_ghost: true,
        };
        let shapes = scene.shapes(layout.size);
        ui.painter().add(egui_wgpu::Callback::new_paint_callback(
            rect,
            ArmCallback {
                shapes,
                size_points: layout.size,
            },
        ));
        ui.painter().text(
            rect.left_top() + Vec2::new(8.0, 6.0),
            egui::Align2::LEFT_TOP,
            format!("tau = {tau:+.2} N m"),
            egui::FontId::proportional(13.0),
            visuals.text_color(),
        );
    }
}
