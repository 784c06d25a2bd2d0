//! `cv2.fillPoly` as UniAD's occupancy labels call it (one polygon, line type 8, shift 0,
//! no offset), reproduced pixel for pixel on the 200 x 200 grid, as OpenCV up to 4.10 draws
//! it: the versions UniAD's published figures were computed with (checked against
//! opencv-python-headless 4.10.0.84 by `tests/reference/uniad_reference.py`).
//!
//! OpenCV (`modules/imgproc/src/drawing.cpp`) fills a polygon in two passes, and both
//! matter for which cells a rotated box covers:
//! - `CollectPolyEdges` first draws every edge with `Line`, an 8-connected Bresenham walk
//!   (`LineIterator`, left to right, endpoints clipped to the image by `clipLine`). Those
//!   outline pixels are set even where their centres lie outside the polygon: this is why a
//!   box rotated a little covers more cells than its area.
//! - `FillEdgeCollection` then scans rows: each non-horizontal edge is active on rows
//!   `y0 <= y < y1`, its x in 16.16 fixed point starting half a pixel right of the vertex and
//!   stepping by a truncated `dx`; on each row the sorted x's pair up and the span
//!   `[floor(left), floor(right)]` is filled (even-odd rule), so each end rounds half up.
//!   An edge that leaves the image is re-based on its clipped endpoints (without the half
//!   pixel).
//!
//! OpenCV 4.11 (January 2025) and later changed the second pass (edges start on the vertex,
//! spans are `[ceil(left), floor(right)]`); on random boxes about one step in a thousand
//! then flags differently (measured with 4.11, 4.12, 4.14 and 5.1), so the version is part
//! of the metric's definition.
//!
//! All arithmetic is integer (the clip's quotient goes through `f64` as OpenCV's does), so
//! the result is the same on every target.

use super::{BevOccupancy, BEV_CELLS};

/// OpenCV's fixed-point shift for polygon edges (`XY_SHIFT` in drawing.cpp).
const XY_SHIFT: u32 = 16;
/// Half a pixel in that fixed point (`XY_ONE >> 1`): where OpenCV 4 starts an edge.
const XY_HALF: i64 = 1 << (XY_SHIFT - 1);
/// Image side, pixels.
const SIDE: i64 = BEV_CELLS as i64;
/// Vertex coordinates are clamped to this many cells (500 km) so that no product below can
/// overflow; a box reaching that far covers the grid identically either way.
pub(super) const COORD_LIMIT: i64 = 1 << 20;

/// A pixel position (column x, row y).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Pixel {
    pub x: i64,
    pub y: i64,
}

fn outside(p: Pixel) -> bool {
    !(0..SIDE).contains(&p.x) || !(0..SIDE).contains(&p.y)
}

/// `clipLine(Size2l, Point2l&, Point2l&)`: Cohen-Sutherland against the image, moving the
/// endpoints in place (also when it then reports the segment outside, as OpenCV does).
fn clip_line(p1: &mut Pixel, p2: &mut Pixel) -> bool {
    let last = SIDE - 1;
    let code = |p: &Pixel| {
        u8::from(p.x < 0)
            | u8::from(p.x > last) << 1
            | u8::from(p.y < 0) << 2
            | u8::from(p.y > last) << 3
    };
    // `(int64)((double)num * a / b)`: the product and quotient in double, truncated.
    let scaled = |num: i64, a: i64, b: i64| -> i64 {
        if b == 0 {
            return 0;
        }
        (num as f64 * a as f64 / b as f64) as i64
    };
    let (mut c1, mut c2) = (code(p1), code(p2));
    if c1 & c2 == 0 && (c1 | c2) != 0 {
        if c1 & 12 != 0 {
            let a = if c1 < 8 { 0 } else { last };
            p1.x += scaled(a - p1.y, p2.x - p1.x, p2.y - p1.y);
            p1.y = a;
            c1 = code(p1) & 3;
        }
        if c2 & 12 != 0 {
            let a = if c2 < 8 { 0 } else { last };
            p2.x += scaled(a - p2.y, p2.x - p1.x, p2.y - p1.y);
            p2.y = a;
            c2 = code(p2) & 3;
        }
        if c1 & c2 == 0 && (c1 | c2) != 0 {
            if c1 != 0 {
                let a = if c1 == 1 { 0 } else { last };
                p1.y += scaled(a - p1.x, p2.y - p1.y, p2.x - p1.x);
                p1.x = a;
                c1 = 0;
            }
            if c2 != 0 {
                let a = if c2 == 1 { 0 } else { last };
                p2.y += scaled(a - p2.x, p2.y - p1.y, p2.x - p1.x);
                p2.x = a;
                c2 = 0;
            }
        }
    }
    (c1 | c2) == 0
}

