//! The picture of a map, drawn with egui and egui_plot: the cells as an image in a plot
//! whose axes carry the swept keys and their units, the theory's boundary as a line
//! over a hatched side, a colour bar of swing-up time and a legend beside it, and a
//! title naming the scenario, grid, duration and backend. One routine
//! (`map_plot_ui`) draws it in the app's Maps window and, through the headless frame
//! maker, in `basin --out`, so both show the same picture.

use egui::{Color32, ColorImage, Rect, RichText, Sense, Stroke, TextureHandle, TextureOptions, Vec2, vec2};
use egui_plot::{GridInput, GridMark, HPlacement, Line, Plot, PlotBounds, PlotImage, PlotPoint, PlotPoints};

use pendubot_batch::{Axis, Boundary, Counts, Map, MapSpec, OutcomeClass, Theory};
use pendubot_core::scenario::{Scenario, ScenarioError};

mod contour;
use contour::{contour, hatch};

/// Colours of the outcomes that are not a swing-up time.
pub const NEVER: Color32 = Color32::from_rgb(190, 190, 190);
pub const DIVERGED: Color32 = Color32::from_rgb(200, 20, 30);
pub const LOST: Color32 = Color32::from_rgb(255, 110, 190);
/// The boundary's line, and the halo that keeps it visible on any cell.
const INK: Color32 = Color32::from_rgb(20, 20, 20);
const HALO: Color32 = Color32::WHITE;

/// Viridis, sampled at nine points.
const VIRIDIS: [[u8; 3]; 9] = [
    [68, 1, 84],
    [71, 44, 122],
    [59, 81, 139],
    [44, 113, 142],
    [33, 144, 141],
    [39, 173, 129],
    [92, 200, 99],
    [170, 220, 50],
    [253, 231, 37],
];

/// The colour of a swing-up time as a fraction `s` of the map's duration.
pub fn time_colour(s: f64) -> Color32 {
    let s = if s.is_finite() { s.clamp(0.0, 1.0) } else { 1.0 };
    let f = s * (VIRIDIS.len() - 1) as f64;
    let i = (f.floor() as usize).min(VIRIDIS.len() - 2);
    let u = f - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let [r, g, b] = [0, 1, 2].map(|c| (f64::from(a[c]) * (1.0 - u) + f64::from(b[c]) * u).round() as u8);
    Color32::from_rgb(r, g, b)
}

/// The colour of cell `(ix, iy)` (transparent outside the grid).
pub(crate) fn cell_colour(map: &Map, ix: usize, iy: usize) -> Color32 {
    let Some(o) = map.get(ix, iy) else {
        return Color32::TRANSPARENT;
    };
    match o.class() {
        OutcomeClass::Diverged => DIVERGED,
        OutcomeClass::Never => NEVER,
        OutcomeClass::Lost => LOST,
        OutcomeClass::Balanced => time_colour(o.switch_time.unwrap_or(map.spec.duration) / map.spec.duration),
    }
}

/// Texels a side of the cells' image has (about; at most): each cell is repeated over
/// a block of texels, and a grid finer than this is sampled down to it. The headless
/// renderer filters every texture bilinearly (egui-wgpu's predictable filtering), so
/// one texel per cell would blur each cell into its neighbours; blocks keep the blur
/// to their edges.
pub(crate) const IMAGE_SIDE: usize = 2048;

/// The cells as an image, top row first (y up on the map), about [`IMAGE_SIDE`] a
/// side: each cell a block of texels.
pub(crate) fn cells_image(map: &Map) -> ColorImage {
    let (w, h) = (map.spec.width, map.spec.height);
    let side = |n: usize| {
        if n >= IMAGE_SIDE {
            IMAGE_SIDE
        } else {
            n * (IMAGE_SIDE / n)
        }
    };
    let (iw, ih) = (side(w), side(h));
    let mut pixels = Vec::with_capacity(iw * ih);
    for row in 0..ih {
        let iy = h - 1 - row * h / ih;
        for col in 0..iw {
            pixels.push(cell_colour(map, col * w / iw, iy));
        }
    }
    ColorImage::new([iw, ih], pixels)
}

