//! The collision part of UniAD's planning metric (OpenDriveLab/UniAD,
//! `planning_head_plugin/planning_metrics.py`), reproduced cell for cell so that collision
//! rates are comparable with published tables.
//!
//! The BEV grid is 200 x 200 cells of 0.5 m covering [-50, 50) m on both axes; a grid is
//! indexed `[row][col]`, the row from the forward coordinate y and the column from the
//! lateral coordinate x (UniAD's `gen_dx_bx([-50, 50, 0.5], ...)`: cell centres start at
//! -49.75 m). Per future step UniAD scores:
//! - `obj_col`: the cell of the plan's waypoint is occupied;
//! - `obj_box_col`: any cell of the ego box is occupied. The ego box is the axis-aligned
//!   4.084 m x 1.85 m rectangle shifted 0.5 m forward, rasterised once with
//!   `skimage.draw.polygon` (32 cells) and translated by the waypoint; cells are clipped to
//!   the grid edge rather than dropped;
//! - a step where the ground-truth trajectory's own box collides is excluded from both.
//!
//! The occupancy is UniAD's label (`occflow_label.py`): each agent box drawn with
//! `cv2.fillPoly` ([`BevOccupancy::fill_box`]), vehicle classes only by default
//! (`only_vehicle=True`: car, truck, bus, trailer, construction vehicle, bicycle,
//! motorcycle), and an agent only in the steps where it is annotated
//! ([`OccupancyForecast`]); choosing the agents is the caller's part.

mod fill_poly;

use super::check::AgentForecast;
use super::footprint::EgoFootprint;
use super::obb::OrientedBox;
use crate::geom::Vec2;
use crate::trajectory::Trajectory;

/// Cells per side of the BEV grid.
pub const BEV_CELLS: usize = 200;
/// Cell size, metres.
pub const BEV_RESOLUTION_M: f32 = 0.5;
/// Centre of cell 0 on both axes, metres (`bound + resolution / 2`).
pub const BEV_FIRST_CENTER_M: f32 = -49.75;
const WORDS: usize = BEV_CELLS * BEV_CELLS / 32;
const LAST: i64 = BEV_CELLS as i64 - 1;

/// A 200 x 200 occupancy bitmap (5,000 bytes).
#[derive(Clone, PartialEq, Eq)]
pub struct BevOccupancy {
    words: [u32; WORDS],
}

impl core::fmt::Debug for BevOccupancy {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "BevOccupancy({} cells set)", self.count())
    }
}

impl Default for BevOccupancy {
    fn default() -> Self {
        Self::new()
    }
}

impl BevOccupancy {
    /// An empty grid.
    pub const fn new() -> Self {
        BevOccupancy { words: [0; WORDS] }
    }

    /// Empties the grid.
    pub fn clear(&mut self) {
        self.words = [0; WORDS];
    }

    fn slot(row: usize, col: usize) -> Option<(usize, u32)> {
        (row < BEV_CELLS && col < BEV_CELLS).then(|| {
            let i = row * BEV_CELLS + col;
            (i / 32, 1u32 << (i % 32))
        })
    }

    /// Whether cell `[row][col]` is occupied (false outside the grid).
    pub fn get(&self, row: usize, col: usize) -> bool {
        Self::slot(row, col)
            .and_then(|(w, bit)| self.words.get(w).map(|v| v & bit != 0))
            .unwrap_or(false)
    }

    /// Marks cell `[row][col]` (ignored outside the grid).
    pub fn set(&mut self, row: usize, col: usize) {
        if let Some((w, bit)) = Self::slot(row, col) {
            if let Some(v) = self.words.get_mut(w) {
                *v |= bit;
            }
        }
    }

    /// Number of occupied cells.
    pub fn count(&self) -> u32 {
        self.words.iter().map(|w| w.count_ones()).sum()
    }

    /// Rasterises an agent box the way UniAD's occupancy labels are drawn
    /// (`occflow_label.py`, `GenerateOccFlowLabels.__call__`): corners map to the nearest
    /// grid index (`np.round((p - start + res / 2) / res)`, halves to even) and the
    /// polygon of those indices is drawn with `cv2.fillPoly` (see [`fill_poly`]): its
    /// interior and its 8-connected outline.
    pub fn fill_box(&mut self, b: &OrientedBox) {
        let poly = uniad_polygon(b).map(|p| fill_poly::Pixel {
            x: grid_index(p.x),
            y: grid_index(p.y),
        });
        fill_poly::fill_polygon(self, &poly);
    }
}

