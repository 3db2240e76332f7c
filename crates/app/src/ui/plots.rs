//! The live plots: the phase portrait of link 2 and the traces on one time axis.

use egui_plot::{Legend, Line, Plot, PlotPoints, Points, VLine};

use super::Shared;
use super::compare::ComparePanel;
use super::data::ViewData;
use pendubot_core::model::{Params, State};
use pendubot_core::sim::Trace;

/// A compared run drawn over the main one (`--compare`), and the legend's names of
/// the two (the main run's first).
pub struct Overlay<'a> {
    pub data: &'a ViewData,
    pub names: [&'a str; 2],
}

/// The compared run's colours: its first line (and the arm), its second (q2).
pub(super) fn compare_colours() -> [egui::Color32; 2] {
    let [r, g, b] = pendubot_render::arm::COMPARE_RGB;
    [
        egui::Color32::from_rgb(r, g, b),
        egui::Color32::from_rgb(r / 2 + 110, g / 2 + 110, b / 2 + 120),
    ]
}

/// How much history the traces show.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum History {
    LastSeconds(f64),
    Everything,
}

/// The homoclinic orbit (5.20): `dq2 = +-sqrt(2 theta5 g (1 - cos q2) / theta2)`,
/// on which link 2 swings towards the top when link 1 is up and at rest.
pub(crate) fn homoclinic(params: &Params, n: usize) -> [Vec<[f64; 2]>; 2] {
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

pub(crate) fn phase_ui(
    ui: &mut egui::Ui,
    data: &ViewData,
    params: &Params,
    history: History,
    overlay: Option<&Overlay>,
) {
    let now = data.latest.map(|s| s.t).unwrap_or(0.0);
    let from = match history {
        History::LastSeconds(s) => now - s,
        History::Everything => f64::NEG_INFINITY,
    };
    let ppp = f64::from(ui.ctx().pixels_per_point());
    let size_px = [
        f64::from(ui.available_width()) * ppp,
        f64::from(ui.available_height()) * ppp,
    ];
    let path: Vec<[f64; 2]> = data
        .phase
        .iter()
        .filter(|p| p[0] >= from)
        .map(|p| [p[1], p[2]])
        .collect();
    let units = units_per_pixel(&path, None, size_px);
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
            let colour = egui::Color32::from_rgb(250, 180, 65);
            // What the controller read, faintly under the true path.
            let measured: Vec<[f64; 2]> = data
                .measured_phase
                .iter()
                .filter(|p| p[0] >= from)
                .map(|p| [p[1], p[2]])
                .collect();
            wrapped_path_ui(plot, "link 2 measured", &measured, units, faint(colour));
            wrapped_path_ui(plot, overlay.map_or("link 2", |o| o.names[0]), &path, units, colour);
            // The reference and the record: their whole paths, and where they are now.
            for reference in data.references.iter() {
                let colour = reference.kind.colour();
                wrapped_path_ui(plot, &reference.name, reference.phase_path(), units, faint(colour));
                if let Some(x) = reference.at(now) {
                    let q2 = pendubot_core::model::wrap_angle(x.q2);
                    plot.points(Points::new("", vec![[q2, x.dq2]]).radius(3.5).color(colour));
                }
            }
            if let Some(o) = overlay {
                let path: Vec<[f64; 2]> = o
                    .data
                    .phase
                    .iter()
                    .filter(|p| p[0] >= from)
                    .map(|p| [p[1], p[2]])
                    .collect();
                wrapped_path_ui(plot, o.names[1], &path, units, compare_colours()[0]);
                if let Some(s) = o.data.latest {
                    let q2 = pendubot_core::model::wrap_angle(s.state.q2);
                    plot.points(
                        Points::new("", vec![[q2, s.state.dq2]])
                            .radius(4.0)
                            .color(compare_colours()[0]),
                    );
                }
            }
            if let Some(s) = data.latest {
                let q2 = pendubot_core::model::wrap_angle(s.state.q2);
                plot.points(
                    Points::new("now", vec![[q2, s.state.dq2]])
                        .radius(4.0)
                        .color(egui::Color32::from_rgb(240, 80, 70)),
                );
            }
        });
}

