//! The map as a labelled heatmap: swing-up time on a colour scale, distinct colours for
//! never, lost and diverged, axes with ticks and units, a legend, and the theory's
//! boundary: (5.29) on a gain map, the region V(0) < kE c^2 / 2 (5.32) on a start map.
//! One RGBA routine serves the PNG writer and the app.

use ab_glyph::{Font, FontRef, PxScale, ScaleFont, point};

use super::{Map, MapSpec, OutcomeClass};
use crate::scenario::{Scenario, Setup};

type Rgb = [u8; 3];

const BACKGROUND: Rgb = [255, 255, 255];
const INK: Rgb = [20, 20, 20];
const GRID_INK: Rgb = [90, 90, 90];
/// Colours of the outcomes that are not a swing-up time.
pub const NEVER: Rgb = [190, 190, 190];
pub const DIVERGED: Rgb = [200, 20, 30];
pub const LOST: Rgb = [255, 110, 190];

/// Viridis, sampled at nine points.
const VIRIDIS: [Rgb; 9] = [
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
pub fn time_colour(s: f64) -> Rgb {
    let s = if s.is_finite() { s.clamp(0.0, 1.0) } else { 1.0 };
    let f = s * (VIRIDIS.len() - 1) as f64;
    let i = (f.floor() as usize).min(VIRIDIS.len() - 2);
    let u = f - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    [0, 1, 2].map(|c| (f64::from(a[c]) * (1.0 - u) + f64::from(b[c]) * u).round() as u8)
}

/// The colour of one cell.
pub fn cell_colour(map: &Map, ix: usize, iy: usize) -> Rgb {
    match map.get(ix, iy) {
        None => BACKGROUND,
        Some(o) => match o.class() {
            OutcomeClass::Diverged => DIVERGED,
            OutcomeClass::Never => NEVER,
            OutcomeClass::Lost => LOST,
            OutcomeClass::Balanced => time_colour(o.switch_time.unwrap_or(map.spec.duration) / map.spec.duration),
        },
    }
}

struct Canvas<'f> {
    w: i32,
    h: i32,
    px: Vec<u8>,
    font: Option<FontRef<'f>>,
}

impl Canvas<'_> {
    fn new(w: u32, h: u32) -> Self {
        let mut px = Vec::with_capacity(w as usize * h as usize * 4);
        for _ in 0..(w as usize * h as usize) {
            px.extend_from_slice(&[BACKGROUND[0], BACKGROUND[1], BACKGROUND[2], 255]);
        }
        Self {
            w: w as i32,
            h: h as i32,
            px,
            font: FontRef::try_from_slice(epaint_default_fonts::HACK_REGULAR).ok(),
        }
    }

    fn blend(&mut self, x: i32, y: i32, c: Rgb, alpha: f32) {
        if x < 0 || y < 0 || x >= self.w || y >= self.h || alpha <= 0.0 {
            return;
        }
        let a = alpha.min(1.0);
        let i = (y as usize * self.w as usize + x as usize) * 4;
        for (p, &v) in self.px[i..i + 3].iter_mut().zip(&c) {
            let old = f32::from(*p);
            *p = (old + (f32::from(v) - old) * a).round() as u8;
        }
    }

    fn put(&mut self, x: i32, y: i32, c: Rgb) {
        self.blend(x, y, c, 1.0);
    }

    fn rect(&mut self, x0: i32, y0: i32, x1: i32, y1: i32, c: Rgb) {
        for y in y0.max(0)..y1.min(self.h) {
            for x in x0.max(0)..x1.min(self.w) {
                self.put(x, y, c);
            }
        }
    }

    fn frame(&mut self, x0: i32, y0: i32, x1: i32, y1: i32, c: Rgb) {
        self.rect(x0 - 1, y0 - 1, x1 + 1, y0, c);
        self.rect(x0 - 1, y1, x1 + 1, y1 + 1, c);
        self.rect(x0 - 1, y0 - 1, x0, y1 + 1, c);
        self.rect(x1, y0 - 1, x1 + 1, y1 + 1, c);
    }

    /// The advance width of `text` at `size` pixels.
    fn text_width(&self, text: &str, size: f32) -> f32 {
        let Some(font) = &self.font else {
            return 0.0;
        };
        let scaled = font.as_scaled(PxScale::from(size));
        let mut w = 0.0;
        let mut prev = None;
        for ch in text.chars() {
            let id = scaled.glyph_id(ch);
            if let Some(p) = prev {
                w += scaled.kern(p, id);
            }
            w += scaled.h_advance(id);
            prev = Some(id);
        }
        w
    }

    /// Draws `text` with its left end at `x` and its baseline at `y`, through `plot`,
    /// which receives glyph pixels in the text's own frame.
    fn glyphs(&self, text: &str, size: f32, mut plot: impl FnMut(i32, i32, f32)) {
        let Some(font) = &self.font else {
            return;
        };
        let scale = PxScale::from(size);
        let scaled = font.as_scaled(scale);
        let mut caret = 0.0;
        let mut prev = None;
        for ch in text.chars() {
            let id = scaled.glyph_id(ch);
            if let Some(p) = prev {
                caret += scaled.kern(p, id);
            }
            let glyph = id.with_scale_and_position(scale, point(caret, 0.0));
            caret += scaled.h_advance(id);
            prev = Some(id);
            if let Some(outline) = font.outline_glyph(glyph) {
                let b = outline.px_bounds();
                outline.draw(|gx, gy, cov| {
                    plot(b.min.x as i32 + gx as i32, b.min.y as i32 + gy as i32, cov);
                });
            }
        }
    }

    /// Horizontal text; `anchor` 0 = left, 0.5 = centre, 1 = right of `x`.
    fn text(&mut self, text: &str, x: f32, baseline: f32, size: f32, anchor: f32, c: Rgb) {
        let x0 = (x - anchor * self.text_width(text, size)).round() as i32;
        let y0 = baseline.round() as i32;
        let mut hits = Vec::new();
        self.glyphs(text, size, |gx, gy, cov| hits.push((gx, gy, cov)));
        for (gx, gy, cov) in hits {
            self.blend(x0 + gx, y0 + gy, c, cov);
        }
    }

    /// Text turned a quarter counter-clockwise (reads bottom to top), centred on `y`,
    /// its baseline at `x`.
    fn text_up(&mut self, text: &str, baseline: f32, y: f32, size: f32, c: Rgb) {
        let y0 = (y + 0.5 * self.text_width(text, size)).round() as i32;
        let x0 = baseline.round() as i32;
        let mut hits = Vec::new();
        self.glyphs(text, size, |gx, gy, cov| hits.push((gx, gy, cov)));
        for (gx, gy, cov) in hits {
            self.blend(x0 + gy, y0 - gx, c, cov);
        }
    }
}

