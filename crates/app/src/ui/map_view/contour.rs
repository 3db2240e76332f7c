//! The zero line of a function on a rectangle, and hatching where it is positive: how
//! a map draws the theory's boundary. Plain geometry in the map's own coordinates.

use std::collections::HashMap;

/// Hatch lines across the rectangle (along u + v = const, u and v its coordinates
/// scaled to 0..1), and samples along each.
const HATCH_LINES: usize = 48;
const HATCH_SAMPLES: usize = 256;

/// A piece of the zero line inside one sample cell: its two ends, each on an edge of
/// the cell, named by a number the two cells beside that edge share.
type Piece = [(usize, [f64; 2]); 2];

/// The zero line of `f` over the rectangle `x` by `y`, as polylines (a closed one ends
/// where it starts): marching squares on `n` x `n` cells, each crossing placed by
/// linear interpolation along its edge.
pub(super) fn contour(f: &dyn Fn(f64, f64) -> f64, x: [f64; 2], y: [f64; 2], n: usize) -> Vec<Vec<[f64; 2]>> {
    let px = |i: usize| x[0] + (x[1] - x[0]) * i as f64 / n as f64;
    let py = |j: usize| y[0] + (y[1] - y[0]) * j as f64 / n as f64;
    let values: Vec<f64> = (0..=n)
        .flat_map(|j| (0..=n).map(move |i| (i, j)))
        .map(|(i, j)| f(px(i), py(j)))
        .collect();
    let at = |(i, j): (usize, usize)| values[j * (n + 1) + i];
    let inside = |v: f64| v > 0.0;
    // Horizontal edges (i, j)-(i+1, j) first, then vertical ones (i, j)-(i, j+1).
    let horizontal = |i: usize, j: usize| j * n + i;
    let vertical = |i: usize, j: usize| (n + 1) * n + j * (n + 1) + i;
    let crossing = |a: (usize, usize), b: (usize, usize)| {
        let (fa, fb) = (at(a), at(b));
        let t = if fa.is_finite() && fb.is_finite() && fa != fb {
            (fa / (fa - fb)).clamp(0.0, 1.0)
        } else {
            0.5
        };
        [px(a.0) + t * (px(b.0) - px(a.0)), py(a.1) + t * (py(b.1) - py(a.1))]
    };
    let mut pieces: Vec<Piece> = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let corners = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
            let sign = corners.map(|c| inside(at(c)));
            // Bottom, right, top, left: each edge's number and its two corners.
            let edges = [
                (horizontal(i, j), 0, 1),
                (vertical(i + 1, j), 1, 2),
                (horizontal(i, j + 1), 3, 2),
                (vertical(i, j), 0, 3),
            ];
            let end = |e: usize| {
                let (id, a, b) = edges[e];
                (id, crossing(corners[a], corners[b]))
            };
            let crossed: Vec<usize> = (0..4).filter(|&e| sign[edges[e].1] != sign[edges[e].2]).collect();
            match crossed[..] {
                [a, b] => pieces.push([end(a), end(b)]),
                [_, _, _, _] => {
                    // A saddle: the centre decides which corners the positive side joins.
                    let centre = inside(f(0.5 * (px(i) + px(i + 1)), 0.5 * (py(j) + py(j + 1))));
                    let pairs = if centre == sign[0] {
                        [[0, 1], [2, 3]]
                    } else {
                        [[3, 0], [1, 2]]
                    };
                    pieces.extend(pairs.map(|[a, b]| [end(a), end(b)]));
                }
                _ => {}
            }
        }
    }
    chain(&pieces)
}

/// Joins pieces that share an edge into polylines: first those that start at an edge
/// only one piece touches (the rectangle's border), then the loops that remain.
fn chain(pieces: &[Piece]) -> Vec<Vec<[f64; 2]>> {
    let mut by_edge: HashMap<usize, Vec<usize>> = HashMap::new();
    for (k, piece) in pieces.iter().enumerate() {
        for (edge, _) in piece {
            by_edge.entry(*edge).or_default().push(k);
        }
    }
    let touching = |edge: usize| by_edge.get(&edge).map_or(0, Vec::len);
    let open = (0..pieces.len()).filter(|&k| pieces[k].iter().any(|(e, _)| touching(*e) == 1));
    let order: Vec<usize> = open.chain(0..pieces.len()).collect();
    let mut used = vec![false; pieces.len()];
    let mut lines = Vec::new();
    for first in order {
        if used[first] {
            continue;
        }
        used[first] = true;
        let [a, b] = pieces[first];
        let (start, mut next) = if touching(a.0) == 1 { (a, b) } else { (b, a) };
        let mut line = vec![start.1];
        loop {
            line.push(next.1);
            let found = by_edge
                .get(&next.0)
                .and_then(|ks| ks.iter().copied().find(|&m| !used[m]));
            let Some(m) = found else {
                break;
            };
            used[m] = true;
            let [c, d] = pieces[m];
            next = if c.0 == next.0 { d } else { c };
        }
        lines.push(line);
    }
    lines
}

