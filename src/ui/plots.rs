//! The live plots: the phase portrait of link 2 and the traces on one time axis.

use egui_plot::{Legend, Line, Plot, PlotPoints, Points, VLine};

use super::data::ViewData;
use crate::model::Params;
use crate::sim::Trace;

/// How much history the traces show.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum History {
    LastSeconds(f64),
    Everything,
}

/// The homoclinic orbit (5.20): `dq2 = +-sqrt(2 theta5 g (1 - cos q2) / theta2)`,
/// on which link 2 swings towards the top when link 1 is up and at rest.
pub fn homoclinic(params: &Params, n: usize) -> [Vec<[f64; 2]>; 2] {
    let [_, t2, _, _, t5] = params.theta;
    let k = 2.0 * t5 * params.g / t2;
    let pts = |sign: f64| {
        (0..=n)
            .map(|i| {
                let q2 = -std::f64::consts::PI + 2.0 * std::f64::consts::PI * i as f64 / n as f64;
                [q2, sign * (k * (1.0 - q2.cos())).max(0.0).sqrt()]
            })
            .collect()
    };
    [pts(1.0), pts(-1.0)]
}

pub fn phase_ui(ui: &mut egui::Ui, data: &ViewData, params: &Params, history: History) {
    let now = data.latest.map(|s| s.t).unwrap_or(0.0);
    let from = match history {
        History::LastSeconds(s) => now - s,
        History::Everything => f64::NEG_INFINITY,
    };
    Plot::new("phase")
        .legend(Legend::default().position(egui_plot::Corner::RightTop))
        .x_axis_label("q2 wrapped (rad)")
        .y_axis_label("dq2 (rad/s)")
        .include_x(-std::f64::consts::PI)
        .include_x(std::f64::consts::PI)
        .show(ui, |plot| {
            let [up, down] = homoclinic(params, 256);
            let orbit = egui::Color32::from_rgb(150, 150, 160);
            plot.line(
                Line::new("homoclinic orbit (5.20)", PlotPoints::from(up))
                    .color(orbit)
                    .width(1.0),
            );
            plot.line(
                Line::new("homoclinic orbit (5.20)", PlotPoints::from(down))
                    .color(orbit)
                    .width(1.0),
            );
            // The path, split where the wrapped angle jumps across +-pi.
            let mut segment: Vec<[f64; 2]> = Vec::new();
            let colour = egui::Color32::from_rgb(250, 180, 65);
            let flush = |seg: &mut Vec<[f64; 2]>, plot: &mut egui_plot::PlotUi| {
                if seg.len() > 1 {
                    plot.line(
                        Line::new("link 2", PlotPoints::from(std::mem::take(seg)))
                            .color(colour)
                            .width(1.2),
                    );
                }
                seg.clear();
            };
            // Thin the path to points at least ~1/400 of the view apart: the eye
            // sees no difference and the rasterizer draws far fewer segments.
            let (dx, dy) = (2.0 * std::f64::consts::PI / 400.0, 30.0 / 400.0);
            for p in data.phase.iter().filter(|p| p[0] >= from) {
                if let Some(last) = segment.last() {
                    if (p[1] - last[0]).abs() > std::f64::consts::PI {
                        flush(&mut segment, plot);
                    } else if (p[1] - last[0]).abs() < dx && (p[2] - last[1]).abs() < dy {
                        continue;
                    }
                }
                segment.push([p[1], p[2]]);
            }
            flush(&mut segment, plot);
            if let Some(s) = data.latest {
                let q2 = crate::model::wrap_angle(s.state.q2);
                plot.points(
                    Points::new("now", vec![[q2, s.state.dq2]])
                        .radius(4.0)
                        .color(egui::Color32::from_rgb(240, 80, 70)),
                );
            }
        });
}

fn series(trace: &Trace, from: f64, to: f64, columns: usize, map: impl Fn(f64) -> f64) -> Vec<[f64; 2]> {
    trace
        .decimate(from, to, columns)
        .points
        .into_iter()
        .map(|[t, v]| [t, map(v)])
        .collect()
}

/// The traces: E - E_top, V (optionally log10), tau, and q1, q2 against time, their
/// time axes linked, each with the moments of switching marked.
pub fn traces_ui(ui: &mut egui::Ui, data: &ViewData, history: History, log_v: bool) {
    let now = data.latest.map(|s| s.t).unwrap_or(0.0);
    let from = match history {
        History::LastSeconds(s) => (now - s).max(0.0),
        History::Everything => 0.0,
    };
    let to = now.max(from + 1e-3);
    let columns = (ui.available_width() * ui.ctx().pixels_per_point()).max(16.0) as usize;
    let height = ((ui.available_height() - 12.0) / 4.0).max(40.0);
    let switches = &data.traces.switches;
    let rows: [(&str, &str, &Trace, bool); 4] = [
        ("energy", "E - E_top (J)", &data.traces.energy_error, false),
        (
            "lyapunov",
            if log_v { "log10 V" } else { "V" },
            &data.traces.lyapunov,
            log_v,
        ),
        ("torque", "tau (N m)", &data.traces.tau, false),
        ("angles", "q1, q2 (rad)", &data.traces.q1, false),
    ];
    for (id, label, trace, log) in rows {
        Plot::new(id)
            .height(height)
            .link_axis("time", [true, false])
            .link_cursor("time", [true, false])
            .y_axis_label(label)
            .y_axis_min_width(48.0)
            .y_axis_formatter(|mark, _| compact(mark.value))
            .legend(Legend::default().position(egui_plot::Corner::LeftTop))
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .show(ui, |plot| {
                plot.set_plot_bounds_x(from..=to);
                plot.set_auto_bounds([false, true]);
                let map = |v: f64| if log { v.max(1e-300).log10() } else { v };
                let name = if id == "angles" { "q1" } else { label };
                plot.line(Line::new(name, PlotPoints::from(series(trace, from, to, columns, map))).width(1.2));
                if id == "angles" {
                    plot.line(
                        Line::new(
                            "q2",
                            PlotPoints::from(series(&data.traces.q2, from, to, columns, |v| v)),
                        )
                        .width(1.2),
                    );
                }
                for &t in switches {
                    plot.vline(
                        VLine::new("switched", t)
                            .color(egui::Color32::from_rgb(90, 200, 120))
                            .width(1.5),
                    );
                }
            });
    }
}

/// Axis numbers short enough to read: scientific notation for the very small and large.
pub fn compact(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 {
        "0".to_string()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}
