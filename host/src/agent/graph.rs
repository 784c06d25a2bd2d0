//! The GVQA graph of a key frame: a DAG over its selected QAs, built from
//!
//! - **links**: the explicit `con_down` lists of DriveLM-CARLA-style data (`[chain, layer]`
//!   node ids). An id names every QA with that `(cluster, layer)`; where several do (one
//!   per object), those about the same objects as the child (`object_tags`) are meant when
//!   there are any, else all of them — which reproduces the generator's own rule;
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

fn link_targets(qas: &[AgentQa], child: &AgentQa, id: (u8, u8)) -> Vec<usize> {
    let named: Vec<usize> = (0..qas.len())
        .filter(|&p| qas[p].node == Some(id) && qas[p].index != child.index)
        .collect();
    if named.len() > 1 {
        if let Some(tags) = &child.object_tags {
            let same: Vec<usize> = named
                .iter()
                .copied()
                .filter(|&p| qas[p].object_tags.as_ref() == Some(tags))
                .collect();
            if !same.is_empty() {
                return same;
            }
        }
    }
    named
}

fn question_tags(frame: &AgentFrame, issues: &mut Vec<GraphIssue>) -> Vec<Vec<String>> {
    frame
        .qas
        .iter()
        .enumerate()
        .map(|(i, q)| match ctag::distinct(&q.question) {
            Ok(t) => t.into_iter().map(str::to_string).collect(),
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
        for (c, child) in qas.iter().enumerate() {
            for &id in &child.con_down {
                for p in link_targets(qas, child, id) {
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
        let tags = question_tags(frame, &mut issues);
        for c in 0..qas.len() {
            for p in 0..qas.len() {
                if qas[p].stage < qas[c].stage && tags[c].iter().any(|t| tags[p].contains(t)) {
                    edges.push(Edge {
                        parent: p,
                        child: c,
                        kind: EdgeKind::Object,
                    });
                }
            }
            if qas[c].stage == Stage::Behavior {
                for p in (0..qas.len()).filter(|&p| qas[p].stage < Stage::Behavior) {
                    edges.push(Edge {
                        parent: p,
                        child: c,
                        kind: EdgeKind::Stage,
                    });
                }
            }
        }
        edges.sort_by_key(|e| (e.child, e.parent, e.kind));
        edges.dedup();
        let order = topological_order(qas, &edges, &mut issues, frame);
        let position = inverse(&order, qas.len());
        let mut parents: Vec<Vec<usize>> = vec![Vec::new(); qas.len()];
        for e in &edges {
            let list = &mut parents[e.child];
            if !list.contains(&e.parent) {
                list.push(e.parent);
            }
        }
        for list in &mut parents {
            list.sort_by_key(|&p| position[p]);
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
    let mut seen = std::collections::HashSet::new();
    for e in edges {
        if seen.insert((e.parent, e.child)) {
            indegree[e.child] += 1;
            children[e.parent].push(e.child);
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
