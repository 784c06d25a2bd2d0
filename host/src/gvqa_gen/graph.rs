//! The GVQA graph of a key frame, following DriveLM-CARLA (`add_qas_questions`): each QA is
//! a node `(chain, layer)` (`cluster`, `layer`), `con_down` lists the nodes it depends on
//! (closer to perception) and `con_up` the nodes that consume it, as `[chain, layer]` pairs
//! or `-1`. Chains: 0 important objects, 1 stop sign, 2 traffic light, 3 road layout,
//! 4 per object (told apart by `object_tags`), 5 pedestrians, 6 ego decision, 7 behaviour.
//! Links between per-object nodes join nodes of the same object only.

use crate::dataset::{Qa, Stage};
use serde_json::{json, Value};

/// A node id `(chain, layer)`.
pub type NodeId = (u8, u8);

/// Edges `down -> up` between node ids, from DriveLM-CARLA's link table plus the nodes
/// this generator adds (0,1), (0,2), (4,4)-(4,8), (6,1), (6,2), (7,0). Like DriveLM-CARLA,
/// two QAs hold (3,2) (same and opposite direction) and two (3,4) (left and right).
pub const EDGES: &[(NodeId, NodeId)] = &[
    ((3, 0), (1, 0)),
    ((3, 0), (2, 0)),
    ((3, 0), (3, 1)),
    ((3, 0), (3, 2)),
    ((3, 0), (3, 3)),
    ((3, 0), (4, 0)),
    ((3, 2), (3, 1)),
    ((3, 2), (3, 3)),
    ((3, 2), (3, 4)),
    ((3, 2), (3, 5)),
    ((3, 2), (3, 7)),
    ((3, 2), (4, 0)),
    ((3, 3), (3, 1)),
    ((3, 3), (3, 4)),
    ((3, 2), (3, 6)),
    ((3, 3), (3, 6)),
    ((3, 4), (3, 6)),
    ((3, 5), (3, 6)),
    ((3, 6), (6, 0)),
    ((3, 3), (3, 5)),
    ((3, 3), (4, 0)),
    ((3, 4), (3, 5)),
    ((3, 5), (6, 0)),
    ((3, 7), (6, 0)),
    ((3, 9), (3, 8)),
    ((3, 8), (6, 0)),
    ((1, 0), (1, 1)),
    ((1, 1), (6, 0)),
    ((2, 0), (2, 1)),
    ((2, 1), (2, 2)),
    ((2, 2), (6, 0)),
    ((3, 1), (4, 3)),
    ((0, 0), (4, 4)),
    ((0, 0), (4, 5)),
    ((0, 0), (0, 1)),
    ((4, 5), (4, 0)),
    ((4, 0), (4, 1)),
    ((4, 0), (4, 2)),
    ((4, 0), (4, 3)),
    ((4, 4), (4, 1)),
    ((4, 4), (4, 6)),
    ((4, 1), (4, 3)),
    ((4, 1), (4, 6)),
    ((4, 2), (4, 3)),
    ((4, 6), (4, 3)),
    ((4, 6), (4, 7)),
    ((4, 3), (4, 7)),
    ((4, 3), (4, 8)),
    ((4, 3), (6, 0)),
    ((4, 7), (0, 2)),
    ((4, 8), (6, 2)),
    ((0, 1), (0, 2)),
    ((0, 2), (6, 0)),
    ((5, 0), (6, 0)),
    ((6, 0), (6, 1)),
    ((6, 0), (6, 2)),
    ((6, 0), (7, 0)),
    ((6, 1), (7, 0)),
    ((6, 2), (7, 0)),
];

/// A QA before linking.
#[derive(Clone, Debug)]
pub struct Node {
    /// Stage.
    pub stage: Stage,
    /// Chain (`cluster`).
    pub chain: u8,
    /// Layer.
    pub layer: u8,
    /// Question.
    pub q: String,
    /// Answer.
    pub a: String,
    /// c-tags of the objects the node is about (one for per-object nodes).
    pub tags: Vec<String>,
}

fn per_object(n: &Node) -> bool {
    n.chain == 4
}

fn linked(down: &Node, up: &Node) -> bool {
    if !EDGES.contains(&((down.chain, down.layer), (up.chain, up.layer))) {
        return false;
    }
    // Two per-object nodes link only when they are about the same object.
    !(per_object(down) && per_object(up)) || down.tags == up.tags
}

fn links(ids: Vec<(u8, u8)>) -> Value {
    let mut ids = ids;
    ids.sort_unstable();
    ids.dedup();
    if ids.is_empty() {
        json!(-1)
    } else {
        Value::Array(ids.into_iter().map(|(c, l)| json!([c, l])).collect())
    }
}

/// Turns nodes into QAs with their links.
pub fn link(nodes: &[Node]) -> Vec<(Stage, Qa)> {
    nodes
        .iter()
        .map(|n| {
            let ups = nodes
                .iter()
                .filter(|u| linked(n, u))
                .map(|u| (u.chain, u.layer))
                .collect();
            let downs = nodes
                .iter()
                .filter(|d| linked(d, n))
                .map(|d| (d.chain, d.layer))
                .collect();
            let mut qa = Qa::new(n.q.clone(), n.a.clone());
            qa.con_up = links(ups);
            qa.con_down = links(downs);
            qa.cluster = json!(n.chain);
            qa.layer = json!(n.layer);
            qa.extra.insert("object_tags".to_string(), json!(n.tags));
            (n.stage, qa)
        })
        .collect()
}
