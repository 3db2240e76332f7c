//! The arm view, drawn by our pipeline through a paint callback; drag a link to pose
//! the initial state, or link 2 of the running arm to kick it.

use egui::Vec2;

use super::lesson::{LessonPlayer, caption_ui};
use super::presentation::{high_contrast_arm, time_and_mode_ui};
use super::reference::Reference;
use super::{Action, KICK_AMPLITUDE, KICK_PER_LINK, Shared};
use pendubot_core::sim::Joint;
use pendubot_render::{ArmCallback, ArmLayout, ArmPalette, ArmScene, GhostArm};

/// What the user is dragging in the arm view.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Drag {
    /// Posing the initial state by link 1 or link 2.
    Link1,
    Link2,
    /// A kick on link 2 of the running arm: dragged from `from` to `to` (points in the
    /// view), which makes `amplitude` N m.
    Kick {
        from: glam::Vec2,
        to: glam::Vec2,
        amplitude: f64,
    },
}

/// The kick of a drag by `d` (metres, y up) on link 2 at absolute angle `a`
/// (q1 + q2): the drag across the link, in link lengths `l2`, times
/// [`KICK_PER_LINK`] K kicks; positive turns link 2 anticlockwise (q2 up).
pub(super) fn kick_of_drag(d: glam::DVec2, a: f64, l2: f64) -> f64 {
    let across = glam::DVec2::new(-a.sin(), a.cos());
    let links = d.dot(across) / l2;
    (KICK_PER_LINK * KICK_AMPLITUDE * links).clamp(-KICK_MAX, KICK_MAX)
}

/// The largest kick a drag gives, N m.
const KICK_MAX: f64 = 5.0 * KICK_AMPLITUDE;

/// Whether a drag from `p` grabs link 2 (from `elbow` to `tip`) rather than link 1
/// (from `shoulder` to `elbow`): the link whose segment lies nearer the pointer. (Not
/// the joint nearer it: on an upright arm the lower part of link 2 lies nearer the
/// elbow than the tip, and a drag meant to kick it would pose the start instead.)
pub(super) fn grabs_link2(p: glam::Vec2, shoulder: glam::Vec2, elbow: glam::Vec2, tip: glam::Vec2) -> bool {
    distance_to_segment(p, elbow, tip) <= distance_to_segment(p, shoulder, elbow)
}

