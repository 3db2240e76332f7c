//! Presentation mode (P): for a projector. The arm view large beside one chosen trace,
//! simulated time and mode written in the arm view, white on black, everything
//! zoomed so that the back row reads it at 1920x1080.

use egui::{Color32, FontId, Vec2};
use egui_plot::{Line, Plot, PlotPoints, VLine};

use super::compare::ComparePanel;
use super::data::ViewData;
use super::lesson::LessonPlayer;
use super::plots::{self, compact, series};
use super::{Action, Settings, Shared};
use pendubot_core::control::Mode;
use pendubot_core::sim::{Trace, TraceSet};
use pendubot_render::ArmPalette;

/// How much larger everything is drawn in presentation mode (on top of the UI scale).
pub(crate) const PRESENTATION_ZOOM: f32 = 1.6;

/// The trace shown beside the arm in presentation mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Presented {
    #[default]
    Energy,
    Lyapunov,
    Torque,
    Angles,
    Phase,
}

impl Presented {
    pub(crate) const ALL: [Presented; 5] = [
        Presented::Energy,
        Presented::Lyapunov,
        Presented::Torque,
        Presented::Angles,
        Presented::Phase,
    ];

    /// The selector's label.
    pub(crate) fn label(self) -> &'static str {
        match self {
            Presented::Energy => "E - E_top",
            Presented::Lyapunov => "V",
            Presented::Torque => "tau",
            Presented::Angles => "q1, q2",
            Presented::Phase => "phase of link 2",
        }
    }
}

/// Bright lines on black.
const LINE: [Color32; 2] = [Color32::from_rgb(255, 214, 60), Color32::from_rgb(90, 200, 255)];
const SWITCH: Color32 = Color32::from_rgb(90, 230, 120);
const LOST: Color32 = Color32::from_rgb(255, 150, 50);

/// White on black, with thicker strokes: the look of presentation mode, made from the
/// dark look `v`.
pub(super) fn high_contrast(mut v: egui::Visuals) -> egui::Visuals {
    v.panel_fill = Color32::BLACK;
    v.extreme_bg_color = Color32::BLACK;
    v.window_fill = Color32::from_gray(12);
    v.faint_bg_color = Color32::from_gray(24);
    v.override_text_color = Some(Color32::WHITE);
    v.widgets.noninteractive.fg_stroke = egui::Stroke::new(1.5, Color32::WHITE);
    v.widgets.noninteractive.bg_stroke = egui::Stroke::new(1.0, Color32::from_gray(140));
    v
}

/// The arm's colours in presentation mode: saturated links and a bright trail.
pub(super) fn high_contrast_arm() -> ArmPalette {
    ArmPalette {
        link1: [0.30, 0.75, 1.0, 1.0],
        link2: [1.0, 0.78, 0.15, 1.0],
        joint: [1.0, 1.0, 1.0, 1.0],
        trail: [1.0, 0.78, 0.15, 0.9],
        ghost: [1.0, 1.0, 1.0, 0.22],
        ..ArmPalette::new(true)
    }
}

/// The bar over presentation mode: play, the trace, `lesson`'s steps, leave.
pub(super) fn bar_ui(ui: &mut egui::Ui, shared: &mut Shared, lesson: Option<&LessonPlayer>) {
    ui.horizontal_wrapped(|ui| {
        if ui.button(if shared.running() { "Pause" } else { "Play" }).clicked() {
            shared.act(Action::TogglePlay);
        }
        ui.separator();
        ui.label("trace");
        for which in Presented::ALL {
            if ui
                .selectable_label(shared.settings.presented == which, which.label())
                .clicked()
            {
                shared.settings.presented = which;
            }
        }
        ui.separator();
        if let Some(position) = lesson.map(|p| p.position()) {
            if ui.button("<").on_hover_text("Page Up: the previous step").clicked() {
                shared.act(Action::LessonStep { forward: false });
            }
            ui.label(position);
            if ui.button(">").on_hover_text("Page Down: the next step").clicked() {
                shared.act(Action::LessonStep { forward: true });
            }
            ui.separator();
        }
        if ui.button("Leave (P)").clicked() {
            shared.settings.presentation = false;
        }
    });
}

