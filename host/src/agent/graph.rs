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

/// Each QA's question c-tags as small ids (distinct per frame), and the malformed ones.
fn question_tags(frame: &AgentFrame, issues: &mut Vec<GraphIssue>) -> Vec<Vec<u32>> {
    let mut names: Vec<&str> = Vec::new();
    frame
        .qas
        .iter()
        .enumerate()
        .map(|(i, q)| match ctag::distinct(&q.question) {
            Ok(t) => t
                .into_iter()
                .map(|t| match names.iter().position(|n| *n == t) {
                    Some(k) => k as u32,
                    None => {
                        names.push(t);
                        (names.len() - 1) as u32
                    }
                })
                .collect(),
            Err(e) => {
                issues.push(GraphIssue {
                    qa: i,
                    message: format!(
                        "{}.QA.{}: question: {e}; the QA is asked without object edges",
                        frame.id(),
                        q.stage.key()
                    ),
                });
                Vec::new()
            }
        })
        .collect()
}

impl QaGraph {
    /// Builds the graph of a frame's selected QAs.
    pub fn build(frame: &AgentFrame) -> QaGraph {
        let qas = &frame.qas;
        let mut issues = Vec::new();
        let mut edges = Vec::new();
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
                                frame.qa_id(child.index),
                                id,
                                qas[p].stage.key(),
                                child.stage.key()
                            ),
                        });
                        continue;
                    }
                    edges.push(Edge {
                        parent: p,
                        child: c,
                        kind: EdgeKind::Link,
                    });
                }
            }
        }
        // Object edges: the QAs naming each c-tag, joined across stages.
        let tags = question_tags(frame, &mut issues);
        let tag_count = tags
            .iter()
            .flatten()
            .map(|t| *t as usize + 1)
            .max()
            .unwrap_or(0);
        let mut naming: Vec<Vec<usize>> = vec![Vec::new(); tag_count];
        for (q, t) in tags.iter().enumerate() {
            for &t in t {
                naming[t as usize].push(q);
            }
        }
        for list in &naming {
            for &c in list {
                for &p in list {
                    if qas[p].stage < qas[c].stage {
                        edges.push(Edge {
                            parent: p,
                            child: c,
                            kind: EdgeKind::Object,
                        });
                    }
                }
            }
        }
        for (c, q) in qas.iter().enumerate() {
            if q.stage == Stage::Behavior {
                edges.extend(
                    (0..qas.len())
                        .filter(|&p| qas[p].stage < Stage::Behavior)
                        .map(|p| Edge {
                            parent: p,
                            child: c,
                            kind: EdgeKind::Stage,
                        }),
                );
            }
        }
        edges.sort_unstable_by_key(|e| (e.child, e.parent, e.kind));
        edges.dedup();
        let order = topological_order(qas, &edges, &mut issues, frame);
        let position = inverse(&order, qas.len());
        let mut parents: Vec<Vec<usize>> = vec![Vec::new(); qas.len()];
        // Edges are sorted by child then parent: a parent repeats only for several kinds.
        for e in &edges {
            let list = &mut parents[e.child];
            if list.last() != Some(&e.parent) {
                list.push(e.parent);
            }
        }
        for list in &mut parents {
            list.sort_unstable_by_key(|&p| position[p]);
        }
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

fn topological_order(
    qas: &[AgentQa],
    edges: &[Edge],
    issues: &mut Vec<GraphIssue>,
    frame: &AgentFrame,
) -> Vec<usize> {
    let n = qas.len();
    let mut indegree = vec![0usize; n];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut last: Option<(usize, usize)> = None;
    for e in edges {
        // Sorted by (child, parent): equal pairs are adjacent.
        if last != Some((e.child, e.parent)) {
            indegree[e.child] += 1;
            children[e.parent].push(e.child);
            last = Some((e.child, e.parent));
        }
    }
    let key = |q: usize| Reverse((qas[q].stage, qas[q].index, q));
    let mut ready: BinaryHeap<_> = (0..n).filter(|&q| indegree[q] == 0).map(key).collect();
    let mut order = Vec::with_capacity(n);
    while let Some(Reverse((_, _, q))) = ready.pop() {
        order.push(q);
        for &c in &children[q] {
            indegree[c] -= 1;
            if indegree[c] == 0 {
                ready.push(key(c));
            }
        }
    }
    if order.len() < n {
        let stuck: Vec<String> = (0..n)
            .filter(|q| indegree[*q] > 0)
            .map(|q| frame.qa_id(qas[q].index))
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
