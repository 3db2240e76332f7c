//! A lesson in the app: Page Down / Page Up step through it; each step loads its
//! scenario, runs at once to its `from`, plays at its time scale and pauses at its
//! `to`; its caption shows over the arm view.

use egui::{Color32, FontId, Rect, Vec2};

use super::LabApp;
use crate::worker::{Command, TimeScale};
use pendubot_core::scenario::lesson::Lesson;

/// A lesson being given: which step is showing.
#[derive(Debug, Clone)]
pub struct LessonPlayer {
    pub lesson: Lesson,
    /// The step showing (from 0).
    pub index: usize,
    /// The worker's run generation the step started (its `Load` makes a new one), so
    /// a step that plays on from the previous one knows that run is still there.
    generation: Option<u64>,
}

impl LessonPlayer {
    /// "step 3/8".
    pub fn position(&self) -> String {
        format!("step {}/{}", self.index + 1, self.lesson.steps.len())
    }
}

impl LabApp {
    /// Gives `lesson`, from its first step.
    pub fn start_lesson(&mut self, lesson: Lesson) {
        self.lesson = Some(LessonPlayer {
            lesson,
            index: 0,
            generation: None,
        });
        self.enter_lesson_step(0);
    }

    /// The lesson being given, if any.
    pub fn lesson(&self) -> Option<&LessonPlayer> {
        self.lesson.as_ref()
    }

    /// The next (Page Down) or previous (Page Up) step; nothing past either end.
    pub(super) fn lesson_step(&mut self, forward: bool) {
        let Some(player) = &self.lesson else { return };
        let last = player.lesson.steps.len().saturating_sub(1);
        let index = if forward {
            (player.index + 1).min(last)
        } else {
            player.index.saturating_sub(1)
        };
        if index != player.index {
            self.enter_lesson_step(index);
        }
    }

    fn enter_lesson_step(&mut self, index: usize) {
        let Some(player) = &self.lesson else { return };
        let Some(step) = player.lesson.steps.get(index).cloned() else {
            return;
        };
        // Plays on when the step continues the run showing: the same scenario, paused
        // where this step starts (going forward from a step that reached its end).
        let snapshot = self.data.snapshot.as_ref();
        let continues = index > 0
            && index == player.index + 1
            && step.scenario == self.scenario
            && player.generation.is_some()
            && snapshot.is_some_and(|s| {
                Some(s.generation) == player.generation
                    && s.stopped.is_none()
                    && (s.sample.t - step.from).abs() <= 0.5 * s.dt
            });
        let generation = snapshot.map_or(0, |s| s.generation);
        let generation = if continues {
            Some(generation)
        } else {
            self.send(Command::Pause);
            // Checked when the lesson was loaded; say so should it fail now.
            if let Err(e) = self.apply_scenario(step.scenario.clone()) {
                self.status = format!("Could not load step {}: {e}", index + 1);
                return;
            }
            // Run to `from` at once (the traces keep all of it).
            let steps = (step.from / step.scenario.sim.dt).round();
            if steps >= 1.0 {
                self.send(Command::Step(steps as u64));
            }
            // The `Load` makes the worker's next generation (a comparison restarting
            // too makes one more: the next step then loads again, which is safe).
            Some(generation + 1)
        };
        self.send(Command::PauseAt(step.to));
        if let Some(scale) = step.time_scale {
            self.settings.time_scale = scale;
            self.settings.as_fast_as_possible = false;
            self.send(Command::SetTimeScale(TimeScale::Factor(scale)));
        }
        self.send(Command::Play);
        if let Some(player) = &mut self.lesson {
            player.index = index;
            player.generation = generation;
            self.status = format!("Lesson {}: {}.", player.lesson.title, player.position());
        }
    }

    /// The caption of the step showing, over the bottom of the arm view `rect`: the
    /// title and "step i/n" above it, large enough for the back of a room.
    pub(super) fn caption_ui(&self, ui: &egui::Ui, rect: Rect) {
        let Some(player) = &self.lesson else { return };
        let Some(step) = player.lesson.steps.get(player.index) else {
            return;
        };
        let size = (rect.width() / 32.0).clamp(13.0, 30.0);
        let margin = 0.5 * size;
        let wrap = (rect.width() - 4.0 * margin).max(40.0);
        let painter = ui.painter_at(rect);
        let head = painter.layout(
            format!("{} · {}  ·  PgDn / PgUp", player.position(), player.lesson.title),
            FontId::proportional(0.75 * size),
            Color32::from_rgb(255, 214, 90),
            wrap,
        );
        let body = painter.layout(step.caption.clone(), FontId::proportional(size), Color32::WHITE, wrap);
        let height = head.size().y + 0.3 * size + body.size().y + 2.0 * margin;
        let frame = Rect::from_min_max(
            egui::pos2(rect.left() + margin, rect.bottom() - margin - height),
            egui::pos2(rect.right() - margin, rect.bottom() - margin),
        );
        painter.rect_filled(frame, 6.0, Color32::from_black_alpha(215));
        let text_at = frame.left_top() + Vec2::splat(margin);
        let head_height = head.size().y;
        painter.galley(text_at, head, Color32::WHITE);
        painter.galley(text_at + Vec2::new(0.0, head_height + 0.3 * size), body, Color32::WHITE);
    }
}