/// The chosen trace, filling `ui`, `compare`'s run over it; thick bright lines, the
/// switches marked.
pub(super) fn trace_ui(ui: &mut egui::Ui, shared: &Shared, compare: &ComparePanel) {
    let which = shared.settings.presented;
    let history = shared.settings.history;
    if which == Presented::Phase {
        plots::phase_plot_ui(ui, shared, compare);
        return;
    }
    let data = &shared.data;
    let (from, to) = plots::time_window(data, history);
    let ppp = f64::from(ui.ctx().pixels_per_point());
    let size_px = [
        f64::from(ui.available_width()) * ppp,
        f64::from(ui.available_height()) * ppp,
    ];
    let log_v = shared.settings.log_v;
    let t = &data.traces;
    let label = match which {
        Presented::Energy => "E - E_top (J)",
        Presented::Lyapunov if log_v => "log10 V",
        Presented::Lyapunov => "V",
        Presented::Torque => "tau (N m)",
        Presented::Angles | Presented::Phase => "q1, q2 (rad)",
    };
    let lines = presented_lines(which, t);
    // A compared run's lines over them, each named after its run.
    let overlay = compare.overlay();
    let compared = overlay
        .as_ref()
        .map(|o| (o.names, presented_lines(which, &o.data.traces)));
    let log = which == Presented::Lyapunov && log_v;
    // Zero always in view for E - E_top and tau: a constant energy reads as a
    // flat line, not as its rounding magnified.
    let mut plot = Plot::new("presented");
    if matches!(which, Presented::Energy | Presented::Torque) {
        plot = plot.include_y(0.0);
    }
    plot.height(ui.available_height())
        .x_axis_label("t (s)")
        .y_axis_label(label)
        .y_axis_formatter(|mark, _| compact(mark.value))
        .legend(egui_plot::Legend::default().position(egui_plot::Corner::LeftTop))
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
        .show(ui, |plot| {
            plot.set_plot_bounds_x(from..=to);
            plot.set_auto_bounds([false, true]);
            let map = |v: f64| if log { v.max(1e-300).log10() } else { v };
            for ((name, trace), colour) in lines.into_iter().zip(LINE) {
                let points = series(trace, from, to, size_px, map);
                let name = match &compared {
                    Some((names, _)) => format!("{} {name}", names[0]),
                    None => name.to_string(),
                };
                plot.line(Line::new(name, PlotPoints::from(points)).color(colour).width(3.0));
            }
            if let Some((names, other)) = &compared {
                for ((name, trace), colour) in other.iter().zip(plots::compare_colours()) {
                    let points = series(trace, from, to, size_px, map);
                    let name = format!("{} {name}", names[1]);
                    plot.line(Line::new(name, PlotPoints::from(points)).color(colour).width(3.0));
                }
            }
            for &t in &t.switches {
                plot.vline(VLine::new("switched", t).color(SWITCH).width(3.0));
            }
            for &t in &data.lost {
                plot.vline(VLine::new("lost", t).color(LOST).width(3.0));
            }
        });
}

/// Simulated time and mode, large, at the top left of the arm view `rect`.
pub(super) fn time_and_mode_ui(ui: &egui::Ui, rect: egui::Rect, data: &ViewData, settings: &Settings) {
    let Some(s) = data.latest else { return };
    let size = (rect.width() / 16.0).clamp(16.0, 40.0);
    let (mode, colour) = match s.mode {
        Mode::Swing => ("SWING-UP", Color32::WHITE),
        Mode::Balance => ("BALANCE", SWITCH),
    };
    let painter = ui.painter_at(rect);
    let at = rect.left_top() + Vec2::splat(0.4 * size);
    painter.text(
        at,
        egui::Align2::LEFT_TOP,
        format!("t = {:.1} s", s.t),
        FontId::monospace(size),
        Color32::WHITE,
    );
    painter.text(
        at + Vec2::new(0.0, 1.2 * size),
        egui::Align2::LEFT_TOP,
        mode,
        FontId::proportional(size),
        colour,
    );
    let scale = if settings.as_fast_as_possible {
        "as fast as possible".to_string()
    } else {
        format!("{}x", compact(settings.time_scale))
    };
    for (i, text) in [
        format!("tau = {:+.2} N m", if s.tau.abs() < 0.005 { 0.0 } else { s.tau }),
        scale,
    ]
    .into_iter()
    .enumerate()
    {
        painter.text(
            rect.right_top() + Vec2::new(-0.4 * size, (0.4 + 0.9 * i as f32) * size),
            egui::Align2::RIGHT_TOP,
            text,
            FontId::monospace(0.7 * size),
            Color32::WHITE,
        );
    }
}

/// The selector's labels, for docs/classroom.md and tests.
pub fn presented_labels() -> Vec<&'static str> {
    Presented::ALL.iter().map(|p| p.label()).collect()
}

/// The traces presentation mode draws for `which`, with their names.
fn presented_lines(which: Presented, t: &TraceSet) -> Vec<(&'static str, &Trace)> {
    match which {
        Presented::Energy => vec![("E - E_top", &t.energy_error)],
        Presented::Lyapunov => vec![("V", &t.lyapunov)],
        Presented::Torque => vec![("tau", &t.tau)],
        Presented::Angles | Presented::Phase => vec![("q1", &t.q1), ("q2", &t.q2)],
    }
}