/// The axis label: the key and its unit.
pub(crate) fn axis_label(axis: &Axis) -> String {
    axis.label()
}

/// The cell under the map point `(x, y)`, if it is on the map.
pub(crate) fn cell_at(spec: &MapSpec, x: f64, y: f64) -> Option<(usize, usize)> {
    let u = (x - spec.x.min) / (spec.x.max - spec.x.min);
    let v = (y - spec.y.min) / (spec.y.max - spec.y.min);
    if !((0.0..=1.0).contains(&u) && (0.0..=1.0).contains(&v)) {
        return None;
    }
    let ix = ((u * spec.width as f64) as usize).min(spec.width - 1);
    let iy = ((v * spec.height as f64) as usize).min(spec.height - 1);
    Some((ix, iy))
}

/// Samples per side of the grid the boundary's condition is traced on.
const CONTOUR_SAMPLES: usize = 256;

/// The theory's boundary, traced once in map coordinates.
struct BoundaryLines {
    theory: Theory,
    /// The zero line of the condition's margin.
    contour: Vec<Vec<[f64; 2]>>,
    /// Hatching on the side where the condition holds.
    hatch: Vec<[[f64; 2]; 2]>,
}

impl BoundaryLines {
    fn trace(spec: &MapSpec, boundary: &Boundary) -> Self {
        let (x, y) = ([spec.x.min, spec.x.max], [spec.y.min, spec.y.max]);
        let margin = |u: f64, v: f64| boundary.margin(u, v);
        Self {
            theory: boundary.theory,
            contour: contour(&margin, x, y, CONTOUR_SAMPLES),
            hatch: hatch(&margin, x, y),
        }
    }
}

/// A map ready to draw: its textures made once in the egui context that draws it.
pub(crate) struct MapPicture {
    spec: MapSpec,
    counts: Counts,
    title: String,
    cells: TextureHandle,
    colour_bar: TextureHandle,
    boundary: Option<BoundaryLines>,
}

impl MapPicture {
    /// The picture of `map`, made from `scenario`; `backend` names what computed it.
    pub(crate) fn new(
        ctx: &egui::Context,
        map: &Map,
        scenario: &Scenario,
        backend: &str,
    ) -> Result<Self, ScenarioError> {
        let spec = map.spec.clone();
        let kind = if spec.is_start_map() {
            "start map"
        } else if spec.is_gain_map() {
            "gain map"
        } else {
            "map"
        };
        let name = if scenario.name.is_empty() {
            "scenario"
        } else {
            &scenario.name
        };
        let title = format!(
            "{name}: {kind}, {}x{} runs of {} s ({backend})",
            spec.width, spec.height, spec.duration
        );
        let cells = ctx.load_texture("map cells", cells_image(map), TextureOptions::NEAREST);
        let bar: Vec<Color32> = (0..256).rev().map(|i| time_colour(f64::from(i) / 255.0)).collect();
        let colour_bar = ctx.load_texture(
            "map colour bar",
            ColorImage::new([1, bar.len()], bar),
            TextureOptions::LINEAR,
        );
        let boundary = Boundary::of(&spec, scenario)?.map(|b| BoundaryLines::trace(&spec, &b));
        Ok(Self {
            counts: map.counts(),
            spec,
            title,
            cells,
            colour_bar,
            boundary,
        })
    }
}

/// What the pointer did on the map's cells.
pub(crate) struct MapResponse {
    /// The cells' plot (its `rect` is where the cells lie).
    pub(crate) response: egui::Response,
    pub(crate) hovered: Option<(usize, usize)>,
    pub(crate) clicked: Option<(usize, usize)>,
}

