//! Sentence templates that turn the privileged view of a key frame into the QA nodes of the
//! four DriveLM stages. The wording follows DriveLM-CARLA's generator (road layout, lights,
//! stop signs, per-vehicle questions, the braking question) and DriveLM-nuScenes for the
//! object-level questions the challenge tools select (moving status, "what actions could
//! the ego vehicle take", "safe actions", the behaviour question).

mod behavior;
pub mod carla;
mod facts;
mod perception;
mod planning;
mod prediction;

pub use facts::{ObjectFacts, Relation, STANDING_SPEED};

use super::graph::Node;
use super::objects::{Object, ObjectKind};
use super::view::FrameView;
use crate::dataset::Stage;

/// Builds every QA node of a frame.
pub fn nodes(v: &FrameView, objects: &[Object]) -> Vec<Node> {
    // DriveLM-CARLA names the junction among the important objects but asks nothing
    // per junction: the per-object questions are about the others.
    let subjects: Vec<Object> = objects
        .iter()
        .filter(|o| !matches!(o.kind, ObjectKind::Junction))
        .cloned()
        .collect();
    let facts: Vec<ObjectFacts> = subjects.iter().map(|o| ObjectFacts::of(v, o)).collect();
    let mut out = Vec::with_capacity(64);
    perception::add(v, objects, &subjects, &facts, &mut out);
    prediction::add(v, &subjects, &facts, &mut out);
    planning::add(v, &subjects, &facts, &mut out);
    behavior::add(v, &mut out);
    out
}

fn node(
    stage: Stage,
    chain: u8,
    layer: u8,
    q: impl Into<String>,
    a: impl Into<String>,
    tags: Vec<String>,
) -> Node {
    Node {
        stage,
        chain,
        layer,
        q: q.into(),
        a: a.into(),
        tags,
    }
}

/// The route command in the official generator's terms.
fn route_command(v: &FrameView) -> carla::RouteCommand {
    use crate::sim::route::Command;
    use carla::{RouteCommand, Side};
    match v.command {
        Command::Left => RouteCommand::Left,
        Command::Right => RouteCommand::Right,
        Command::Straight => RouteCommand::Straight,
        Command::Follow => match v.lane.and_then(|l| l.changing_to.map(|t| (t, l))) {
            Some((t, l)) => {
                let side = if t < l.index { Side::Left } else { Side::Right };
                RouteCommand::LaneChange(side, l.changing_in.unwrap_or(0.0))
            }
            None => RouteCommand::Follow,
        },
    }
}

/// The ego's lane-change permissions: our markings are broken between the lanes of one
/// direction and solid at the centre line and the road edge.
fn lane_setting(v: &FrameView) -> Option<carla::LaneSetting> {
    v.lane.map(|l| carla::LaneSetting {
        change: carla::LaneChange {
            left: l.index > 0,
            right: l.index + 1 < l.same,
        },
        same: l.same,
        parking_right: l.parking_right,
    })
}
