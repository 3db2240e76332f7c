//! The picture of a replay: the angle errors against the horizon, and the whole run,
//! measured and replayed, drawn with egui_plot (the headless path renders it
//! offscreen as the other figures).

use egui::{Color32, RichText};
use egui_plot::{HLine, Legend, Line, LineStyle, Plot, PlotPoints};

use pendubot_core::record::ReplayReport;

/// What the picture shows, made from a replay's report.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayPicture {
    caption: String,
    /// RMS and worst error of q1 and q2 against the horizon.
    errors: [Vec<[f64; 2]>; 4],
    threshold: f64,
    /// Measured and replayed q1 and q2 against time.
    overlay: [Vec<[f64; 2]>; 4],
}

impl ReplayPicture {
    /// The picture of `report`, captioned `caption`, marking the angle error
    /// `threshold`.
    pub fn new(report: &ReplayReport, caption: String, threshold: f64) -> ReplayPicture {
        let h = &report.horizons;
        let series = |f: &dyn Fn(&pendubot_core::record::HorizonError) -> f64| -> Vec<[f64; 2]> {
            h.iter().map(|e| [e.horizon, f(e)]).collect()
        };
        let errors = [
            series(&|e| e.rms[0]),
            series(&|e| e.rms[2]),
            series(&|e| e.worst[0]),
            series(&|e| e.worst[2]),
        ];
        let o = &report.overlay;
        let overlay = [
            o.iter().map(|p| [p.t, p.measured.q1]).collect(),
            o.iter().map(|p| [p.t, p.simulated.q1]).collect(),
            o.iter().map(|p| [p.t, p.measured.q2]).collect(),
            o.iter().map(|p| [p.t, p.simulated.q2]).collect(),
        ];
        ReplayPicture {
            caption,
            errors,
            threshold,
            overlay,
        }
    }
}

const Q1: Color32 = Color32::from_rgb(0, 90, 180);
const Q2: Color32 = Color32::from_rgb(220, 100, 0);

fn plot(id: &str, width: f32, height: f32) -> Plot<'static> {
    Plot::new(id.to_string())
        .width(width)
        .height(height)
        .legend(Legend::default())
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
        .allow_boxed_zoom(false)
        .allow_double_click_reset(false)
        .show_x(false)
        .show_y(false)
}

/// The picture filling `ui`: the caption, the errors, the overlay.
pub(crate) fn replay_ui(ui: &mut egui::Ui, picture: &ReplayPicture) {
    let size = ui.available_size();
    ui.vertical(|ui| {
        let caption = ui.label(RichText::new(&picture.caption).size(15.0).strong());
        let gap = ui.spacing().item_spacing.y;
        let height = ((size.y - caption.rect.height()) / 2.0 - 3.0 * gap - 18.0).max(60.0);
        ui.label(RichText::new("angle error against the horizon (RMS solid, worst dashed), rad").strong());
        plot("replay errors", size.x, height)
            .x_axis_label("horizon, s")
            .include_y(0.0)
            .include_x(0.0)
            .show(ui, |plot| {
                plot.hline(
                    HLine::new("threshold", picture.threshold)
                        .color(Color32::GRAY)
                        .width(1.0),
                );
                let names = ["q1 RMS", "q2 RMS", "q1 worst", "q2 worst"];
                for (i, points) in picture.errors.iter().enumerate() {
                    let colour = if i % 2 == 0 { Q1 } else { Q2 };
                    let mut line = Line::new(names[i], PlotPoints::from(points.clone()))
                        .color(colour)
                        .width(1.5);
                    if i >= 2 {
                        line = line.style(LineStyle::dashed_loose());
                    }
                    plot.line(line);
                }
            });
        ui.label(
            RichText::new(
                "the whole run: measured (solid) and replayed from the measured state every horizon (dashed), rad",
            )
            .strong(),
        );
        plot("replay overlay", size.x, height)
            .x_axis_label("t, s")
            .show(ui, |plot| {
                let names = ["q1 measured", "q1 replayed", "q2 measured", "q2 replayed"];
                for (i, points) in picture.overlay.iter().enumerate() {
                    let colour = if i < 2 { Q1 } else { Q2 };
                    let mut line = Line::new(names[i], PlotPoints::from(points.clone()))
                        .color(colour)
                        .width(if i % 2 == 0 { 2.0 } else { 1.2 });
                    if i % 2 == 1 {
                        line = line.style(LineStyle::dashed_dense());
                    }
                    plot.line(line);
                }
            });
    });
}

/// The picture as a whole frame (the headless path): white for print unless dark.
pub fn replay_frame_ui(ui: &mut egui::Ui, picture: &ReplayPicture) {
    super::look::print_frame_ui(ui, |ui| replay_ui(ui, picture));
}