/// Round tick values in `[min, max]`, about `target` of them, and their decimals.
fn ticks(min: f64, max: f64, target: f64) -> (Vec<f64>, usize) {
    let raw = (max - min) / target;
    if !(raw.is_finite() && raw > 0.0) {
        return (vec![min], 2);
    }
    let mag = 10f64.powf(raw.log10().floor());
    let norm = raw / mag;
    let step = mag
        * if norm < 1.5 {
            1.0
        } else if norm < 3.0 {
            2.0
        } else if norm < 7.0 {
            5.0
        } else {
            10.0
        };
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    let mut v = (min / step).ceil() * step;
    let mut out = Vec::new();
    while v <= max + 1e-9 * step && out.len() < 100 {
        // -0.0 prints as "-0".
        out.push(if v.abs() < 1e-12 * step { 0.0 } else { v });
        v += step;
    }
    (out, decimals)
}

/// The theory's boundary for this map as a function of the axes, positive on the
/// side where the condition holds, with its legend text.
type Boundary = (Box<dyn Fn(f64, f64) -> f64>, &'static [&'static str]);

fn boundary(spec: &MapSpec, scenario: &Scenario) -> Option<Boundary> {
    let setup: Setup = scenario.setup().ok()?;
    let energy = setup.supervisor.energy;
    let (xk, yk) = (spec.x.key, spec.y.key);
    if spec.is_gain_map() {
        // (5.29): kD / kE > 2 (theta4 + theta5) g theta1.
        let f = move |x: f64, y: f64| {
            let mut s = setup.clone();
            s.patch(xk, x);
            s.patch(yk, y);
            let c = s.supervisor.energy.singularity_free();
            c.lhs - c.rhs
        };
        return Some((Box::new(f), &["(5.29)", "kD/kE =", "2 (theta4+theta5) g theta1"]));
    }
    if spec.is_start_map() {
        // (5.32): V(0) < kE c^2 / 2 keeps |E~| < c for all time.
        let f = move |x: f64, y: f64| {
            let mut s = setup.clone();
            s.patch(xk, x);
            s.patch(yk, y);
            let c = energy.region(&s.initial);
            c.lhs - c.rhs
        };
        return Some((Box::new(f), &["(5.32)", "V(0) < kE c^2 / 2"]));
    }
    None
}

