//! The GVQA graph of a key frame: a DAG over its selected QAs, built from
//!
//! - **links**: the explicit `con_down` lists of DriveLM-CARLA-style data (`[chain, layer]`
//!   node ids). An id names every QA with that `(cluster, layer)`; where several do (the
//!   per-object chain holds one node per object), a link from a QA of the same chain means
//!   those about the same objects as the child (`object_tags`), and a link from another
//!   chain means all of them — DriveLM-CARLA's rule, which the generator follows;
//! - **object edges**: a QA whose *question* names a c-tag depends on every QA of an
//!   earlier stage whose question names the same c-tag (questions only: the graph must not
//!   depend on answers the agent has yet to give);
//! - **stage edges**: the behaviour QA depends on every P1-P3 QA ("behaviour aggregates
//!   the graph").
//!
//! Edges never point back to an earlier stage (a link that does is dropped and reported),
//! so answering stage by stage, each stage in topological order, asks every question after
//! its parents. [`QaGraph::order`] is that order: Kahn's algorithm taking the available
//! QA with the smallest (stage, index) first, so it is deterministic.

use super::ctag;
use super::frame::{AgentFrame, AgentQa};
use super::prompt::ContextMode;
use super::qa_bits::{count, members, QaBits};
use crate::dataset::Stage;
use serde::Serialize;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Why an edge exists.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum EdgeKind {
    /// An explicit `con_down` link.
    Link,
    /// Both questions name the same c-tag.
    Object,
    /// Behaviour depends on every earlier QA.
    Stage,
}

/// An edge `parent -> child` between QA positions of the frame.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, serde::Deserialize,
)]
pub struct Edge {
    /// The parent QA (position in the frame's QAs).
    pub parent: usize,
    /// The child QA.
    pub child: usize,
    /// Why.
    pub kind: EdgeKind,
}

/// A problem of the frame's graph input, tied to one QA.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct GraphIssue {
    /// The QA (position).
    pub qa: usize,
    /// What is wrong.
    pub message: String,
}

/// The graph of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct QaGraph {
    /// Every edge, sorted by (child, parent, kind), each (parent, child, kind) once.
    pub edges: Vec<Edge>,
    /// Graph parents of each QA, in answering order, each once.
    pub parents: Vec<Vec<usize>>,
    /// The answering order: stage by stage, parents first.
    pub order: Vec<usize>,
    /// Input problems (malformed c-tags, links back to an earlier stage, cycles).
    pub issues: Vec<GraphIssue>,
}

/// QAs by node id, for resolving links.
struct NodeIndex(Vec<((u8, u8), usize)>);

impl NodeIndex {
    fn new(qas: &[AgentQa]) -> NodeIndex {
        let mut v: Vec<((u8, u8), usize)> = qas
            .iter()
            .enumerate()
            .filter_map(|(i, q)| q.node.map(|n| (n, i)))
            .collect();
        v.sort_unstable();
        NodeIndex(v)
    }

    fn named(&self, id: (u8, u8)) -> &[((u8, u8), usize)] {
        let start = self.0.partition_point(|(n, _)| *n < id);
        let end = self.0.partition_point(|(n, _)| *n <= id);
        &self.0[start..end]
    }
}

/// The QAs a link of `child` to node `id` means (see the module documentation).
fn link_targets(
    qas: &[AgentQa],
    nodes: &NodeIndex,
    child: usize,
    id: (u8, u8),
    out: &mut Vec<usize>,
) {
    out.clear();
    out.extend(
        nodes
            .named(id)
            .iter()
            .map(|(_, p)| *p)
            .filter(|&p| p != child),
    );
    // Several QAs hold one id in a per-object chain (one per object); a link from inside
    // that chain means the child's own object, a link from another chain means them all.
    let same_chain = qas[child].node.is_some_and(|n| n.0 == id.0);
    if out.len() > 1 && same_chain {
        if let Some(tags) = &qas[child].object_tags {
            let same = |p: &usize| qas[*p].object_tags.as_ref() == Some(tags);
            if out.iter().any(same) {
                out.retain(same);
            }
        }
    }
}

