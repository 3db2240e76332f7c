//! The keys: one table for the help window and the shortcuts that act on them.

use egui::{Key, Modifiers, RichText};

use super::{Action, KICK_AMPLITUDE, Settings, Shared, Window};
use pendubot_core::sim::Joint;

/// The keys the help window lists, in its order.
const KEYS: [(&str, &str); 17] = [
    ("Space", "play / pause"),
    ("R", "reset to the initial state"),
    ("S", "single step"),
    ("+ / -", "time scale up / down"),
    ("F", "fullscreen"),
    ("Ctrl+S", "screenshot of the window (PNG)"),
    ("M", "maps: which starts or gains swing up"),
    ("U", "robustness: the score under a protocol (dfki-v1, dfki-v2, book)"),
    ("B", "book: the book's figures 5.2-5.4 for this run"),
    (
        "C",
        "compare: a second controller beside this one (PFL, book K, real plant)",
    ),
    ("T", "plant: model error, friction, sensors, motor, re-engaging"),
    ("P", "presentation: the arm large beside one trace, for a projector"),
    ("Page Down / Page Up", "lesson: the next / the previous step (--lesson)"),
    ("K", "kick: a 0.2 N m pulse (0.05 s wide) on the elbow"),
    ("H or F1", "this help"),
    ("drag the arm", "pose the initial state (paused, or link 1)"),
    (
        "drag link 2, running",
        "kick it: size and sign follow the drag across it",
    ),
];

/// Acts on the keys pressed this frame: what the app does is asked of it, the settings
/// and the window's requests are set here.
pub(super) fn shortcuts_ui(ui: &mut egui::Ui, shared: &mut Shared) {
    // No shortcuts while typing into a field.
    if ui.ctx().egui_wants_keyboard_input() {
        return;
    }
    let (space, r, s, plus, minus, f, shot, help, esc, m, b, t, k, u, p, next, back, c) = ui.input_mut(|i| {
        (
            i.consume_key(Modifiers::NONE, Key::Space),
            i.consume_key(Modifiers::NONE, Key::R),
            i.consume_key(Modifiers::NONE, Key::S),
            i.consume_key(Modifiers::NONE, Key::Plus)
                || i.consume_key(Modifiers::NONE, Key::Equals)
                || i.consume_key(Modifiers::SHIFT, Key::Equals),
            i.consume_key(Modifiers::NONE, Key::Minus),
            i.consume_key(Modifiers::NONE, Key::F),
            // Every press counts: two in one frame are two screenshots.
            i.count_and_consume_key(Modifiers::COMMAND, Key::S),
            i.consume_key(Modifiers::NONE, Key::H) || i.consume_key(Modifiers::NONE, Key::F1),
            i.consume_key(Modifiers::NONE, Key::Escape),
            i.consume_key(Modifiers::NONE, Key::M),
            i.consume_key(Modifiers::NONE, Key::B),
            i.consume_key(Modifiers::NONE, Key::T),
            i.consume_key(Modifiers::NONE, Key::K),
            i.consume_key(Modifiers::NONE, Key::U),
            i.consume_key(Modifiers::NONE, Key::P),
            i.consume_key(Modifiers::NONE, Key::PageDown),
            i.consume_key(Modifiers::NONE, Key::PageUp),
            i.consume_key(Modifiers::NONE, Key::C),
        )
    });
    if t {
        shared.act(Action::Toggle(Window::Plant));
    }
    if p {
        shared.settings.presentation = !shared.settings.presentation;
    }
    if next {
        shared.act(Action::LessonStep { forward: true });
    }
    if back {
        shared.act(Action::LessonStep { forward: false });
    }
    if k {
        shared.act(Action::Kick {
            joint: Joint::Elbow,
            amplitude: KICK_AMPLITUDE,
        });
    }
    if m {
        shared.act(Action::Toggle(Window::Maps));
    }
    if u {
        shared.act(Action::Toggle(Window::Robustness));
    }
    if b {
        shared.act(Action::Toggle(Window::Book));
    }
    if space {
        shared.act(Action::TogglePlay);
    }
    if r {
        shared.act(Action::Reset);
    }
    if s {
        shared.act(Action::Step);
    }
    if plus {
        shared.act(Action::NextTimeScale { up: true });
    }
    if minus {
        shared.act(Action::NextTimeScale { up: false });
    }
    if f {
        shared.requests.toggle_fullscreen = true;
    }
    shared.requests.screenshots = shared
        .requests
        .screenshots
        .saturating_add(u32::try_from(shot).unwrap_or(u32::MAX));
    if help {
        shared.settings.show_help = !shared.settings.show_help;
    }
    if esc {
        shared.settings.show_help = false;
    }
    if c {
        shared.act(Action::Toggle(Window::Compare));
    }
}

/// The Keys window (H).
pub(super) fn help_ui(ui: &mut egui::Ui, settings: &mut Settings) {
    let mut open = settings.show_help;
    egui::Window::new("Keys")
        .open(&mut open)
        .collapsible(false)
        .resizable(false)
        .anchor(egui::Align2::CENTER_CENTER, [0.0, 0.0])
        .show(ui.ctx(), |ui| {
            egui::Grid::new("keys").num_columns(2).show(ui, |ui| {
                for (k, what) in KEYS {
                    ui.label(RichText::new(k).strong());
                    ui.label(what);
                    ui.end_row();
                }
            });
        });
    settings.show_help = open;
}

#[cfg(test)]
mod tests {
    use super::KEYS;
    use crate::ui::{KICK_AMPLITUDE, KICK_WIDTH};

    #[test]
    fn the_help_gives_the_kicks_size() {
        let k = KEYS.iter().find(|(k, _)| *k == "K").map(|(_, what)| *what);
        let expected = format!("kick: a {KICK_AMPLITUDE} N m pulse ({KICK_WIDTH} s wide) on the elbow");
        assert_eq!(k, Some(expected.as_str()));
    }
}