/// The width of the legend column, points.
const LEGEND_WIDTH: f32 = 210.0;

/// The whole picture in `size` points: the title, the cells' plot and the legend.
pub(crate) fn map_plot_ui(ui: &mut egui::Ui, picture: &MapPicture, size: Vec2) -> MapResponse {
    ui.vertical(|ui| {
        ui.set_width(size.x);
        let title = ui.label(RichText::new(&picture.title).size(15.0).strong());
        let spacing = ui.spacing().item_spacing;
        let height = (size.y - title.rect.height() - spacing.y).max(64.0);
        let plot_width = (size.x - LEGEND_WIDTH - spacing.x).max(64.0);
        ui.horizontal_top(|ui| {
            let map = cells_plot_ui(ui, picture, vec2(plot_width, height));
            ui.vertical(|ui| legend_ui(ui, picture, height));
            map
        })
        .inner
    })
    .inner
}

/// The map as a whole frame (the headless path's `basin --out`): the picture filling
/// the screen.
pub(crate) fn map_frame_ui(ui: &mut egui::Ui, picture: &MapPicture) -> MapResponse {
    let frame = egui::Frame::central_panel(ui.style()).fill(Color32::WHITE);
    egui::CentralPanel::default()
        .frame(frame)
        .show(ui, |ui| {
            let size = ui.available_size();
            map_plot_ui(ui, picture, size)
        })
        .inner
}

