//! A lesson in the app: Page Down / Page Up step through it; each step loads its
//! scenario, runs at once to its `from`, plays at its time scale and pauses at its
//! `to`; its caption shows over the arm view.

use egui::{Color32, FontId, Rect, Vec2};

use crate::worker::Snapshot;
use pendubot_core::scenario::Scenario;
use pendubot_core::scenario::lesson::{Lesson, LessonStep};

/// A lesson being given: which step is showing.
#[derive(Debug, Clone)]
pub struct LessonPlayer {
    pub(crate) lesson: Lesson,
    /// The step showing (from 0).
    pub index: usize,
    /// The worker's run generation the step started (its `Load` makes a new one), so
    /// a step that plays on from the previous one knows that run is still there.
    generation: Option<u64>,
}

impl LessonPlayer {
    /// `lesson` about to be given, from its first step.
    pub(super) fn new(lesson: Lesson) -> Self {
        Self {
            lesson,
            index: 0,
            generation: None,
        }
    }

    /// "step 3/8".
    pub(crate) fn position(&self) -> String {
        format!("step {}/{}", self.index + 1, self.lesson.steps.len())
    }

    /// The next step (`forward`) or the previous one; none past either end.
    pub(super) fn next_index(&self, forward: bool) -> Option<usize> {
        let last = self.lesson.steps.len().saturating_sub(1);
        let index = if forward {
            (self.index + 1).min(last)
        } else {
            self.index.saturating_sub(1)
        };
        (index != self.index).then_some(index)
    }

    /// Whether step `index` plays on from the run showing (`snapshot`, of `scenario`):
    /// the next step, of the same scenario, the run paused where this step starts
    /// (going forward from a step that reached its end).
    pub(super) fn continues(
        &self,
        index: usize,
        step: &LessonStep,
        scenario: &Scenario,
        snapshot: Option<&Snapshot>,
    ) -> bool {
        index > 0
            && index == self.index + 1
            && step.scenario == *scenario
            && self.generation.is_some()
            && snapshot.is_some_and(|s| {
                Some(s.generation) == self.generation
                    && s.stopped.is_none()
                    && (s.sample.t - step.from).abs() <= 0.5 * s.dt
            })
    }

    /// Step `index` is showing, started by the worker's run `generation`.
    pub(super) fn enter(&mut self, index: usize, generation: Option<u64>) {
        self.index = index;
        self.generation = generation;
    }
}

/// The caption of `player`'s step showing, over the bottom of the arm view `rect`: the
/// title and "step i/n" above it, large enough for the back of a room.
pub(super) fn caption_ui(ui: &egui::Ui, rect: Rect, player: &LessonPlayer) {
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
