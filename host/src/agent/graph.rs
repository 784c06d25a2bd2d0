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
    pub parents: Parents,
    /// The answering order: stage by stage, parents first.
    pub order: Vec<usize>,
    /// Input problems (malformed c-tags, links back to an earlier stage, cycles).
    pub issues: Vec<GraphIssue>,
}

/// The graph parents of every QA, in one buffer (`parents[c]` is QA `c`'s list): most
/// context modes never read them, and a list per QA cost more than the rest of the graph.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Parents {
    /// `flat[starts[c]..starts[c + 1]]` are the parents of QA `c`.
    starts: Vec<usize>,
    flat: Vec<usize>,
}

impl Parents {
    /// How many QAs.
    pub fn len(&self) -> usize {
        self.starts.len().saturating_sub(1)
    }

    /// Whether there are no QAs.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Each QA's parents, in QA order.
    pub fn iter(&self) -> impl Iterator<Item = &[usize]> + '_ {
        self.starts.windows(2).map(|w| &self.flat[w[0]..w[1]])
    }

    /// One list per QA (the context of the `graph` and `gt` modes).
    pub fn to_lists(&self) -> Vec<Vec<usize>> {
        self.iter().map(<[usize]>::to_vec).collect()
    }
}

impl std::ops::Index<usize> for Parents {
    type Output = [usize];

    fn index(&self, c: usize) -> &[usize] {
        &self.flat[self.starts[c]..self.starts[c + 1]]
    }
}

/// Stage rows over the frame's QAs: `before[k]` holds the QAs of a stage before
/// `Stage::ALL[k]` (the parents an edge into that stage may have), `upto[k]` those of
/// `Stage::ALL[k]` and before (the QAs a link from that stage may name).
struct StageRows {
    before: QaBits,
    upto: QaBits,
}

impl StageRows {
    fn new(qas: &[AgentQa]) -> StageRows {
        let stages = Stage::ALL.len();
        let mut before = QaBits::new(stages, qas.len());
        let mut upto = QaBits::new(stages, qas.len());
        for (i, q) in qas.iter().enumerate() {
            let s = q.stage as usize;
            for k in s..stages {
                upto.insert(k, i);
                if k > s {
                    before.insert(k, i);
                }
            }
        }
        StageRows { before, upto }
    }
}

/// The QAs of each node id (`(chain, layer)`), for resolving links as row operations.
struct NodeRows {
    /// Distinct ids as `chain << 8 | layer`, ascending; `rows` row `k` for `keys[k]`.
    keys: Vec<u16>,
    rows: QaBits,
}

fn node_key(id: (u8, u8)) -> u16 {
    (u16::from(id.0) << 8) | u16::from(id.1)
}

impl NodeRows {
    fn new(qas: &[AgentQa]) -> NodeRows {
        let mut keys: Vec<u16> = qas.iter().filter_map(|q| q.node.map(node_key)).collect();
        keys.sort_unstable();
        keys.dedup();
        let mut rows = QaBits::new(keys.len(), qas.len());
        for (i, q) in qas.iter().enumerate() {
            if let Some(k) = q.node.and_then(|n| keys.binary_search(&node_key(n)).ok()) {
                rows.insert(k, i);
            }
        }
        NodeRows { keys, rows }
    }

    fn named(&self, id: (u8, u8)) -> Option<&[u64]> {
        let k = self.keys.binary_search(&node_key(id)).ok()?;
        Some(self.rows.row(k))
    }
}

