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

mod build;
mod rows;

use super::frame::AgentFrame;
use super::prompt::ContextMode;
use crate::dataset::Stage;
use serde::Serialize;

/// The most QAs a frame's graph holds (rows of 16 words). DriveLM frames hold tens: the
/// generator's at most about 70; a larger frame is reported and not asked.
pub const MAX_QAS: usize = 1024;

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

    /// The lists of `rows`, one per QA, in order (`total` entries in all, a capacity hint).
    fn from_rows<R: Iterator<Item = usize>>(
        rows: impl ExactSizeIterator<Item = R>,
        total: usize,
    ) -> Parents {
        let mut starts = Vec::with_capacity(rows.len() + 1);
        starts.push(0);
        let mut flat = Vec::with_capacity(total);
        for row in rows {
            flat.extend(row);
            starts.push(flat.len());
        }
        Parents { starts, flat }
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

impl QaGraph {
    /// Builds the graph of a frame's selected QAs (a frame of more than [`MAX_QAS`] is
    /// not ordered: [`QaGraph::not_asked`] says why).
    pub fn build(frame: &AgentFrame) -> QaGraph {
        // The narrowest rows that hold the frame: most frames fit one or two words.
        match frame.qas.len().div_ceil(64) {
            0 | 1 => build::build::<1>(frame),
            2 => build::build::<2>(frame),
            3 | 4 => build::build::<4>(frame),
            k if k <= MAX_QAS / 64 => build::build::<{ MAX_QAS / 64 }>(frame),
            _ => QaGraph::too_large(frame),
        }
    }

    /// The graph of a frame too large to order: no edges, no order, one issue.
    fn too_large(frame: &AgentFrame) -> QaGraph {
        let n = frame.qas.len();
        QaGraph {
            edges: Vec::new(),
            parents: Parents::from_rows((0..n).map(|_| std::iter::empty()), 0),
            order: Vec::new(),
            issues: vec![GraphIssue {
                qa: 0,
                message: format!(
                    "{}: {n} QAs, more than the {MAX_QAS} a graph holds; the frame is not asked",
                    frame.id()
                ),
            }],
        }
    }

    /// Why the frame cannot be asked, if it cannot: a cycle among its links, or more QAs
    /// than a graph holds.
    pub fn not_asked(&self) -> Option<&'static str> {
        if self.is_acyclic() {
            None
        } else if self.parents.len() > MAX_QAS {
            Some("the frame has more QAs than a graph holds")
        } else {
            Some("the QA links form a cycle")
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::ctag;
    use crate::agent::frame::{AgentQa, Span};
    use proptest::prelude::*;

    /// A frame of `specs` (stage, tags named in the question, linked node ids), each QA
    /// node `(stage, position)`.
    fn frame(specs: &[(usize, Vec<u8>, Vec<usize>)]) -> AgentFrame {
        let mut links = Vec::new();
        let qas: Vec<AgentQa> =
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
            question_tags: crate::agent::ctag::TagIndex::of(&qas),
            qas,
            images: Vec::new(),
            objects: std::sync::Arc::from([]),
            motion: None,
            input_errors: Vec::new(),
            links,
            object_sets: Vec::new(),
        }
    }

    /// The edges by their definition, pair by pair.
    fn naive_edges(f: &AgentFrame) -> Vec<Edge> {
        let qas = &f.qas;
        let tags: Vec<Vec<&str>> = qas
            .iter()
            .map(|q| {
                ctag::find(&q.question)
                    .unwrap()
                    .iter()
                    .map(|t| t.text)
                    .collect()
            })
            .collect();
        let mut out = Vec::new();
        for (c, child) in qas.iter().enumerate() {
            for (p, parent) in qas.iter().enumerate() {
                let linked = p != c
                    && parent.stage <= child.stage
                    && f.con_down(c).iter().any(|&id| parent.node == Some(id));
                let shared =
                    parent.stage < child.stage && tags[c].iter().any(|t| tags[p].contains(t));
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

    /// Kahn's order by its definition: again and again the unplaced QA of the smallest
    /// (stage, index) whose parents are all placed.
    fn naive_order(f: &AgentFrame, edges: &[Edge]) -> Vec<usize> {
        let n = f.qas.len();
        let mut parents = vec![Vec::new(); n];
        edges.iter().for_each(|e| parents[e.child].push(e.parent));
        let mut placed = vec![false; n];
        let mut order = Vec::new();
        while let Some(q) = (0..n)
            .filter(|&q| !placed[q])
            .filter(|&q| parents[q].iter().all(|&p| placed[p]))
            .min_by_key(|&q| (f.qas[q].stage, f.qas[q].index))
        {
            placed[q] = true;
            order.push(q);
        }
        order
    }

    /// Checks the graph of `f` against the definitions.
    fn check(f: &AgentFrame) -> Result<(), TestCaseError> {
        let g = QaGraph::build(f);
        prop_assert_eq!(&g.edges, &naive_edges(f));
        prop_assert_eq!(&g.order, &naive_order(f, &g.edges));
        if g.is_acyclic() {
            let mut seen = vec![false; f.qas.len()];
            for &q in &g.order {
                prop_assert!(g.parents[q].iter().all(|&p| seen[p]));
                seen[q] = true;
            }
            prop_assert!(g
                .order
                .windows(2)
                .all(|w| f.qas[w[0]].stage <= f.qas[w[1]].stage));
        } else {
            prop_assert!(g.issues.iter().any(|i| i.message.contains("cycle")));
        }
        for (c, list) in g.parents.iter().enumerate() {
            let mut want: Vec<usize> = g
                .edges
                .iter()
                .filter(|e| e.child == c)
                .map(|e| e.parent)
                .collect();
            want.dedup();
            let mut got = list.to_vec();
            got.sort_unstable();
            prop_assert_eq!(got, want);
        }
        Ok(())
    }

    /// QA specs: stage, tags named, links (positions, taken modulo the frame's size).
    fn specs(max: usize) -> impl Strategy<Value = Vec<(usize, Vec<u8>, Vec<usize>)>> {
        proptest::collection::vec(
            (
                0usize..4,
                proptest::collection::vec(0u8..6, 0..3),
                proptest::collection::vec(0usize..400, 0..3),
            ),
            1..max,
        )
    }

    proptest! {
        // Frames across the row widths of one, two and four words, in any order (Kahn's
        // algorithm) and in stage order (where the QAs' own order may already be it).
        #[test]
        fn edges_and_order_match_their_definitions(specs in specs(200), sorted in any::<bool>()) {
            let mut specs = specs;
            if sorted {
                specs.sort_by_key(|s| s.0);
            }
            check(&frame(&specs))?;
        }
    }

    #[test]
    fn wide_frames_are_built_and_too_large_ones_reported() {
        let wide: Vec<(usize, Vec<u8>, Vec<usize>)> = (0..600)
            .map(|i| (i * 4 / 600, vec![(i % 6) as u8], vec![i * 7 % 600]))
            .collect();
        check(&frame(&wide)).unwrap();
        let g = QaGraph::build(&frame(&wide));
        assert!(g.edges.len() > 600, "{} edges", g.edges.len());
        let huge: Vec<(usize, Vec<u8>, Vec<usize>)> = (0..MAX_QAS + 1)
            .map(|i| (i * 4 / (MAX_QAS + 1), vec![], vec![]))
            .collect();
        let g = QaGraph::build(&frame(&huge));
        assert_eq!(
            g.not_asked(),
            Some("the frame has more QAs than a graph holds")
        );
        assert!(g.issues[0].message.contains("1025 QAs"), "{:?}", g.issues);
    }
}