/// `Line(img, pt1, pt2, color, 8)`: the 8-connected Bresenham walk of `LineIterator`
/// (left to right; the major axis advances every pixel, the minor one when the error
/// goes negative).
fn draw_line(grid: &mut BevOccupancy, mut p1: Pixel, mut p2: Pixel) {
    if (outside(p1) || outside(p2)) && !clip_line(&mut p1, &mut p2) {
        return;
    }
    let (mut dx, mut dy) = (p2.x - p1.x, p2.y - p1.y);
    if dx < 0 {
        dx = -dx;
        dy = -dy;
        p1 = p2;
    }
    let (mut step_x, mut step_y) = (1i64, 1i64);
    if dy < 0 {
        dy = -dy;
        step_y = -1;
    }
    let vertical = dy > dx;
    if vertical {
        core::mem::swap(&mut dx, &mut dy);
        core::mem::swap(&mut step_x, &mut step_y);
    }
    // After the swap `step_x` belongs to the major axis and `step_y` to the minor one.
    let (major, minor) = if vertical {
        ((0, step_x), (step_y, 0))
    } else {
        ((step_x, 0), (0, step_y))
    };
    let mut err = dx - 2 * dy;
    let mut p = p1;
    for _ in 0..=dx {
        if let (Ok(r), Ok(c)) = (usize::try_from(p.y), usize::try_from(p.x)) {
            grid.set(r, c);
        }
        let take_minor = err < 0;
        err += -2 * dy + if take_minor { 2 * dx } else { 0 };
        p.x += major.0 + if take_minor { minor.0 } else { 0 };
        p.y += major.1 + if take_minor { minor.1 } else { 0 };
    }
}

/// One non-horizontal edge of `FillEdgeCollection`: rows `y0..y1`, x (16.16) at `y0`.
#[derive(Clone, Copy, Debug, Default)]
struct Edge {
    y0: i64,
    y1: i64,
    x: i64,
    dx: i64,
}

impl Edge {
    fn x_at(&self, y: i64) -> i64 {
        self.x + (y - self.y0) * self.dx
    }
}

/// `CollectPolyEdges` for the edge `a -> b`: draws its outline and returns its fill edge
/// (none when horizontal).
fn collect_edge(grid: &mut BevOccupancy, a: Pixel, b: Pixel) -> Option<Edge> {
    draw_line(grid, a, b);
    let (mut t0, mut t1) = (a, b);
    let (mut y0c, mut y1c) = (a.y, b.y);
    let (mut x0c, mut x1c) = ((a.x << XY_SHIFT) + XY_HALF, (b.x << XY_SHIFT) + XY_HALF);
    if outside(t0) || outside(t1) {
        // A clipped edge keeps its vertices without the half pixel, or takes the clipped
        // endpoints when the clip leaves it a vertical extent.
        clip_line(&mut t0, &mut t1);
        (x0c, x1c) = (a.x << XY_SHIFT, b.x << XY_SHIFT);
        if t0.y != t1.y {
            (y0c, y1c) = (t0.y, t1.y);
            (x0c, x1c) = (t0.x << XY_SHIFT, t1.x << XY_SHIFT);
        }
    }
    if a.y == b.y {
        return None;
    }
    let dx = (x1c - x0c).checked_div(y1c - y0c)?;
    Some(if a.y < b.y {
        Edge {
            y0: a.y,
            y1: b.y,
            x: x0c + (a.y - y0c) * dx,
            dx,
        }
    } else {
        Edge {
            y0: b.y,
            y1: a.y,
            x: x1c + (b.y - y1c) * dx,
            dx,
        }
    })
}

/// Fills the polygon `v` (pixel corners, in order) as `cv2.fillPoly(img, [v], 1)` does.
pub(super) fn fill_polygon<const V: usize>(grid: &mut BevOccupancy, v: &[Pixel; V]) {
    let v = v.map(|p| Pixel {
        x: p.x.clamp(-COORD_LIMIT, COORD_LIMIT),
        y: p.y.clamp(-COORD_LIMIT, COORD_LIMIT),
    });
    let mut edges = [Edge::default(); V];
    let mut total = 0;
    // Edge i runs from vertex i - 1 to vertex i, the first from the last vertex.
    let previous = v.iter().cycle().skip(V.saturating_sub(1));
    for (&a, &b) in previous.zip(v.iter()) {
        if let (Some(e), Some(slot)) = (collect_edge(grid, a, b), edges.get_mut(total)) {
            *slot = e;
            total += 1;
        }
    }
    fill_edges::<V>(grid, edges.get(..total).unwrap_or(&[]));
}

/// The first `n` values of `xs` in ascending order (selection sort: at most `V` values,
/// and no index that could panic).
fn sorted<const V: usize>(mut xs: [i64; V], n: usize) -> [i64; V] {
    let mut out = [i64::MAX; V];
    for slot in out.iter_mut().take(n) {
        if let Some((k, &m)) = xs.iter().enumerate().take(n).min_by_key(|(_, x)| **x) {
            *slot = m;
            if let Some(x) = xs.get_mut(k) {
                *x = i64::MAX;
            }
        }
    }
    out
}