/// Row `k` holds the QAs of a stage before `Stage::ALL[k]`: the parents an edge into a QA
/// of that stage may have.
fn earlier_stages(qas: &[AgentQa]) -> QaBits {
    let mut below = QaBits::new(Stage::ALL.len(), qas.len());
    for (i, q) in qas.iter().enumerate() {
        for k in (q.stage as usize + 1)..Stage::ALL.len() {
            below.insert(k, i);
        }
    }
    below
}

/// The explicit links: row `c` holds the QAs `c` links to (links back to a later stage
/// are dropped and reported).
fn link_edges(frame: &AgentFrame, issues: &mut Vec<GraphIssue>) -> QaBits {
    let qas = &frame.qas;
    let mut link = QaBits::new(qas.len(), qas.len());
    let nodes = NodeIndex::new(qas);
    let mut targets = Vec::new();
    for (c, child) in qas.iter().enumerate() {
        for &id in &child.con_down {
            link_targets(qas, &nodes, c, id, &mut targets);
            for &p in &targets {
                if qas[p].stage > child.stage {
                    issues.push(GraphIssue {
                        qa: c,
                        message: format!(
                            "{}: link {:?} points to a later stage ({} -> {}); dropped",
                            child.id,
                            id,
                            qas[p].stage.key(),
                            child.stage.key()
                        ),
                    });
                    continue;
                }
                link.insert(c, p);
            }
        }
    }
    link
}

/// The object edges: row `c` holds the QAs of earlier stages whose questions name a c-tag
/// that `c`'s question names. A malformed tag is reported and its QA gets no object edges.
fn object_edges(frame: &AgentFrame, below: &QaBits, issues: &mut Vec<GraphIssue>) -> QaBits {
    let qas = &frame.qas;
    // Each QA's tags as small ids (distinct per frame): `tags[spans[q]..spans[q + 1]]`.
    let mut names: Vec<&str> = Vec::new();
    let mut tags: Vec<usize> = Vec::new();
    let mut spans = Vec::with_capacity(qas.len() + 1);
    spans.push(0);
    for (i, q) in qas.iter().enumerate() {
        match ctag::find(&q.question) {
            Ok(found) => {
                for t in found {
                    let k = names.iter().position(|n| *n == t.text).unwrap_or_else(|| {
                        names.push(t.text);
                        names.len() - 1
                    });
                    tags.push(k);
                }
            }
            Err(e) => issues.push(GraphIssue {
                qa: i,
                message: format!(
                    "{}.QA.{}: question: {e}; the QA is asked without object edges",
                    frame.id(),
                    q.stage.key()
                ),
            }),
        }
        spans.push(tags.len());
    }
    let mut naming = QaBits::new(names.len(), qas.len());
    for q in 0..qas.len() {
        for &t in &tags[spans[q]..spans[q + 1]] {
            naming.insert(t, q);
        }
    }
    let mut object = QaBits::new(qas.len(), qas.len());
    for (c, q) in qas.iter().enumerate() {
        let earlier = below.row(q.stage as usize);
        for &t in &tags[spans[c]..spans[c + 1]] {
            object.or_masked(c, naming.row(t), earlier);
        }
    }
    object
}