/// A box's corners in the order UniAD hands them to `cv2.fillPoly`: mmdet3d's bottom
/// corners 0, 3, 7, 4 (rear right, rear left, front left, front right). The cells do not
/// depend on the order except where an edge is clipped at the grid's border.
pub fn uniad_polygon(b: &OrientedBox) -> [Vec2; 4] {
    // Ours run rear right, front right, front left, rear left.
    let c = b.corners();
    [c[0], c[3], c[2], c[1]]
}

/// Nearest grid index of a coordinate, in UniAD's float32 arithmetic.
fn grid_index(v: f32) -> i64 {
    let t = (v - BEV_FIRST_CENTER_M + 0.5 * BEV_RESOLUTION_M) / BEV_RESOLUTION_M;
    // rintf rounds halves to even, as numpy's round does; the cast saturates, and the
    // filler clamps far-away vertices anyway.
    libm::rintf(t) as i64
}

/// One agent in UniAD's occupancy: its box at each future step where it is annotated.
/// UniAD draws an agent only in the frames that have it, so a step without a box leaves
/// no trace (unlike the oriented-box check, which holds a vanished agent at its last box).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct OccupancyForecast<const N: usize> {
    /// Box at step `i`, or `None` where the agent is absent.
    pub boxes: [Option<OrientedBox>; N],
}

impl<const N: usize> From<&AgentForecast<N>> for OccupancyForecast<N> {
    fn from(f: &AgentForecast<N>) -> Self {
        OccupancyForecast {
            boxes: f.boxes.map(Some),
        }
    }
}

/// Fills one grid per step with every agent's box at that step.
pub fn rasterize_forecasts<const N: usize>(
    agents: &[AgentForecast<N>],
    grids: &mut [BevOccupancy; N],
) {
    for (step, grid) in grids.iter_mut().enumerate() {
        grid.clear();
        for a in agents {
            if let Some(b) = a.boxes.get(step) {
                grid.fill_box(b);
            }
        }
    }
}

/// Fills one grid per step with the boxes of the agents present at that step.
pub fn rasterize_occupancy<const N: usize>(
    agents: &[OccupancyForecast<N>],
    grids: &mut [BevOccupancy; N],
) {
    for (step, grid) in grids.iter_mut().enumerate() {
        grid.clear();
        for b in agents
            .iter()
            .filter_map(|a| a.boxes.get(step).copied().flatten())
        {
            grid.fill_box(&b);
        }
    }
}

/// The cell of a waypoint for `obj_col`: `((v - (-49.75)) / 0.5).long()` in float32,
/// truncated toward zero, `None` outside the grid.
pub fn point_cell(p: Vec2) -> Option<(usize, usize)> {
    let index = |v: f32| -> Option<usize> {
        let t = (v - BEV_FIRST_CENTER_M) / BEV_RESOLUTION_M;
        let i = t as i64; // truncation toward zero, like torch's .long()
        (0..BEV_CELLS as i64).contains(&i).then_some(i as usize)
    };
    Some((index(p.y)?, index(p.x)?))
}

/// The rasterised ego box of UniAD's metric: the cell offsets it covers, as a rectangle of
/// rows (from y) and columns (from x), before translation by a waypoint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct UniadEgoBox {
    /// First and last row offset (inclusive).
    pub rows: (i64, i64),
    /// First and last column offset (inclusive).
    pub cols: (i64, i64),
}

/// UniAD's ego box (`PlanningMetric.__init__`: `self.W = 1.85`, `self.H = 4.084`, and
/// `evaluate_single_coll` shifts it 0.5 m forward), metres.
pub const UNIAD_EGO_LENGTH_M: f64 = 4.084;
/// Width of UniAD's ego box, metres.
pub const UNIAD_EGO_WIDTH_M: f64 = 1.85;
/// Forward shift of UniAD's ego box centre, metres.
pub const UNIAD_EGO_OFFSET_M: f64 = 0.5;

impl UniadEgoBox {
    /// The box UniAD's metric uses, whatever the vehicle: 4.084 m x 1.85 m, 0.5 m ahead
    /// (32 cells).
    pub fn uniad() -> UniadEgoBox {
        Self::from_extent(UNIAD_EGO_LENGTH_M, UNIAD_EGO_WIDTH_M, UNIAD_EGO_OFFSET_M)
    }