/// A plot that shows exactly what it is given: no grid, no hover readout, no pan or zoom
/// (the picture is a figure, and the same in the window and in a PNG).
fn fixed(plot: Plot<'_>) -> Plot<'_> {
    plot.show_grid(false)
        .show_x(false)
        .show_y(false)
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
        .allow_boxed_zoom(false)
        .allow_double_click_reset(false)
}

fn cells_plot_ui(ui: &mut egui::Ui, picture: &MapPicture, size: Vec2) -> MapResponse {
    let spec = &picture.spec;
    let (x, y) = (&spec.x, &spec.y);
    let shown = Plot::new("map cells")
        .width(size.x)
        .height(size.y)
        .x_axis_label(axis_label(x))
        .y_axis_label(axis_label(y))
        .x_grid_spacer(marks_125)
        .y_grid_spacer(marks_125)
        .x_axis_formatter(mark_label)
        .y_axis_formatter(mark_label);
    let shown = fixed(shown).show(ui, |plot| {
        plot.set_plot_bounds(PlotBounds::from_min_max([x.min, y.min], [x.max, y.max]));
        plot.image(
            PlotImage::new(
                "cells",
                picture.cells.id(),
                PlotPoint::new(0.5 * (x.min + x.max), 0.5 * (y.min + y.max)),
                vec2((x.max - x.min) as f32, (y.max - y.min) as f32),
            )
            .allow_hover(false),
        );
        let Some(b) = &picture.boundary else {
            return;
        };
        for seg in &b.hatch {
            plot.line(
                Line::new("", PlotPoints::from(seg.to_vec()))
                    .color(Color32::from_white_alpha(120))
                    .width(1.0)
                    .allow_hover(false),
            );
        }
        for (colour, width) in [(HALO, 3.5), (INK, 1.5)] {
            for line in &b.contour {
                plot.line(
                    Line::new("", PlotPoints::from(line.clone()))
                        .color(colour)
                        .width(width)
                        .allow_hover(false),
                );
            }
        }
    });
    let response = shown.response;
    response.widget_info(|| egui::WidgetInfo::labeled(egui::WidgetType::Image, true, "map cells"));
    let cell = |pos: Option<egui::Pos2>| {
        let p = shown.transform.value_from_position(pos?);
        cell_at(spec, p.x, p.y)
    };
    let hovered = cell(response.hover_pos());
    let clicked = if response.clicked() {
        cell(response.interact_pointer_pos())
    } else {
        None
    };
    MapResponse {
        response,
        hovered,
        clicked,
    }
}

fn legend_ui(ui: &mut egui::Ui, picture: &MapPicture, height: f32) {
    ui.set_max_width(LEGEND_WIDTH - ui.spacing().item_spacing.x);
    let counts = &picture.counts;
    let duration = picture.spec.duration;
    ui.label("swing-up time (s)");
    let bar = Plot::new("map colour bar")
        .width(70.0)
        .height((0.5 * height).max(40.0))
        .show_axes([false, true])
        .y_axis_position(HPlacement::Right)
        .y_grid_spacer(marks_125)
        .y_axis_formatter(mark_label);
    fixed(bar).show(ui, |plot| {
        plot.set_plot_bounds(PlotBounds::from_min_max([0.0, 0.0], [1.0, duration]));
        plot.image(
            PlotImage::new(
                "colour bar",
                picture.colour_bar.id(),
                PlotPoint::new(0.5, 0.5 * duration),
                vec2(1.0, duration as f32),
            )
            .allow_hover(false),
        );
    });
    ui.add_space(6.0);
    ui.label(format!("balanced ({})", counts.balanced));
    ui.add_space(6.0);
    for (colour, text) in [
        (NEVER, format!("never ({})", counts.never)),
        (DIVERGED, format!("diverged ({})", counts.diverged)),
        (LOST, format!("caught, lost ({})", counts.lost)),
    ] {
        ui.horizontal(|ui| {
            swatch(ui, colour);
            ui.label(text);
        });
    }
    let Some(b) = &picture.boundary else {
        return;
    };
    ui.horizontal(|ui| {
        // The boundary as on the map: the line over a hatched swatch.
        let rect = swatch(ui, NEVER);
        let painter = ui.painter_at(rect);
        for k in [0.3, 0.65, 1.0] {
            let a = rect.left_bottom() + vec2(0.0, -k * rect.height());
            let c = rect.left_bottom() + vec2(k * rect.width(), 0.0);
            painter.line_segment([a, c], Stroke::new(1.0, Color32::from_white_alpha(120)));
        }
        painter.line_segment([rect.left_center(), rect.right_center()], Stroke::new(3.5, HALO));
        painter.line_segment([rect.left_center(), rect.right_center()], Stroke::new(1.5, INK));
        ui.label(b.theory.equation());
    });
    ui.label(b.theory.statement());
    ui.label(RichText::new("holds on the hatched side").weak());
}

/// Axis marks at a 1-2-5 step about 60 points apart (egui_plot's default steps by
/// powers of ten, which leaves a 0..20 s colour bar two labels).
pub(crate) fn marks_125(input: GridInput) -> Vec<GridMark> {
    let (min, max) = input.bounds;
    // `base_step_size` is the value across the plot's smallest grid spacing, 8 points.
    let raw = input.base_step_size * 7.0;
    if !(raw.is_finite() && raw > 0.0 && min.is_finite() && max.is_finite()) {
        return Vec::new();
    }
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * magnitude)
        .find(|&s| s >= raw)
        .unwrap_or(10.0 * magnitude);
    let (first, last) = ((min / step).ceil() as i64, (max / step).floor() as i64);
    (first..=last.min(first + 1000))
        .map(|k| GridMark {
            value: k as f64 * step,
            step_size: step,
        })
        .collect()
}

/// A mark's number with the decimals its step needs (0.5 as "0.5", not "0").
pub(crate) fn mark_label(mark: GridMark, _range: &std::ops::RangeInclusive<f64>) -> String {
    let decimals = (-mark.step_size.log10().floor()).max(0.0) as usize;
    format!("{:.decimals$}", mark.value)
}

