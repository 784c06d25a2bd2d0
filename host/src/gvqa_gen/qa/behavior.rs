//! Behaviour (B): the DriveLM sentence of the bins of the ego's stored future trajectory.

use super::node;
use crate::dataset::Stage;
use crate::gvqa_gen::graph::Node;
use crate::gvqa_gen::view::FrameView;

/// The behaviour question, exactly as DriveLM asks it.
pub const BEHAVIOR_QUESTION: &str = "Predict the behavior of the ego vehicle.";

pub(super) fn add(v: &FrameView, out: &mut Vec<Node>) {
    out.push(node(
        Stage::Behavior,
        7,
        0,
        BEHAVIOR_QUESTION,
        v.behavior.sentence().as_str(),
        vec![],
    ));
}