    /// The same construction for another footprint (a study of other vehicles; UniAD's own
    /// figures use [`UniadEgoBox::uniad`]).
    pub fn from_footprint(f: &EgoFootprint) -> UniadEgoBox {
        Self::from_extent(
            f64::from(f.length),
            f64::from(f.width),
            f64::from(f.center_offset),
        )
    }

    /// Rasterises the axis-aligned rectangle like `skimage.draw.polygon` on the vertex list
    /// UniAD builds, in float64 as numpy does. scikit-image's point-in-polygon test
    /// (`_shared/geometry.pxi`, O'Rourke's crossing test) reports points on an edge or a
    /// vertex as inside, so a rectangle keeps the integer rows `lo <= r <= hi` (vertex
    /// coordinates in cells), and likewise columns; `_polygon` starts its candidates at
    /// `int(max(0, min))`, so negative cells never count.
    fn from_extent(length: f64, width: f64, offset: f64) -> UniadEgoBox {
        let to_cells = |v: f64| (v - f64::from(BEV_FIRST_CENTER_M)) / f64::from(BEV_RESOLUTION_M);
        let (half_l, half_w) = (length / 2.0, width / 2.0);
        let span = |lo: f64, hi: f64| {
            let first = libm::ceil(to_cells(lo)).max(0.0) as i64;
            let last = libm::floor(to_cells(hi)) as i64;
            (first, last)
        };
        UniadEgoBox {
            rows: span(-half_l + offset, half_l + offset),
            cols: span(-half_w, half_w),
        }
    }

    /// Number of cells (32 for the nuScenes footprint).
    pub fn cell_count(&self) -> i64 {
        (self.rows.1 - self.rows.0 + 1).max(0) * (self.cols.1 - self.cols.0 + 1).max(0)
    }

    /// Whether the box translated to waypoint `p` covers an occupied cell. Cells are
    /// `clip(int(2 y + r))`, `clip(int(2 x + c))`: off-grid cells clamp to the edge.
    pub fn collides(&self, p: Vec2, grid: &BevOccupancy) -> bool {
        // floor(2v) + k equals clip(trunc(2v + k)) after clipping for integer k (both are
        // <= 0 whenever 2v + k < 0), and 2v is exact in f32.
        let base_r = libm::floorf(p.y / BEV_RESOLUTION_M) as i64;
        let base_c = libm::floorf(p.x / BEV_RESOLUTION_M) as i64;
        let clip = |v: i64| v.clamp(0, LAST) as usize;
        (self.rows.0..=self.rows.1).any(|r| {
            (self.cols.0..=self.cols.1).any(|c| grid.get(clip(base_r + r), clip(base_c + c)))
        })
    }
}

/// UniAD's per-step collision flags for one frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct UniadCollisions<const N: usize> {
    /// The plan's waypoint cell is occupied (`obj_col`), excluded steps false.
    pub point: [bool; N],
    /// The plan's ego box hits an occupied cell (`obj_box_col`), excluded steps false.
    pub boxed: [bool; N],
    /// The ground truth's own box collides: the step is excluded.
    pub excluded: [bool; N],
}

/// Scores a plan against the ground truth and per-step occupancy as UniAD does.
pub fn uniad_collisions<const N: usize>(
    plan: &Trajectory<N>,
    truth: &Trajectory<N>,
    grids: &[BevOccupancy; N],
    ego: &UniadEgoBox,
) -> UniadCollisions<N> {
    let mut out = UniadCollisions {
        point: [false; N],
        boxed: [false; N],
        excluded: [false; N],
    };
    for (t, grid) in grids.iter().enumerate() {
        let (Some(p), Some(g)) = (plan.points().get(t), truth.points().get(t)) else {
            continue;
        };
        let excluded = ego.collides(*g, grid);
        let point = point_cell(*p).is_some_and(|(r, c)| grid.get(r, c));
        let boxed = ego.collides(*p, grid);
        if let (Some(e), Some(pt), Some(bx)) = (
            out.excluded.get_mut(t),
            out.point.get_mut(t),
            out.boxed.get_mut(t),
        ) {
            *e = excluded;
            *pt = point && !excluded;
            *bx = boxed && !excluded;
        }
    }
    out
}

#[cfg(test)]
mod tests;