/// Hatching where `f > 0`: pieces of the lines u + v = k / HATCH_LINES (u, v the
/// rectangle's coordinates scaled to 0..1) on which `f` is positive.
pub(super) fn hatch(f: &dyn Fn(f64, f64) -> f64, x: [f64; 2], y: [f64; 2]) -> Vec<[[f64; 2]; 2]> {
    let point = |u: f64, v: f64| [x[0] + u * (x[1] - x[0]), y[0] + v * (y[1] - y[0])];
    let mut out = Vec::new();
    for k in 1..2 * HATCH_LINES {
        let c = k as f64 / HATCH_LINES as f64;
        // From (u0, c - u0) to (u1, c - u1), inside the unit square.
        let (u0, u1) = ((c - 1.0).max(0.0), c.min(1.0));
        let at = |t: f64| {
            let u = u0 + t * (u1 - u0);
            point(u, c - u)
        };
        let mut start = None;
        for s in 0..=HATCH_SAMPLES {
            let t = s as f64 / HATCH_SAMPLES as f64;
            let p = at(t);
            let holds = f(p[0], p[1]) > 0.0;
            match (holds, start) {
                (true, None) => start = Some(t),
                (false, Some(t0)) => {
                    out.push([at(t0), at(t)]);
                    start = None;
                }
                _ => {}
            }
        }
        if let Some(t0) = start {
            out.push([at(t0), at(1.0)]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_circle_is_one_closed_line_on_the_circle() {
        let f = |x: f64, y: f64| 1.0 - (x * x + y * y);
        let lines = contour(&f, [-2.0, 2.0], [-2.0, 2.0], 64);
        assert_eq!(lines.len(), 1, "{} lines", lines.len());
        let line = &lines[0];
        assert_eq!(line.first(), line.last(), "a closed loop");
        // 4 / 64 per cell: linear interpolation is within a small part of a cell.
        for p in line {
            let r = (p[0] * p[0] + p[1] * p[1]).sqrt();
            assert!((r - 1.0).abs() < 5e-3, "r = {r}");
        }
        // Around the whole circle, not half of it.
        let angles: Vec<f64> = line.iter().map(|p| p[1].atan2(p[0])).collect();
        assert!(angles.iter().any(|&a| a > 3.0) && angles.iter().any(|&a| a < -3.0));
        assert!(angles.iter().any(|&a| a.abs() < 0.1));
    }

    #[test]
    fn a_straight_boundary_is_one_line_from_edge_to_edge() {
        // kD / kE = 0.192 on a gain map: kd = 0.192 ke.
        let f = |ke: f64, kd: f64| kd / ke - 0.192;
        let lines = contour(&f, [1.0, 40.0], [0.1, 2.0], 100);
        assert_eq!(lines.len(), 1);
        // Within half a cell (0.019 in kd) of the line: the crossings are interpolated
        // linearly, and kd / ke is not linear in ke.
        for p in &lines[0] {
            assert!((p[1] - 0.192 * p[0]).abs() < 0.01, "{p:?}");
        }
        // From the left edge (ke = 1, kd = 0.192) to the top (kd = 2, ke = 10.42).
        let mut ends = [lines[0][0], lines[0][lines[0].len() - 1]];
        ends.sort_by(|a, b| a[1].total_cmp(&b[1]));
        assert!(
            (ends[0][0] - 1.0).abs() < 1e-9 && (ends[0][1] - 0.192).abs() < 1e-3,
            "{ends:?}"
        );
        assert!(
            (ends[1][1] - 2.0).abs() < 1e-9 && (ends[1][0] - 2.0 / 0.192).abs() < 0.05,
            "{ends:?}"
        );
    }

    #[test]
    fn a_saddle_keeps_the_two_branches_apart() {
        // x y = 0.01: two branches, in the first and third quadrants; an odd grid puts
        // the origin inside a cell whose corners alternate in sign.
        let f = |x: f64, y: f64| x * y - 0.01;
        let lines = contour(&f, [-1.0, 1.0], [-1.0, 1.0], 9);
        assert_eq!(lines.len(), 2);
        for line in &lines {
            let quadrant = line[0][0].signum();
            assert!(
                line.iter()
                    .all(|p| p[0].signum() == quadrant && p[1].signum() == quadrant),
                "{line:?}"
            );
        }
    }

    #[test]
    fn hatching_lies_only_where_the_condition_holds() {
        let f = |x: f64, _y: f64| 0.3 - x;
        let lines = hatch(&f, [0.0, 1.0], [0.0, 1.0]);
        assert!(!lines.is_empty());
        for [a, b] in lines {
            for p in [a, b] {
                assert!(p[0] <= 0.3 + 1.5 / HATCH_SAMPLES as f64, "{p:?}");
            }
        }
    }
}