/// The heatmap of `map` as RGBA8 rows, top row first: `(pixels, width, height)`.
/// `subtitle` goes after the title (the app passes the backend, or nothing).
pub fn heatmap_rgba(
    map: &Map,
    scenario: &Scenario,
    subtitle: &str,
    width_px: u32,
    height_px: u32,
) -> (Vec<u8>, u32, u32) {
    let (w, h) = (width_px.max(64), height_px.max(64));
    let mut cv = Canvas::new(w, h);
    let spec = &map.spec;
    // Text sizes follow the picture (legible from 480 px wide up).
    let unit = (w.min(h * 4 / 3) as f32 / 960.0).clamp(0.5, 3.0);
    let small = 13.0 * unit;
    let big = 17.0 * unit;
    let left = (78.0 * unit) as i32;
    let right = w as i32 - (230.0 * unit) as i32;
    let top = (52.0 * unit) as i32;
    let bottom = h as i32 - (62.0 * unit) as i32;
    let (pw, ph) = ((right - left).max(1), (bottom - top).max(1));

    // Title.
    let kind = if spec.is_start_map() {
        "start map"
    } else if spec.is_gain_map() {
        "gain map"
    } else {
        "map"
    };
    let mut title = format!(
        "{}: {kind}, {}x{} runs of {} s",
        if scenario.name.is_empty() {
            "scenario"
        } else {
            &scenario.name
        },
        spec.width,
        spec.height,
        spec.duration
    );
    if !subtitle.is_empty() {
        title.push_str(&format!(" ({subtitle})"));
    }
    cv.text(&title, left as f32, 30.0 * unit, big, 0.0, INK);

    // Cells, and the theory's boundary on top.
    let xv = |px: i32| spec.x.min + (f64::from(px - left) + 0.5) / f64::from(pw) * (spec.x.max - spec.x.min);
    let yv = |py: i32| spec.y.max - (f64::from(py - top) + 0.5) / f64::from(ph) * (spec.y.max - spec.y.min);
    for py in top..bottom {
        let iy = spec.height - 1 - ((py - top) as usize * spec.height / ph as usize).min(spec.height - 1);
        for px in left..right {
            let ix = ((px - left) as usize * spec.width / pw as usize).min(spec.width - 1);
            cv.put(px, py, cell_colour(map, ix, iy));
        }
    }
    let overlay = boundary(spec, scenario);
    if let Some((f, _)) = &overlay {
        let mut sign = vec![false; pw as usize * ph as usize];
        for py in 0..ph {
            for px in 0..pw {
                sign[(py * pw + px) as usize] = f(xv(left + px), yv(top + py)) > 0.0;
            }
        }
        let mut edge = vec![false; sign.len()];
        for py in 0..ph {
            for px in 0..pw {
                let s = sign[(py * pw + px) as usize];
                let r = px + 1 < pw && sign[(py * pw + px + 1) as usize] != s;
                let d = py + 1 < ph && sign[((py + 1) * pw + px) as usize] != s;
                edge[(py * pw + px) as usize] = r || d;
            }
        }
        // Faint hatching on the side where the condition holds.
        let pitch = (9.0 * unit).round().max(4.0) as i32;
        for py in 0..ph {
            for px in 0..pw {
                if sign[(py * pw + px) as usize] && (px + py).rem_euclid(pitch) == 0 {
                    cv.blend(left + px, top + py, BACKGROUND, 0.55);
                }
            }
        }
        let halo = (unit * 1.5).round().max(1.0) as i32;
        for pass in 0..2 {
            for py in 0..ph {
                for px in 0..pw {
                    if !edge[(py * pw + px) as usize] {
                        continue;
                    }
                    if pass == 0 {
                        for dy in -halo..=halo {
                            for dx in -halo..=halo {
                                let (qx, qy) = (px + dx, py + dy);
                                if qx >= 0 && qy >= 0 && qx < pw && qy < ph {
                                    cv.put(left + qx, top + qy, BACKGROUND);
                                }
                            }
                        }
                    } else {
                        cv.put(left + px, top + py, INK);
                    }
                }
            }
        }
    }
    cv.frame(left, top, right, bottom, INK);

    // Axes: ticks, numbers, names with units.
    let tick = (5.0 * unit) as i32;
    let (xt, xd) = ticks(
        spec.x.min,
        spec.x.max,
        (f64::from(pw) / (90.0 * f64::from(unit))).max(2.0),
    );
    for v in xt {
        let px = left + ((v - spec.x.min) / (spec.x.max - spec.x.min) * f64::from(pw)).round() as i32;
        cv.rect(px, bottom, px + 1, bottom + tick, INK);
        cv.text(
            &format!("{v:.xd$}"),
            px as f32,
            bottom as f32 + tick as f32 + small,
            small,
            0.5,
            INK,
        );
    }
    let (yt, yd) = ticks(
        spec.y.min,
        spec.y.max,
        (f64::from(ph) / (70.0 * f64::from(unit))).max(2.0),
    );
    for v in yt {
        let py = bottom - ((v - spec.y.min) / (spec.y.max - spec.y.min) * f64::from(ph)).round() as i32;
        cv.rect(left - tick, py, left, py + 1, INK);
        cv.text(
            &format!("{v:.yd$}"),
            (left - tick - 3) as f32,
            py as f32 + 0.35 * small,
            small,
            1.0,
            INK,
        );
    }
    cv.text(
        &spec.x.label(),
        (left + pw / 2) as f32,
        bottom as f32 + tick as f32 + 2.6 * small,
        small * 1.1,
        0.5,
        INK,
    );
    cv.text_up(
        &spec.y.label(),
        left as f32 - 4.2 * small,
        (top + ph / 2) as f32,
        small * 1.1,
        INK,
    );

    // Legend: the colour bar of swing-up time, then swatches.
    let lx = right + (28.0 * unit) as i32;
    let bar_w = (18.0 * unit) as i32;
    let bar_top = top + (24.0 * unit) as i32;
    let bar_bottom = top + ph * 55 / 100;
    cv.text(
        "swing-up time (s)",
        lx as f32,
        top as f32 + 10.0 * unit,
        small,
        0.0,
        INK,
    );
    let bar_h = (bar_bottom - bar_top).max(1);
    for py in bar_top..bar_bottom {
        let s = f64::from(bar_bottom - 1 - py) / f64::from((bar_h - 1).max(1));
        cv.rect(lx, py, lx + bar_w, py + 1, time_colour(s));
    }
    cv.frame(lx, bar_top, lx + bar_w, bar_bottom, INK);
    let (tt, td) = ticks(0.0, spec.duration, 5.0);
    for v in tt {
        let py = bar_bottom - (v / spec.duration * f64::from(bar_h)).round() as i32;
        cv.rect(lx + bar_w, py, lx + bar_w + tick, py + 1, INK);
        cv.text(
            &format!("{v:.td$}"),
            (lx + bar_w + tick + 4) as f32,
            py as f32 + 0.35 * small,
            small,
            0.0,
            INK,
        );
    }
    let sw = (14.0 * unit) as i32;
    let mut sy = bar_bottom + (22.0 * unit) as i32;
    let counts = map.counts();
    for (colour, label) in [
        (NEVER, format!("never ({})", counts.never)),
        (DIVERGED, format!("diverged ({})", counts.diverged)),
        (LOST, format!("caught, lost ({})", counts.lost)),
    ] {
        cv.rect(lx, sy, lx + sw, sy + sw, colour);
        cv.frame(lx, sy, lx + sw, sy + sw, GRID_INK);
        cv.text(
            &label,
            (lx + sw + 6) as f32,
            sy as f32 + 0.8 * sw as f32,
            small,
            0.0,
            INK,
        );
        sy += sw + (10.0 * unit) as i32;
    }
    if let Some((_, label)) = &overlay {
        // A hatched swatch edged by the line, as on the map.
        let mid = sy + sw / 2;
        cv.rect(lx, sy, lx + sw, sy + sw, NEVER);
        let pitch = (9.0 * unit).round().max(4.0) as i32;
        for y in sy..sy + sw {
            for x in lx..lx + sw {
                if (x + y).rem_euclid(pitch) == 0 {
                    cv.blend(x, y, BACKGROUND, 0.55);
                }
            }
        }
        cv.rect(lx, sy + sw - 3, lx + sw, sy + sw, BACKGROUND);
        cv.rect(lx, sy + sw - 2, lx + sw, sy + sw - 1, INK);
        cv.frame(lx, sy, lx + sw, sy + sw, GRID_INK);
        // The first line beside the swatch, the formula below it.
        let mut ty = mid as f32 + 0.35 * small;
        for (i, line) in label.iter().enumerate() {
            let x = if i == 0 { (lx + sw + 6) as f32 } else { lx as f32 };
            cv.text(line, x, ty, small, 0.0, INK);
            ty += 1.35 * small;
        }
        cv.text("holds on the hatched side", lx as f32, ty, small * 0.9, 0.0, GRID_INK);
    }
    (cv.px, w, h)
}