impl QaGraph {
    /// Builds the graph of a frame's selected QAs.
    pub fn build(frame: &AgentFrame) -> QaGraph {
        let qas = &frame.qas;
        let n = qas.len();
        let mut issues = Vec::new();
        let below = earlier_stages(qas);
        let link = link_edges(frame, &mut issues);
        let object = object_edges(frame, &below, &mut issues);
        // The behaviour QA aggregates every earlier stage.
        let stage_row = below.row(Stage::Behavior as usize);
        let is_behavior = |c: usize| qas[c].stage == Stage::Behavior;
        let mut any = QaBits::new(n, n);
        for c in 0..n {
            any.or(c, link.row(c));
            any.or(c, object.row(c));
            if is_behavior(c) {
                any.or(c, stage_row);
            }
        }
        // Rows ascend by child, members by parent, kinds in their order: the edges come
        // out sorted and each once.
        let mut edges = Vec::new();
        for c in 0..n {
            for p in members(any.row(c)) {
                let kinds = [
                    (link.contains(c, p), EdgeKind::Link),
                    (object.contains(c, p), EdgeKind::Object),
                    (
                        is_behavior(c) && below.contains(Stage::Behavior as usize, p),
                        EdgeKind::Stage,
                    ),
                ];
                edges.extend(kinds.iter().filter(|(on, _)| *on).map(|&(_, kind)| Edge {
                    parent: p,
                    child: c,
                    kind,
                }));
            }
        }
        let order = topological_order(frame, &any, &mut issues);
        let position = inverse(&order, n);
        let parents = (0..n)
            .map(|c| {
                let mut list: Vec<usize> = members(any.row(c)).collect();
                list.sort_unstable_by_key(|&p| position[p]);
                list
            })
            .collect();
        QaGraph {
            edges,
            parents,
            order,
            issues,
        }
    }

    /// Whether the graph is usable: no cycle among the links (a cyclic frame is not asked).
    pub fn is_acyclic(&self) -> bool {
        self.order.len() == self.parents.len()
    }

    /// The context parents of each QA under `mode`, in answering order.
    pub fn context(&self, frame: &AgentFrame, mode: ContextMode) -> Vec<Vec<usize>> {
        let n = frame.qas.len();
        match mode {
            ContextMode::None => vec![Vec::new(); n],
            ContextMode::Graph | ContextMode::Gt => self.parents.clone(),
            ContextMode::Chain => {
                let mut out = vec![Vec::new(); n];
                for &c in &self.order {
                    let stage = frame.qas[c].stage;
                    // The nearest earlier stage that has QAs in this frame.
                    let prev = Stage::ALL
                        .iter()
                        .rev()
                        .filter(|s| **s < stage)
                        .find(|s| frame.qas.iter().any(|q| q.stage == **s));
                    if let Some(prev) = prev {
                        out[c] = self
                            .order
                            .iter()
                            .copied()
                            .filter(|&p| frame.qas[p].stage == *prev)
                            .collect();
                    }
                }
                out
            }
        }
    }

    /// The wave of each QA: 0 when it waits for nobody, else one more than its latest
    /// context parent. QAs of one wave (across frames) can be asked as one batch.
    pub fn waves(&self, context: &[Vec<usize>], mode: ContextMode) -> Vec<usize> {
        let mut wave = vec![0usize; context.len()];
        if !mode.waits_for_parents() {
            return wave;
        }
        for &c in &self.order {
            wave[c] = context[c].iter().map(|&p| wave[p] + 1).max().unwrap_or(0);
        }
        wave
    }
}

fn inverse(order: &[usize], n: usize) -> Vec<usize> {
    let mut pos = vec![usize::MAX; n];
    for (i, &q) in order.iter().enumerate() {
        pos[q] = i;
    }
    pos
}