/// The phase plot of the run, `compare`'s run over it.
pub(super) fn phase_plot_ui(ui: &mut egui::Ui, shared: &Shared, compare: &ComparePanel) {
    let overlay = compare.overlay();
    phase_ui(
        ui,
        &shared.data,
        &shared.edited.params(),
        shared.settings.history,
        overlay.as_ref(),
    );
}

/// The traces of the run, `compare`'s run's over them.
pub(super) fn traces_plot_ui(ui: &mut egui::Ui, shared: &Shared, compare: &ComparePanel) {
    let overlay = compare.overlay();
    traces_ui(
        ui,
        &shared.data,
        shared.settings.history,
        shared.settings.log_v,
        overlay.as_ref(),
    );
}

/// A phase path of wrapped angles, split where the angle jumps across +-pi.
fn wrapped_path_ui(
    plot: &mut egui_plot::PlotUi,
    name: &str,
    path: &[[f64; 2]],
    units: [f64; 2],
    colour: egui::Color32,
) {
    let mut segment: Vec<[f64; 2]> = Vec::new();
    let flush = |seg: &mut Vec<[f64; 2]>, plot: &mut egui_plot::PlotUi| {
        if seg.len() > 1 {
            plot.line(
                Line::new(
                    name.to_string(),
                    PlotPoints::from(simplify(seg, units, SIMPLIFY_TOLERANCE)),
                )
                .color(colour)
                .width(1.2),
            );
        }
        seg.clear();
    };
    for p in path {
        if segment
            .last()
            .is_some_and(|last| (p[0] - last[0]).abs() > std::f64::consts::PI)
        {
            flush(&mut segment, plot);
        }
        segment.push(*p);
    }
    flush(&mut segment, plot);
}

/// A colour drawn faintly: the measured signals under the true ones.
fn faint(colour: egui::Color32) -> egui::Color32 {
    colour.gamma_multiply(0.4)
}

/// The colour egui_plot gives the `i`-th line it colours itself (its golden-ratio
/// hues), so that a measured line can take its true line's colour, faintly.
fn auto_colour(i: usize) -> egui::Color32 {
    let h = i as f32 * (std::f32::consts::GOLDEN_RATIO - 1.0);
    egui::ecolor::Hsva::new(h, 0.85, 0.5, 1.0).into()
}

/// The colours of the disturbance torques (shoulder, elbow) and of the pulses' marks
/// (the elbow's: the app's kicks).
const DISTURBANCE: [egui::Color32; 2] = [
    egui::Color32::from_rgb(110, 200, 250),
    egui::Color32::from_rgb(215, 120, 245),
];
const PULSE_MARK: egui::Color32 = egui::Color32::from_rgb(215, 120, 245);