/// `FillEdgeCollection`: the even-odd scanline fill of the collected edges.
fn fill_edges<const V: usize>(grid: &mut BevOccupancy, edges: &[Edge]) {
    if edges.len() < 2 {
        return;
    }
    let y_min = edges.iter().map(|e| e.y0).min().unwrap_or(0);
    let y_max = edges.iter().map(|e| e.y1).max().unwrap_or(0);
    let ends = edges.iter().flat_map(|e| [e.x, e.x_at(e.y1)]);
    let x_min = ends.clone().min().unwrap_or(0);
    let x_max = ends.max().unwrap_or(0);
    if y_max < 0 || y_min >= SIDE || x_max < 0 || x_min >= SIDE << XY_SHIFT {
        return;
    }
    // Rows above the image only advance the edges, so start at the first visible one.
    for y in y_min.max(0)..y_max.min(SIDE) {
        let mut xs = [i64::MAX; V];
        let mut n = 0;
        for e in edges.iter().filter(|e| e.y0 <= y && y < e.y1) {
            if let Some(slot) = xs.get_mut(n) {
                *slot = e.x_at(y);
                n += 1;
            }
        }
        let xs = sorted(xs, n);
        let mut it = xs.iter().take(n);
        while let (Some(&a), Some(&b)) = (it.next(), it.next()) {
            let left = a >> XY_SHIFT;
            let right = b >> XY_SHIFT;
            if left < SIDE && right >= 0 {
                for c in left.max(0)..=right.min(SIDE - 1) {
                    grid.set(y as usize, c as usize);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filled(v: [(i64, i64); 4]) -> BevOccupancy {
        let mut g = BevOccupancy::new();
        fill_polygon(&mut g, &v.map(|(x, y)| Pixel { x, y }));
        g
    }

    fn rows(
        g: &BevOccupancy,
        r: core::ops::Range<usize>,
        c: core::ops::Range<usize>,
    ) -> [[u8; 10]; 10] {
        let mut out = [[0u8; 10]; 10];
        for (i, row) in r.enumerate() {
            for (j, col) in c.clone().enumerate() {
                out[i][j] = u8::from(g.get(row, col));
            }
        }
        out
    }

    #[test]
    fn a_skewed_quad_matches_opencv() {
        // cv2.fillPoly(np.zeros((10, 10)), [[[1,1],[6,3],[5,7],[0,4]]], 1.0) with OpenCV
        // 4.10 (4.11 and later leave out (5, 6)).
        let g = filled([(1, 1), (6, 3), (5, 7), (0, 4)]);
        let want = [
            [0, 0, 0, 0, 0, 0, 0, 0, 0, 0],
            [0, 1, 1, 0, 0, 0, 0, 0, 0, 0],
            [0, 1, 1, 1, 1, 0, 0, 0, 0, 0],
            [1, 1, 1, 1, 1, 1, 1, 0, 0, 0],
            [1, 1, 1, 1, 1, 1, 1, 0, 0, 0],
            [0, 1, 1, 1, 1, 1, 1, 0, 0, 0],
            [0, 0, 0, 1, 1, 1, 0, 0, 0, 0],
            [0, 0, 0, 0, 0, 1, 0, 0, 0, 0],
            [0, 0, 0, 0, 0, 0, 0, 0, 0, 0],
            [0, 0, 0, 0, 0, 0, 0, 0, 0, 0],
        ];
        assert_eq!(rows(&g, 0..10, 0..10), want);
    }

    #[test]
    fn a_polygon_past_the_corner_is_clipped_not_wrapped() {
        let g = filled([(-5, -5), (3, -5), (3, 3), (-5, 3)]);
        assert_eq!(g.count(), 16);
        assert!(g.get(3, 3) && g.get(0, 0) && !g.get(4, 0));
        let far = filled([(-1_000_000_000, 5), (5, 5), (5, 6), (-1_000_000_000, 6)]);
        assert_eq!(far.count(), 12);
    }

    proptest::proptest! {
        /// Any quadrilateral, on or off the grid: the fill stays inside the vertices'
        /// bounding box, and every vertex on the grid is set (the outline starts and ends
        /// on the vertices).
        #[test]
        fn fill_stays_in_the_hull_box_and_covers_its_vertices(
            v in proptest::array::uniform4((-60i64..260, -60i64..260)),
        ) {
            let g = filled(v);
            let (x_lo, x_hi) = (v.iter().map(|p| p.0).min().unwrap(), v.iter().map(|p| p.0).max().unwrap());
            let (y_lo, y_hi) = (v.iter().map(|p| p.1).min().unwrap(), v.iter().map(|p| p.1).max().unwrap());
            for r in 0..BEV_CELLS {
                for c in 0..BEV_CELLS {
                    if g.get(r, c) {
                        let (x, y) = (c as i64, r as i64);
                        proptest::prop_assert!((x_lo..=x_hi).contains(&x) && (y_lo..=y_hi).contains(&y));
                    }
                }
            }
            for (x, y) in v {
                if (0..SIDE).contains(&x) && (0..SIDE).contains(&y) {
                    proptest::prop_assert!(g.get(y as usize, x as usize), "vertex ({}, {})", x, y);
                }
            }
        }
    }
}