/// The explicit links: row `c` holds the QAs `c` links to (links to a later stage are
/// dropped and reported).
fn link_edges(frame: &AgentFrame, stages: &StageRows, issues: &mut Vec<GraphIssue>) -> QaBits {
    let qas = &frame.qas;
    let n = qas.len();
    let mut link = QaBits::new(n, n);
    let nodes = NodeRows::new(qas);
    // The QAs about each object set, for the per-object chain rule below.
    let mut same_objects = QaBits::new(frame.object_sets.len(), n);
    for (i, q) in qas.iter().enumerate() {
        if let Some(set) = q.object_set {
            same_objects.insert(set as usize, i);
        }
    }
    let mut targets = vec![0u64; link.words()];
    for (c, child) in qas.iter().enumerate() {
        for &id in frame.con_down(c) {
            let Some(named) = nodes.named(id) else {
                continue;
            };
            targets.copy_from_slice(named);
            QaBits::remove_from(&mut targets, c);
            // Several QAs hold one id in a per-object chain (one per object); a link from
            // inside that chain means the child's own object, a link from another chain
            // means them all.
            let same_chain = child.node.is_some_and(|n| n.0 == id.0);
            if same_chain && count(&targets) > 1 {
                if let Some(own) = child.object_set.map(|s| same_objects.row(s as usize)) {
                    if targets.iter().zip(own).any(|(t, o)| t & o != 0) {
                        targets.iter_mut().zip(own).for_each(|(t, o)| *t &= o);
                    }
                }
            }
            let allowed = stages.upto.row(child.stage as usize);
            for p in members(&targets).filter(|&p| !QaBits::holds(allowed, p)) {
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
            }
            link.or_masked(c, &targets, allowed);
        }
    }
    link
}

/// Distinct c-tags of a frame, as small ids. Tags are compared by a key of their length
/// and bytes first: the tags of one frame share their start (`<c1,CAM_`), and a string
/// comparison per tag and candidate was a large part of the graph's time.
#[derive(Default)]
struct TagNames<'a> {
    names: Vec<(u64, &'a str)>,
}

impl<'a> TagNames<'a> {
    fn key(tag: &str) -> u64 {
        let b = tag.as_bytes();
        // The 8 bytes from `at` (zeros past the end).
        let word = |at: usize| {
            let mut w = [0u8; 8];
            let part = b.get(at..).unwrap_or_default();
            let k = part.len().min(8);
            w[..k].copy_from_slice(&part[..k]);
            u64::from_le_bytes(w)
        };
        word(b.len().saturating_sub(8)) ^ word(2).rotate_left(17) ^ b.len() as u64
    }

    fn id(&mut self, tag: &'a str) -> usize {
        let key = Self::key(tag);
        self.names
            .iter()
            .position(|&(k, n)| k == key && n == tag)
            .unwrap_or_else(|| {
                self.names.push((key, tag));
                self.names.len() - 1
            })
    }
}

/// The object edges: row `c` holds the QAs of earlier stages whose questions name a c-tag
/// that `c`'s question names. A malformed tag is reported and its QA gets no object edges.
fn object_edges(frame: &AgentFrame, stages: &StageRows, issues: &mut Vec<GraphIssue>) -> QaBits {
    let qas = &frame.qas;
    let mut names = TagNames::default();
    // Each QA's tags as ids: `tags[spans[q]..spans[q + 1]]`.
    let mut tags: Vec<usize> = Vec::new();
    let mut spans = Vec::with_capacity(qas.len() + 1);
    spans.push(0);
    warm(qas.iter().map(|q| q.question.as_bytes()));
    for (i, q) in qas.iter().enumerate() {
        let start = tags.len();
        for found in ctag::scan(&q.question) {
            match found {
                Ok(t) => tags.push(names.id(t.text)),
                Err(e) => {
                    tags.truncate(start);
                    issues.push(GraphIssue {
                        qa: i,
                        message: format!(
                            "{}.QA.{}: question: {e}; the QA is asked without object edges",
                            frame.id(),
                            q.stage.key()
                        ),
                    });
                }
            }
        }
        spans.push(tags.len());
    }
    let mut naming = QaBits::new(names.names.len(), qas.len());
    for q in 0..qas.len() {
        for &t in &tags[spans[q]..spans[q + 1]] {
            naming.insert(t, q);
        }
    }
    let mut object = QaBits::new(qas.len(), qas.len());
    for (c, q) in qas.iter().enumerate() {
        let earlier = stages.before.row(q.stage as usize);
        for &t in &tags[spans[c]..spans[c + 1]] {
            object.or_masked(c, naming.row(t), earlier);
        }
    }
    object
}