/// Drops the points of a polyline that lie within `tolerance` pixels of the line
/// through the points kept around them (Ramer, Douglas and Peucker), given the data
/// units per pixel on each axis. The line looks the same; a smooth stretch needs a
/// handful of segments instead of one per pixel column, and a software rasterizer
/// pays for every segment (six triangles each, with egui's feathering).
pub(crate) fn simplify(points: &[[f64; 2]], units_per_pixel: [f64; 2], tolerance: f64) -> Vec<[f64; 2]> {
    let n = points.len();
    if n < 3 || !(units_per_pixel[0] > 0.0 && units_per_pixel[1] > 0.0) {
        return points.to_vec();
    }
    let (sx, sy) = (1.0 / units_per_pixel[0], 1.0 / units_per_pixel[1]);
    let px: Vec<[f64; 2]> = points.iter().map(|p| [p[0] * sx, p[1] * sy]).collect();
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    let mut stack = vec![(0, n - 1)];
    while let Some((first, last)) = stack.pop() {
        let (a, b) = (px[first], px[last]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let length = dx.hypot(dy);
        let mut farthest = (0.0, first);
        for (i, q) in px.iter().enumerate().take(last).skip(first + 1) {
            let d = if length > 0.0 {
                ((q[0] - a[0]) * dy - (q[1] - a[1]) * dx).abs() / length
            } else {
                (q[0] - a[0]).hypot(q[1] - a[1])
            };
            if d > farthest.0 {
                farthest = (d, i);
            }
        }
        if farthest.0 > tolerance {
            keep[farthest.1] = true;
            stack.push((first, farthest.1));
            stack.push((farthest.1, last));
        }
    }
    points.iter().zip(keep).filter(|(_, k)| *k).map(|(p, _)| *p).collect()
}

/// How far (pixels) a simplified line may stray from the full one.
const SIMPLIFY_TOLERANCE: f64 = 0.2;

/// Data units per pixel of `points` drawn into `size_px`, from their own extent: the
/// plot's bounds contain it (with margins), so the true scale is never finer.
pub(crate) fn units_per_pixel(points: &[[f64; 2]], x_range: Option<[f64; 2]>, size_px: [f64; 2]) -> [f64; 2] {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in points {
        for k in 0..2 {
            if p[k].is_finite() {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
    }
    if let Some([a, b]) = x_range {
        (lo[0], hi[0]) = (a, b);
    }
    // A flat extent (a constant trace) gives no scale; any will do, as every point
    // shares that coordinate.
    [0, 1].map(|k| {
        let extent = hi[k] - lo[k];
        if extent > 0.0 {
            extent / size_px[k].max(1.0)
        } else {
            1.0
        }
    })
}

/// A trace over `[from, to]` as a line for a plot `size_px` pixels big: decimated
/// (min/max per pixel column) and simplified.
pub(crate) fn series(trace: &Trace, from: f64, to: f64, size_px: [f64; 2], map: impl Fn(f64) -> f64) -> Vec<[f64; 2]> {
    let points: Vec<[f64; 2]> = trace
        .decimate(from, to, size_px[0] as usize)
        .points
        .into_iter()
        .map(|[t, v]| [t, map(v)])
        .collect();
    simplify(
        &points,
        units_per_pixel(&points, Some([from, to]), size_px),
        SIMPLIFY_TOLERANCE,
    )
}

/// The span of time the traces show: the history chosen, up to the latest sample (never
/// empty, so that a plot has a width before the first step).
pub(super) fn time_window(data: &ViewData, history: History) -> (f64, f64) {
    let now = data.latest.map(|s| s.t).unwrap_or(0.0);
    let from = match history {
        History::LastSeconds(s) => (now - s).max(0.0),
        History::Everything => 0.0,
    };
    (from, now.max(from + 1e-3))
}

/// The traces: E - E_top, V (optionally log10), tau, and q1, q2 against time, their
/// time axes linked, each with the moments of switching marked.
pub(crate) fn traces_ui(ui: &mut egui::Ui, data: &ViewData, history: History, log_v: bool, overlay: Option<&Overlay>) {
    let (from, to) = time_window(data, history);
    let ppp = f64::from(ui.ctx().pixels_per_point());
    let columns = (f64::from(ui.available_width()) * ppp).max(16.0);
    let record_error = data.record_error[0].trace();
    let count = if record_error.is_some() { 5.0 } else { 4.0 };
    let height = ((ui.available_height() - 12.0) / count).max(40.0);
    let size_px = [columns, f64::from(height) * ppp];
    let switches = &data.traces.switches;
    let pulses = data.snapshot.as_ref().map_or(&[][..], |s| &s.pulses[..]);
    let mut rows: Vec<(&str, &str, &Trace, bool)> = vec![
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
    if let Some(trace) = record_error {
        rows.push(("record", "error (rad)", trace, false));
    }
    // The compared run's trace of the same row.
    let compared = |id: &str| {
        overlay.and_then(|o| {
            let t = &o.data.traces;
            match id {
                "energy" => Some(&t.energy_error),
                "lyapunov" => Some(&t.lyapunov),
                "torque" => Some(&t.tau),
                "angles" => Some(&t.q1),
                _ => None,
            }
        })
    };
    // Two runs' names make long legends: in small type, so that the lines still show.
    let legend = match overlay {
        Some(_) => Legend::default()
            .position(egui_plot::Corner::LeftTop)
            .text_style(egui::TextStyle::Small)
            .background_alpha(0.5),
        None => Legend::default().position(egui_plot::Corner::LeftTop),
    };
    for (id, label, trace, log) in rows {
        Plot::new(id)
            .height(height)
            .link_axis("time", [true, false])
            .link_cursor("time", [true, false])
            .y_axis_label(label)
            .y_axis_min_width(48.0)
            .y_axis_formatter(|mark, _| compact(mark.value))
            .legend(legend.clone())
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .show(ui, |plot| {
                plot.set_plot_bounds_x(from..=to);
                plot.set_auto_bounds([false, true]);
                let map = |v: f64| if log { v.max(1e-300).log10() } else { v };
                let name = match (overlay, id) {
                    (Some(o), "angles") => format!("q1 {}", o.names[0]),
                    (_, "record") => "q1 - record".to_string(),
                    (Some(o), _) => o.names[0].to_string(),
                    (None, "angles") => "q1".to_string(),
                    (None, _) => label.to_string(),
                };
                if id == "angles" {
                    // What the controller read, faintly under the true angles.
                    // One legend entry for both (egui_plot joins equal names).
                    for (i, late) in [&data.real.q1, &data.real.q2].into_iter().enumerate() {
                        if let Some(trace) = late.trace() {
                            let points = series(trace, from, to, size_px, |v| v);
                            plot.line(Line::new("measured", PlotPoints::from(points)).color(faint(auto_colour(i))));
                        }
                    }
                }
                plot.line(Line::new(name, PlotPoints::from(series(trace, from, to, size_px, map))).width(1.2));
                if id == "torque" {
                    let names = ["disturbance shoulder", "disturbance elbow"];
                    for ((name, late), colour) in names.into_iter().zip(&data.real.disturbance).zip(DISTURBANCE) {
                        if let Some(trace) = late.trace() {
                            let points = series(trace, from, to, size_px, |v| v);
                            plot.line(Line::new(name, PlotPoints::from(points)).color(colour).width(1.8));
                        }
                    }
                }
                if id == "angles" {
                    plot.line(
                        Line::new(
                            overlay.map_or("q2".to_string(), |o| format!("q2 {}", o.names[0])),
                            PlotPoints::from(series(&data.traces.q2, from, to, size_px, |v| v)),
                        )
                        .width(1.2),
                    );
                    // The reference's and the record's angles, dashed in their colour.
                    for reference in data.references.iter() {
                        for (q, pick) in [
                            ("q1", (|x: &State| x.q1) as fn(&State) -> f64),
                            ("q2", |x: &State| x.q2),
                        ] {
                            plot.line(
                                Line::new(
                                    format!("{q} {}", reference.kind.word()),
                                    PlotPoints::from(reference.series(from, to, pick)),
                                )
                                .color(reference.kind.colour())
                                .style(egui_plot::LineStyle::dashed_dense())
                                .width(1.2),
                            );
                        }
                    }
                }
                if id == "record"
                    && let Some(trace) = data.record_error[1].trace()
                {
                    plot.line(
                        Line::new("q2 - record", PlotPoints::from(series(trace, from, to, size_px, |v| v))).width(1.2),
                    );
                }
                if let (Some(o), Some(other)) = (overlay, compared(id)) {
                    compared_ui(plot, o, id, other, [from, to], size_px, map);
                }
                for &t in switches {
                    plot.vline(
                        VLine::new("switched", t)
                            .color(egui::Color32::from_rgb(90, 200, 120))
                            .width(1.5),
                    );
                }
                // Named in the energy's legend only: the legends stay short.
                let lost = if id == "energy" { "lost: swing-up again" } else { "" };
                for &t in &data.lost {
                    plot.vline(
                        VLine::new(lost, t)
                            .color(egui::Color32::from_rgb(240, 150, 60))
                            .width(1.5),
                    );
                }
                // The centres of the kicks and the scenario's pulses, dashed (named in
                // the torque's legend only, which shows the pulses themselves).
                let mark = if id == "torque" { "kick (pulse centre)" } else { "" };
                for t in pulses.iter().map(|p| p.t).filter(|t| (from..=to).contains(t)) {
                    plot.vline(
                        VLine::new(mark, t)
                            .color(PULSE_MARK)
                            .style(egui_plot::LineStyle::dashed_dense())
                            .width(1.0),
                    );
                }
            });
    }
}

/// The compared run's line of one row of the traces (both angles in the last), and
/// its switches, dashed in its colour.
fn compared_ui(
    plot: &mut egui_plot::PlotUi,
    o: &Overlay,
    id: &str,
    trace: &Trace,
    [from, to]: [f64; 2],
    size_px: [f64; 2],
    map: impl Fn(f64) -> f64,
) {
    let [first, second] = compare_colours();
    let name = o.names[1];
    let points = series(trace, from, to, size_px, &map);
    if id == "angles" {
        plot.line(
            Line::new(format!("q1 {name}"), PlotPoints::from(points))
                .color(first)
                .width(1.2),
        );
        let q2 = series(&o.data.traces.q2, from, to, size_px, &map);
        plot.line(
            Line::new(format!("q2 {name}"), PlotPoints::from(q2))
                .color(second)
                .width(1.2),
        );
    } else {
        plot.line(Line::new(name, PlotPoints::from(points)).color(first).width(1.2));
    }
    let label = if id == "energy" {
        format!("switched: {name}")
    } else {
        String::new()
    };
    for &t in &o.data.traces.switches {
        plot.vline(
            VLine::new(label.clone(), t)
                .color(first)
                .style(egui_plot::LineStyle::dashed_loose())
                .width(1.5),
        );
    }
}

/// Axis numbers short enough to read: scientific notation for the very small and large.
pub(crate) fn compact(v: f64) -> String {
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

#[cfg(test)]
mod tests {
    use super::{simplify, units_per_pixel};

    /// Distance (pixels) from `p` to the polyline `line`, both in data units scaled by `unit`.
    fn distance_to_polyline(p: [f64; 2], line: &[[f64; 2]], unit: [f64; 2]) -> f64 {
        let px = |q: [f64; 2]| [q[0] / unit[0], q[1] / unit[1]];
        let p = px(p);
        line.windows(2)
            .map(|w| {
                let (a, b) = (px(w[0]), px(w[1]));
                let ab = [b[0] - a[0], b[1] - a[1]];
                let len2 = ab[0] * ab[0] + ab[1] * ab[1];
                let h = if len2 > 0.0 {
                    (((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (p[0] - a[0] - h * ab[0]).hypot(p[1] - a[1] - h * ab[1])
            })
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn plot_lines_are_simplified_within_a_fraction_of_a_pixel() {
        // A straight line, one point per pixel column: its two ends are enough.
        let straight: Vec<[f64; 2]> = (0..1000).map(|i| [i as f64 * 0.01, 3.0 + i as f64 * 0.002]).collect();
        assert_eq!(simplify(&straight, [0.01, 0.01], 0.2), vec![straight[0], straight[999]]);
        // A sine of 5 periods across 1000 pixels, 60 pixels tall: far fewer points, every
        // dropped one within the tolerance of the line that is drawn, ends and extremes kept.
        let unit = [0.01, 1.0 / 30.0];
        let sine: Vec<[f64; 2]> = (0..1000)
            .map(|i| {
                let t = i as f64 * 0.01;
                [t, (2.0 * std::f64::consts::PI * t / 2.0).sin()]
            })
            .collect();
        let kept = simplify(&sine, unit, 0.2);
        assert!(kept.len() < sine.len() / 3, "{} of {}", kept.len(), sine.len());
        assert_eq!((kept[0], kept[kept.len() - 1]), (sine[0], sine[999]));
        for p in &sine {
            let d = distance_to_polyline(*p, &kept, unit);
            assert!(d <= 0.2 + 1e-9, "{p:?} is {d} px from the simplified line");
        }
        // A constant trace has no vertical extent to scale by, and is still a straight line.
        let flat: Vec<[f64; 2]> = (0..500).map(|i| [i as f64, 0.25]).collect();
        let unit = units_per_pixel(&flat, Some([0.0, 499.0]), [500.0, 60.0]);
        assert_eq!(simplify(&flat, unit, 0.2), vec![flat[0], flat[499]]);
        // A zigzag a pixel tall at every column is all corners: nothing may go.
        let zigzag: Vec<[f64; 2]> = (0..200).map(|i| [i as f64, (i % 2) as f64]).collect();
        assert_eq!(simplify(&zigzag, [1.0, 1.0], 0.2).len(), 200);
    }
}
