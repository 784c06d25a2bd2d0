//! The inputs of UniAD's planning metric as a file (`eval-motion --uniad-frames`), so that a
//! port of UniAD's own code can recompute the grid columns from exactly what the project
//! scored: every agent with its class and, per future step, its box corners (float32, in
//! the order `cv2.fillPoly` receives them) or `null` where it is absent; the ground truth;
//! and each table row's plans with the figures the project reported. The port applies
//! UniAD's class filter and rasterisation itself.

use super::evaluate::Row;
use super::sample::MotionSample;
use drivelm_core::collision::uniad::uniad_polygon;
use drivelm_core::collision::OrientedBox;
use drivelm_core::{Trajectory, HORIZON};
use serde::Serialize;
use std::path::Path;

/// One agent: class and corners per step.
#[derive(Debug, Serialize)]
pub struct AgentCorners {
    /// nuScenes-style class name (`None`: an `analyze` agent without one, a vehicle).
    pub class: Option<String>,
    /// Per step, the four corners `[x, y]` or `None` where the agent is absent.
    pub corners: Vec<Option<[[f32; 2]; 4]>>,
}

/// One key frame.
#[derive(Debug, Serialize)]
pub struct FrameInputs {
    /// `scene_frame`.
    pub id: String,
    /// Ground-truth waypoints.
    pub truth: Vec<[f32; 2]>,
    /// Every annotated agent.
    pub agents: Vec<AgentCorners>,
}

/// One table row: its plans and the UniAD figures the project reported for them.
#[derive(Debug, Serialize)]
pub struct RowInputs {
    /// Method.
    pub method: String,
    /// Context (`B*`, `none`, `-`).
    pub context: String,
    /// One plan per frame, in frame order.
    pub plans: Vec<Vec<[f32; 2]>>,
    /// Reported `obj_col` at 1 / 2 / 3 s.
    pub uniad_point: Option<[f64; 3]>,
    /// Reported `obj_box_col` at 1 / 2 / 3 s.
    pub uniad_box: Option<[f64; 3]>,
    /// How those were read (`uniad` or `stp3`).
    pub averaging: &'static str,
}

/// The ego box of UniAD's metric: length, width and forward offset, metres.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct EgoBoxSize {
    /// Length, metres.
    pub length: f64,
    /// Width, metres.
    pub width: f64,
    /// Forward shift of its centre, metres.
    pub offset: f64,
}

impl EgoBoxSize {
    /// UniAD's own (4.084 m x 1.85 m, 0.5 m ahead).
    pub const UNIAD: EgoBoxSize = EgoBoxSize {
        length: drivelm_core::collision::uniad::UNIAD_EGO_LENGTH_M,
        width: drivelm_core::collision::uniad::UNIAD_EGO_WIDTH_M,
        offset: drivelm_core::collision::uniad::UNIAD_EGO_OFFSET_M,
    };
}

/// One split's inputs.
#[derive(Debug, Serialize)]
pub struct SplitInputs {
    /// Split name.
    pub split: String,
    /// The ego box the grid column used.
    pub ego_box: EgoBoxSize,
    /// Frames, in the order of every row's plans.
    pub frames: Vec<FrameInputs>,
    /// Rows of the table.
    pub rows: Vec<RowInputs>,
}

/// A box's corners in `cv2.fillPoly` order.
pub fn corners(b: &OrientedBox) -> [[f32; 2]; 4] {
    uniad_polygon(b).map(|p| [p.x, p.y])
}

/// A trajectory's waypoints as pairs.
pub fn points(t: &Trajectory<HORIZON>) -> Vec<[f32; 2]> {
    t.points().iter().map(|p| [p.x, p.y]).collect()
}

/// Collects a split's inputs.
pub fn split(name: &str, samples: &[MotionSample], rows: &[Row]) -> SplitInputs {
    let frames = samples
        .iter()
        .map(|s| FrameInputs {
            id: s.id.clone(),
            truth: points(&s.future),
            agents: s
                .annotated
                .iter()
                .map(|a| AgentCorners {
                    class: Some(a.class.clone()),
                    corners: a
                        .boxes
                        .boxes
                        .iter()
                        .map(|b| b.as_ref().map(corners))
                        .collect(),
                })
                .collect(),
        })
        .collect();
    let rows = rows
        .iter()
        .map(|r| RowInputs {
            method: r.method.clone(),
            context: r.context.clone(),
            plans: r.plans.iter().map(points).collect(),
            uniad_point: r.planning.uniad_point,
            uniad_box: r.planning.uniad_box,
            averaging: r.planning.averaging.name(),
        })
        .collect();
    SplitInputs {
        split: name.to_string(),
        ego_box: EgoBoxSize::UNIAD,
        frames,
        rows,
    }
}

/// Writes the splits' inputs as JSON (atomically).
pub fn write(path: &Path, splits: &[SplitInputs]) -> anyhow::Result<()> {
    crate::atomic::write_atomic(path, |w| Ok(serde_json::to_writer(w, splits)?))
}