/// Reads the first byte of each text in one tight loop. The texts of a frame are separate
/// heap blocks, cold when the frame comes up; read here, their cache misses overlap, where
/// the scan that follows would wait for each in turn (a third of the graph's time before).
pub(crate) fn warm<'a>(texts: impl Iterator<Item = &'a [u8]>) {
    let mut sum = 0u8;
    for t in texts {
        for b in t.iter().step_by(32) {
            sum = sum.wrapping_add(*b);
        }
    }
    std::hint::black_box(sum);
}

/// The edges of the three kinds, sorted by (child, parent, kind), each once.
fn edge_list(link: &QaBits, object: &QaBits, stage_row: &[u64], is_behavior: &[bool]) -> Vec<Edge> {
    let total: usize = is_behavior
        .iter()
        .enumerate()
        .map(|(c, &b)| {
            count(link.row(c)) + count(object.row(c)) + if b { count(stage_row) } else { 0 }
        })
        .sum();
    let mut edges = Vec::with_capacity(total);
    let mut row = vec![0u64; link.words()];
    for (c, &behavior) in is_behavior.iter().enumerate() {
        row.copy_from_slice(link.row(c));
        row.iter_mut().zip(object.row(c)).for_each(|(r, o)| *r |= o);
        if behavior {
            row.iter_mut().zip(stage_row).for_each(|(r, s)| *r |= s);
        }
        // Members ascend by parent, kinds come in their order: the edges come out sorted.
        for p in members(&row) {
            let kinds = [
                (link.contains(c, p), EdgeKind::Link),
                (object.contains(c, p), EdgeKind::Object),
                (behavior && QaBits::holds(stage_row, p), EdgeKind::Stage),
            ];
            edges.extend(kinds.iter().filter(|(on, _)| *on).map(|&(_, kind)| Edge {
                parent: p,
                child: c,
                kind,
            }));
        }
    }
    edges
}