/// A small square of `colour`, edged.
fn swatch(ui: &mut egui::Ui, colour: Color32) -> Rect {
    let (rect, _) = ui.allocate_exact_size(vec2(14.0, 14.0), Sense::hover());
    let edge = ui.visuals().widgets.noninteractive.fg_stroke.color;
    ui.painter()
        .rect(rect, 0.0, colour, Stroke::new(1.0, edge), egui::StrokeKind::Inside);
    rect
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_marks_step_by_one_two_five() {
        let values = |bounds: (f64, f64), base_step_size: f64| -> Vec<f64> {
            marks_125(GridInput { bounds, base_step_size })
                .iter()
                .map(|m| m.value)
                .collect()
        };
        // 20 s over 340 points: 56 points are 3.3 s, so a step of 5 s (85 points).
        assert_eq!(values((0.0, 20.0), 20.0 * 8.0 / 340.0), [0.0, 5.0, 10.0, 15.0, 20.0]);
        // kE from 1 to 40 over 680 points: a step of 5.
        assert_eq!(
            values((1.0, 40.0), 39.0 * 8.0 / 680.0),
            [5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0]
        );
        assert_eq!(values((0.0, 1.0), 0.0), Vec::<f64>::new());
        let label = |value: f64, step_size: f64| mark_label(GridMark { value, step_size }, &(0.0..=1.0));
        assert_eq!(
            [label(1.5, 0.5), label(20.0, 5.0), label(-0.25, 0.05), label(0.2, 0.2)],
            ["1.5", "20", "-0.25", "0.2"]
        );
    }

    #[test]
    fn cells_map_to_their_points() {
        let spec = MapSpec {
            x: Axis::parse("initial.q1:0:4").expect("axis"),
            y: Axis::parse("initial.q2:-1:1").expect("axis"),
            width: 4,
            height: 2,
            duration: 1.0,
        };
        assert_eq!(cell_at(&spec, 0.1, -0.9), Some((0, 0)));
        assert_eq!(cell_at(&spec, 3.9, 0.9), Some((3, 1)));
        assert_eq!(cell_at(&spec, 4.0, 1.0), Some((3, 1)));
        assert_eq!(cell_at(&spec, 1.5, 0.2), Some((1, 1)));
        assert_eq!(cell_at(&spec, -0.1, 0.0), None);
        // The centre of every cell is that cell.
        for iy in 0..2 {
            for ix in 0..4 {
                let (x, y) = (spec.x.value(ix, 4), spec.y.value(iy, 2));
                assert_eq!(cell_at(&spec, x, y), Some((ix, iy)));
            }
        }
    }

    #[test]
    fn the_image_is_y_up_with_a_block_per_cell() {
        let outcome = |diverged: bool| pendubot_batch::Outcome {
            switch_time: None,
            balanced: false,
            diverged_in: diverged.then_some(pendubot_core::control::Mode::Swing),
            peak_tau: 0.0,
            min_denominator: f64::INFINITY,
        };
        let spec = MapSpec {
            x: Axis::parse("initial.q1:0:1").expect("axis"),
            y: Axis::parse("initial.q2:0:1").expect("axis"),
            width: 2,
            height: 2,
            duration: 1.0,
        };
        // Only cell (0, 0), the bottom left, diverged.
        let map = Map {
            spec,
            cells: vec![outcome(true), outcome(false), outcome(false), outcome(false)],
        };
        let image = cells_image(&map);
        let k = IMAGE_SIDE / 2;
        assert_eq!(image.size, [IMAGE_SIDE, IMAGE_SIDE]);
        // Each cell a k x k block; the bottom-left block red.
        for (row, col, colour) in [(0, 0, NEVER), (0, k, NEVER), (k, 0, DIVERGED), (k, k, NEVER)] {
            for (r, c) in [(row, col), (row + k - 1, col + k - 1)] {
                assert_eq!(image.pixels[r * IMAGE_SIDE + c], colour, "texel ({r}, {c})");
            }
        }
        assert_eq!(time_colour(0.0), Color32::from_rgb(68, 1, 84));
        assert_eq!(time_colour(1.0), Color32::from_rgb(253, 231, 37));
    }
}