/// Kahn's algorithm over the parent rows, taking the ready QA with the smallest (stage,
/// index) first; a cycle leaves its QAs out and is reported.
fn topological_order(
    frame: &AgentFrame,
    parents: &QaBits,
    issues: &mut Vec<GraphIssue>,
) -> Vec<usize> {
    let qas = &frame.qas;
    let n = qas.len();
    let mut indegree: Vec<usize> = (0..n).map(|c| count(parents.row(c))).collect();
    let mut children = QaBits::new(n, n);
    for c in 0..n {
        for p in members(parents.row(c)) {
            children.insert(p, c);
        }
    }
    let key = |q: usize| Reverse((qas[q].stage, qas[q].index, q));
    let mut ready: BinaryHeap<_> = (0..n).filter(|&q| indegree[q] == 0).map(key).collect();
    let mut order = Vec::with_capacity(n);
    while let Some(Reverse((_, _, q))) = ready.pop() {
        order.push(q);
        for c in members(children.row(q)) {
            indegree[c] -= 1;
            if indegree[c] == 0 {
                ready.push(key(c));
            }
        }
    }
    if order.len() < n {
        let stuck: Vec<&str> = (0..n)
            .filter(|q| indegree[*q] > 0)
            .map(|q| &*qas[q].id)
            .collect();
        issues.push(GraphIssue {
            qa: (0..n).find(|q| indegree[*q] > 0).unwrap_or(0),
            message: format!(
                "{}: the links form a cycle among {}; the frame is not asked",
                frame.id(),
                stuck.join(", ")
            ),
        });
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A frame of `specs` (stage, tags named in the question, linked node ids), each QA
    /// node `(stage, position)`.
    fn frame(specs: &[(usize, Vec<u8>, Vec<usize>)]) -> AgentFrame {
        let qas = specs
            .iter()
            .enumerate()
            .map(|(i, (stage, tags, links))| {
                let question: String = tags
                    .iter()
                    .map(|t| format!("<c{t},CAM_FRONT,1.0,2.0> "))
                    .collect();
                AgentQa {
                    index: i,
                    id: format!("s_f_{i}").into(),
                    stage: Stage::ALL[*stage],
                    question: question.into(),
                    truth: "".into(),
                    tags: None,
                    node: Some((*stage as u8, i as u8)),
                    con_down: links
                        .iter()
                        .map(|&l| (specs[l % specs.len()].0 as u8, (l % specs.len()) as u8))
                        .collect(),
                    con_up: Vec::new(),
                    object_tags: None,
                }
            })
            .collect();
        AgentFrame {
            scene: "s".into(),
            frame: "f".into(),
            qas,
            images: Vec::new(),
            objects: Vec::new(),
            motion: None,
            input_errors: Vec::new(),
        }
    }

    /// The edges by their definition, pair by pair.
    fn naive_edges(f: &AgentFrame) -> Vec<Edge> {
        let qas = &f.qas;
        fn tags(q: &AgentQa) -> Vec<&str> {
            ctag::find(&q.question)
                .unwrap()
                .iter()
                .map(|t| t.text)
                .collect()
        }
        let mut out = Vec::new();
        for (c, child) in qas.iter().enumerate() {
            for (p, parent) in qas.iter().enumerate() {
                let linked = p != c
                    && parent.stage <= child.stage
                    && child.con_down.iter().any(|&id| parent.node == Some(id));
                let shared = parent.stage < child.stage
                    && tags(child).iter().any(|t| tags(parent).contains(t));
                let stage = child.stage == Stage::Behavior && parent.stage < Stage::Behavior;
                for (on, kind) in [
                    (linked, EdgeKind::Link),
                    (shared, EdgeKind::Object),
                    (stage, EdgeKind::Stage),
                ] {
                    if on {
                        out.push(Edge {
                            parent: p,
                            child: c,
                            kind,
                        });
                    }
                }
            }
        }
        out
    }

    proptest! {
        #[test]
        fn edges_match_their_definition_and_the_order_puts_parents_first(
            specs in proptest::collection::vec(
                (0usize..4, proptest::collection::vec(0u8..6, 0..3), proptest::collection::vec(0usize..100, 0..3)),
                1..90,
            )
        ) {
            let f = frame(&specs);
            let g = QaGraph::build(&f);
            prop_assert_eq!(&g.edges, &naive_edges(&f));
            if g.is_acyclic() {
                let mut seen = vec![false; f.qas.len()];
                for &q in &g.order {
                    prop_assert!(g.parents[q].iter().all(|&p| seen[p]));
                    seen[q] = true;
                }
                prop_assert!(g.order.windows(2).all(|w| f.qas[w[0]].stage <= f.qas[w[1]].stage));
            } else {
                prop_assert!(g.issues.iter().any(|i| i.message.contains("cycle")));
            }
            for (c, list) in g.parents.iter().enumerate() {
                let mut want: Vec<usize> = g.edges.iter().filter(|e| e.child == c).map(|e| e.parent).collect();
                want.dedup();
                let mut got = list.clone();
                got.sort_unstable();
                prop_assert_eq!(got, want);
            }
        }
    }
}