impl QaGraph {
    /// Builds the graph of a frame's selected QAs.
    pub fn build(frame: &AgentFrame) -> QaGraph {
        let qas = &frame.qas;
        let n = qas.len();
        let mut issues = Vec::new();
        let stages = StageRows::new(qas);
        let link = link_edges(frame, &stages, &mut issues);
        let object = object_edges(frame, &stages, &mut issues);
        // The behaviour QA aggregates every earlier stage.
        let stage_row = stages.before.row(Stage::Behavior as usize);
        let is_behavior: Vec<bool> = qas.iter().map(|q| q.stage == Stage::Behavior).collect();
        let mut any = QaBits::new(n, n);
        for (c, &behavior) in is_behavior.iter().enumerate() {
            any.or(c, link.row(c));
            any.or(c, object.row(c));
            if behavior {
                any.or(c, stage_row);
            }
        }
        let edges = edge_list(&link, &object, stage_row, &is_behavior);
        let children = any.transpose();
        let order = topological_order(frame, &any, &children, &mut issues);
        let parents = parent_lists(&any, &children, &order);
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
            ContextMode::Graph | ContextMode::Gt => self.parents.to_lists(),
            ContextMode::Chain => {
                // Each stage's QAs in answering order, gathered once.
                let mut by_stage: [Vec<usize>; Stage::ALL.len()] = Default::default();
                for &q in &self.order {
                    by_stage[frame.qas[q].stage as usize].push(q);
                }
                let mut out = vec![Vec::new(); n];
                for &c in &self.order {
                    let stage = frame.qas[c].stage as usize;
                    // The nearest earlier stage that has QAs in this frame.
                    if let Some(prev) = by_stage[..stage].iter().rev().find(|s| !s.is_empty()) {
                        out[c] = prev.clone();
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

/// Each QA's parents in answering order: filled by walking the order, so no list needs
/// sorting; parents left out of the order (a cycle) follow, by position.
fn parent_lists(any: &QaBits, children: &QaBits, order: &[usize]) -> Parents {
    let n = any.rows();
    let mut starts = Vec::with_capacity(n + 1);
    starts.push(0);
    for c in 0..n {
        starts.push(starts[c] + count(any.row(c)));
    }
    let mut flat = vec![0usize; starts[n]];
    let mut fill: Vec<usize> = starts[..n].to_vec();
    let mut placed = vec![0u64; any.words()];
    for &p in order {
        QaBits::add_to(&mut placed, p);
        for c in members(children.row(p)) {
            flat[fill[c]] = p;
            fill[c] += 1;
        }
    }
    if order.len() < n {
        for c in 0..n {
            for p in members(any.row(c)).filter(|&p| !QaBits::holds(&placed, p)) {
                flat[fill[c]] = p;
                fill[c] += 1;
            }
        }
    }
    Parents { starts, flat }
}

/// The smallest member of a row slice.
fn first(row: &[u64]) -> Option<usize> {
    let (k, w) = row.iter().enumerate().find(|(_, w)| **w != 0)?;
    Some(k * u64::BITS as usize + w.trailing_zeros() as usize)
}

/// Kahn's algorithm over the parent rows, taking the ready QA with the smallest (stage,
/// index) first; a cycle leaves its QAs out and is reported. The ready QAs are a bit set
/// over their rank in that key, so taking the smallest is a trailing-zero count.
fn topological_order(
    frame: &AgentFrame,
    parents: &QaBits,
    children: &QaBits,
    issues: &mut Vec<GraphIssue>,
) -> Vec<usize> {
    let qas = &frame.qas;
    let n = qas.len();
    let key = |q: usize| (qas[q].stage, qas[q].index, q);
    let mut by_rank: Vec<usize> = (0..n).collect();
    // The QAs come in challenge order, which is already that key's order.
    if !by_rank.windows(2).all(|w| key(w[0]) < key(w[1])) {
        by_rank.sort_unstable_by_key(|&q| key(q));
    }
    let mut rank = vec![0usize; n];
    for (r, &q) in by_rank.iter().enumerate() {
        rank[q] = r;
    }
    let mut indegree: Vec<usize> = (0..n).map(|c| count(parents.row(c))).collect();
    let mut ready = vec![0u64; parents.words()];
    for q in (0..n).filter(|&q| indegree[q] == 0) {
        QaBits::add_to(&mut ready, rank[q]);
    }
    let mut order = Vec::with_capacity(n);
    while let Some(r) = first(&ready) {
        QaBits::remove_from(&mut ready, r);
        let q = by_rank[r];
        order.push(q);
        for c in members(children.row(q)) {
            indegree[c] -= 1;
            if indegree[c] == 0 {
                QaBits::add_to(&mut ready, rank[c]);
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
    use crate::agent::frame::Span;
    use proptest::prelude::*;

    /// A frame of `specs` (stage, tags named in the question, linked node ids), each QA
    /// node `(stage, position)`.
    fn frame(specs: &[(usize, Vec<u8>, Vec<usize>)]) -> AgentFrame {
        let mut links = Vec::new();
        let qas =
            specs
                .iter()
                .enumerate()
                .map(|(i, (stage, tags, specs_links))| {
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
                        con_down: {
                            let start = links.len() as u32;
                            links.extend(specs_links.iter().map(|&l| {
                                (specs[l % specs.len()].0 as u8, (l % specs.len()) as u8)
                            }));
                            Span {
                                start,
                                len: links.len() as u32 - start,
                            }
                        },
                        con_up: Span::default(),
                        object_set: None,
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
            links,
            object_sets: Vec::new(),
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
                    && f.con_down(c).iter().any(|&id| parent.node == Some(id));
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
                let mut got = list.to_vec();
                got.sort_unstable();
                prop_assert_eq!(got, want);
            }
        }
    }
}