fn distance_to_segment(p: glam::Vec2, a: glam::Vec2, b: glam::Vec2) -> f32 {
    let ab = b - a;
    let along = if ab.length_squared() > 0.0 {
        ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    p.distance(a + along * ab)
}

/// The arm view's own state: what is being dragged.
#[derive(Debug, Clone, Default)]
pub(super) struct ArmView {
    drag: Option<Drag>,
}

impl ArmView {
    /// The arm, with `compared` (the compared run's q1, q2) over it and the caption of
    /// `lesson`'s step under it.
    pub(super) fn ui(
        &mut self,
        ui: &mut egui::Ui,
        shared: &mut Shared,
        compared: Option<[f64; 2]>,
        lesson: Option<&LessonPlayer>,
    ) {
        let running = shared.running();
        let scenario = &mut shared.edited.scenario;
        let (data, settings) = (&shared.data, &shared.settings);
        // Asked of the app once the view is drawn, in order.
        let mut asked = Vec::new();
        let size = ui.available_size().max(Vec2::splat(32.0));
        let (rect, response) = ui.allocate_exact_size(size, egui::Sense::drag());
        let lengths = scenario
            .model()
            .map(|m| m.lengths)
            .unwrap_or(pendubot_core::model::Params::BOOK.default_lengths());
        let layout = ArmLayout::new(glam::Vec2::new(rect.width(), rect.height()), lengths);
        let (mut q1, mut q2, tau) = match data.latest {
            Some(s) => (s.state.q1, s.state.q2, s.tau),
            None => (scenario.initial.q1, scenario.initial.q2, 0.0),
        };
        if let Some(pos) = response.interact_pointer_pos() {
            let p = glam::Vec2::new(pos.x - rect.left(), pos.y - rect.top());
            let world = |p: glam::Vec2| {
                let d = (p - layout.shoulder) / layout.scale;
                glam::DVec2::new(f64::from(d.x), -f64::from(d.y))
            };
            if response.drag_started() {
                // Grab the link nearer the pointer, in the pose on screen.
                let (elbow, tip) = layout.joints(lengths, q1, q2);
                let link2 = grabs_link2(p, layout.shoulder, elbow, tip);
                self.drag = Some(if link2 && running {
                    // The arm runs on: a drag on link 2 kicks it.
                    Drag::Kick {
                        from: p,
                        to: p,
                        amplitude: 0.0,
                    }
                } else {
                    // Posing the initial state: from the pose on screen, paused.
                    scenario.initial.q1 = pendubot_core::model::wrap_angle(q1);
                    scenario.initial.q2 = pendubot_core::model::wrap_angle(q2);
                    asked.push(Action::Pause);
                    if link2 { Drag::Link2 } else { Drag::Link1 }
                });
            }
            match self.drag {
                Some(Drag::Link1) => {
                    let w = world(p);
                    scenario.initial.q1 = w.y.atan2(w.x);
                }
                Some(Drag::Link2) => {
                    let q1 = scenario.initial.q1;
                    let e = glam::DVec2::from(pendubot_core::model::joints(lengths, q1, 0.0).0);
                    let rel = world(p) - e;
                    scenario.initial.q2 = pendubot_core::model::wrap_angle(rel.y.atan2(rel.x) - q1);
                }
                Some(Drag::Kick { from, .. }) => {
                    let amplitude = kick_of_drag(world(p) - world(from), q1 + q2, lengths[1]);
                    self.drag = Some(Drag::Kick { from, to: p, amplitude });
                }
                None => {}
            }
            if matches!(self.drag, Some(Drag::Link1 | Drag::Link2)) {
                scenario.initial.dq1 = 0.0;
                scenario.initial.dq2 = 0.0;
            }
        }
        match self.drag {
            Some(Drag::Link1 | Drag::Link2) => {
                q1 = scenario.initial.q1;
                q2 = scenario.initial.q2;
                if response.drag_stopped() {
                    self.drag = None;
                    asked.push(Action::Edited);
                    asked.push(Action::Play);
                }
            }
            Some(Drag::Kick { amplitude, .. }) if response.drag_stopped() => {
                self.drag = None;
                if amplitude != 0.0 {
                    asked.push(Action::Kick {
                        joint: Joint::Elbow,
                        amplitude,
                    });
                }
            }
            Some(Drag::Kick { .. }) | None => {}
        }
        let visuals = ui.visuals();
        ui.painter().rect_filled(rect, 4.0, visuals.extreme_bg_color);
        let posing = matches!(self.drag, Some(Drag::Link1 | Drag::Link2));
        let trail: Vec<[f64; 2]> = if posing {
            Vec::new()
        } else {
            data.trail.iter().map(|p| [p[1], p[2]]).collect()
        };
        // The reference and the record at the run's time, while they last.
        let now = data.latest.map_or(0.0, |s| s.t);
        let ghosts: Vec<(&Reference, GhostArm)> = data
            .references
            .iter()
            .filter_map(|r| {
                let x = r.at(now)?;
                Some((
                    r,
                    GhostArm {
                        q: [x.q1, x.q2],
                        colour: r.kind.ghost_colour(),
                    },
                ))
            })
            .collect();
        let scene = ArmScene {
            lengths,
            q1,
            q2,
            tau,
            tau_full_scale: 5.0,
            trail,
            palette: if settings.presentation {
                high_contrast_arm()
            } else {
                ArmPalette::new(visuals.dark_mode)
            },
            show_ghost: true,
            // The compared run's arm, unless the first is being posed.
            compare: compared.filter(|_| !posing),
            ghosts: if posing {
                Vec::new()
            } else {
                ghosts.iter().map(|(_, g)| *g).collect()
            },
        };
        let shapes = scene.shapes(layout.size);
        ui.painter().add(egui_wgpu::Callback::new_paint_callback(
            rect,
            ArmCallback {
                shapes,
                size_points: layout.size,
            },
        ));
        // The ghosts' names, short, in their colours, at the view's top right.
        for (i, (reference, _)) in ghosts.iter().enumerate() {
            ui.painter().text(
                rect.right_top() + Vec2::new(-8.0, 6.0 + 16.0 * i as f32),
                egui::Align2::RIGHT_TOP,
                format!("ghost: {}", reference.kind.word()),
                egui::FontId::proportional(13.0),
                reference.kind.colour(),
            );
        }
        if settings.presentation {
            time_and_mode_ui(ui, rect, data, settings);
        } else {
            ui.painter().text(
                rect.left_top() + Vec2::new(8.0, 6.0),
                egui::Align2::LEFT_TOP,
                format!("tau = {tau:+.2} N m"),
                egui::FontId::proportional(13.0),
                visuals.text_color(),
            );
        }
        if let Some(player) = lesson {
            caption_ui(ui, rect, player);
        }
        // The kick being dragged: an arrow from the grab, and its size.
        if let Some(Drag::Kick { from, to, amplitude }) = self.drag {
            let (a, b) = (
                rect.left_top() + Vec2::new(from.x, from.y),
                rect.left_top() + Vec2::new(to.x, to.y),
            );
            let colour = egui::Color32::from_rgb(220, 120, 240);
            ui.painter().arrow(a, b - a, egui::Stroke::new(2.5, colour));
            ui.painter().text(
                b + Vec2::new(10.0, -10.0),
                egui::Align2::LEFT_BOTTOM,
                format!("kick {amplitude:+.2} N m"),
                egui::FontId::proportional(14.0),
                colour,
            );
        }
        for action in asked {
            shared.act(action);
        }
    }
}

#[cfg(test)]
mod tests {
    use glam::DVec2;

    use super::{KICK_MAX, grabs_link2, kick_of_drag};
    use crate::ui::{KICK_AMPLITUDE, KICK_PER_LINK};

    #[test]
    fn a_drag_grabs_the_link_whose_segment_is_nearer() {
        use glam::Vec2;
        // Balanced upright (view y down): shoulder, elbow 100 above, tip 60 above that.
        let (shoulder, elbow, tip) = (Vec2::new(0.0, 0.0), Vec2::new(0.0, -100.0), Vec2::new(0.0, -160.0));
        // On link 2 just above the elbow, nearer the elbow than the tip: link 2.
        assert!(grabs_link2(Vec2::new(4.0, -115.0), shoulder, elbow, tip));
        assert!(grabs_link2(Vec2::new(-6.0, -150.0), shoulder, elbow, tip));
        assert!(grabs_link2(Vec2::new(0.0, -200.0), shoulder, elbow, tip));
        // On link 1, anywhere along it: link 1.
        for y in [-10.0, -50.0, -90.0] {
            assert!(!grabs_link2(Vec2::new(5.0, y), shoulder, elbow, tip), "{y}");
        }
        // Folded: link 2 back down along link 1's right, a pointer right of it.
        let folded_tip = Vec2::new(30.0, -50.0);
        assert!(grabs_link2(Vec2::new(28.0, -60.0), shoulder, elbow, folded_tip));
        assert!(!grabs_link2(Vec2::new(-8.0, -40.0), shoulder, elbow, folded_tip));
    }

    #[test]
    fn a_kick_follows_the_drag_across_link_2() {
        let l2 = 0.2;
        // Link 2 pointing right (q1 + q2 = 0): a drag up by its length turns it
        // anticlockwise, down clockwise, along it not at all.
        let up = kick_of_drag(DVec2::new(0.0, l2), 0.0, l2);
        assert!((up - KICK_PER_LINK * KICK_AMPLITUDE).abs() < 1e-12, "{up}");
        assert!((kick_of_drag(DVec2::new(0.0, -0.5 * l2), 0.0, l2) + 0.5 * up).abs() < 1e-12);
        assert!(kick_of_drag(DVec2::new(0.3, 0.0), 0.0, l2).abs() < 1e-12);
        // Link 2 straight up (pi/2): across it is to the left.
        assert!((kick_of_drag(DVec2::new(-l2, 0.0), std::f64::consts::FRAC_PI_2, l2) - up).abs() < 1e-12);
        assert_eq!(kick_of_drag(DVec2::new(0.0, 100.0), 0.0, l2), KICK_MAX);
    }
}
