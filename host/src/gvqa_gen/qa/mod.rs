//! Sentence templates that turn the privileged view of a key frame into the QA nodes of the
//! four DriveLM stages. The wording follows DriveLM-CARLA's generator (road layout, lights,
//! stop signs, per-vehicle questions, the braking question) and DriveLM-nuScenes for the
//! object-level questions the challenge tools select (moving status, "what actions could
//! the ego vehicle take", "safe actions", the behaviour question).

mod behavior;
mod facts;
mod perception;
mod planning;
mod prediction;

pub use facts::{ObjectFacts, Relation};

use super::graph::Node;
use super::objects::Object;
use super::view::FrameView;
use crate::dataset::Stage;

/// Builds every QA node of a frame.
pub fn nodes(v: &FrameView, objects: &[Object]) -> Vec<Node> {
    let facts: Vec<ObjectFacts> = objects.iter().map(|o| ObjectFacts::of(v, o)).collect();
    let mut out = Vec::with_capacity(64);
    perception::add(v, objects, &facts, &mut out);
    prediction::add(v, objects, &facts, &mut out);
    planning::add(v, objects, &facts, &mut out);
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

/// "1 lane" / "2 lanes".
fn count(n: usize, one: &str, many: &str) -> String {
    if n == 1 {
        format!("{n} {one}")
    } else {
        format!("{n} {many}")
    }
}

/// The route command as a clause: "turns left at the next intersection".
fn command_clause(v: &FrameView) -> &'static str {
    use crate::sim::route::Command;
    match v.command {
        Command::Left => "turns left at the next intersection",
        Command::Right => "turns right at the next intersection",
        Command::Straight => "goes straight at the next intersection",
        Command::Follow => match v.lane.and_then(|l| l.changing_to.map(|t| t < l.index)) {
            Some(true) => "does a lane change to the left",
            Some(false) => "does a lane change to the right",
            None => "follows the road",
        },
    }
}
