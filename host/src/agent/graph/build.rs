//! Building a frame's graph with rows `W` words wide ([`Row`]): the stage masks, the
//! links resolved through a table of node ids, the object edges through the questions'
//! c-tags, then the edge list, the answering order and the parent lists, each phase one
//! pass over the frame's QAs.

use super::rows::Row;
use super::{Edge, EdgeKind, GraphIssue, Parents, QaGraph};
use crate::agent::frame::{AgentFrame, AgentQa, NodeId};
use crate::dataset::Stage;

/// Stage masks over the frame's QAs: `before[k]` holds the QAs of a stage before
/// `Stage::ALL[k]` (the parents an edge into that stage may have), `upto[k]` those of
/// `Stage::ALL[k]` and before (the QAs a link from that stage may name).
struct StageRows<const W: usize> {
    before: [Row<W>; Stage::ALL.len()],
    upto: [Row<W>; Stage::ALL.len()],
}

impl<const W: usize> StageRows<W> {
    fn new(qas: &[AgentQa]) -> StageRows<W> {
        let mut of = [Row::EMPTY; Stage::ALL.len()];
        for (i, q) in qas.iter().enumerate() {
            of[q.stage as usize].insert(i);
        }
        let mut before = [Row::EMPTY; Stage::ALL.len()];
        let mut upto = [Row::EMPTY; Stage::ALL.len()];
        let mut so_far = Row::EMPTY;
        for k in 0..Stage::ALL.len() {
            before[k] = so_far;
            so_far |= of[k];
            upto[k] = so_far;
        }
        StageRows { before, upto }
    }
}

/// The QAs of each node id (`(chain, layer)`): an open-addressing table, so that
/// resolving one of a frame's hundred-odd links is a multiply and a probe or two.
struct NodeTable<const W: usize> {
    /// `(key + 1, QAs)`, key 0 meaning a free slot; a power of two at least twice as
    /// many slots as QAs, so probes stay short.
    slots: Vec<(u32, Row<W>)>,
    shift: u32,
}

impl<const W: usize> NodeTable<W> {
    fn new(qas: &[AgentQa]) -> NodeTable<W> {
        let bits = (2 * qas.len()).max(2).next_power_of_two().trailing_zeros();
        let mut table = NodeTable {
            slots: vec![(0, Row::EMPTY); 1 << bits],
            shift: u32::BITS - bits,
        };
        for (i, q) in qas.iter().enumerate() {
            if let Some(id) = q.node {
                let slot = table.slot(id);
                table.slots[slot].0 = Self::key(id);
                table.slots[slot].1.insert(i);
            }
        }
        table
    }

    fn key(id: NodeId) -> u32 {
        ((u32::from(id.0) << 8) | u32::from(id.1)) + 1
    }

    /// The slot holding `id`, or the free slot where it goes (the table is never full).
    fn slot(&self, id: NodeId) -> usize {
        let key = Self::key(id);
        // Fibonacci hashing: the multiplier is 2^32 / the golden ratio.
        let mask = self.slots.len() - 1;
        let mut at = (key.wrapping_mul(0x9E37_79B9) >> self.shift) as usize;
        while self.slots[at].0 != 0 && self.slots[at].0 != key {
            at = (at + 1) & mask;
        }
        at
    }

    /// The QAs with node id `id` (empty when none has it).
    fn named(&self, id: NodeId) -> Row<W> {
        self.slots[self.slot(id)].1
    }
}

/// The explicit links: row `c` holds the QAs `c` links to (links to a later stage are
/// dropped and reported).
fn link_rows<const W: usize>(
    frame: &AgentFrame,
    stages: &StageRows<W>,
    issues: &mut Vec<GraphIssue>,
) -> Vec<Row<W>> {
    let qas = &frame.qas;
    let nodes = NodeTable::<W>::new(qas);
    // The QAs about each object set, for the per-object chain rule below.
    let mut same_objects = vec![Row::<W>::EMPTY; frame.object_sets.len()];
    for (i, q) in qas.iter().enumerate() {
        if let Some(row) = q.object_set.and_then(|s| same_objects.get_mut(s as usize)) {
            row.insert(i);
        }
    }
    let mut link = vec![Row::EMPTY; qas.len()];
    for (c, child) in qas.iter().enumerate() {
        let allowed = stages.upto[child.stage as usize];
        let own = child
            .object_set
            .and_then(|s| same_objects.get(s as usize).copied());
        for &id in frame.con_down(c) {
            let mut targets = nodes.named(id);
            targets.remove(c);
            // Several QAs hold one id in a per-object chain (one per object); a link from
            // inside that chain means the child's own object, a link from another chain
            // means them all.
            let same_chain = child.node.is_some_and(|n| n.0 == id.0);
            if let Some(own) = own.filter(|_| same_chain && targets.count() > 1) {
                if !(targets & own).is_empty() {
                    targets &= own;
                }
            }
            let later = targets & !allowed;
            if !later.is_empty() {
                report_later_links(frame, c, id, later, issues);
            }
            link[c] |= targets & allowed;
        }
    }
    link
}

/// Reports the QAs a link of QA `c` names in a later stage (the link to them is dropped).
fn report_later_links<const W: usize>(
    frame: &AgentFrame,
    c: usize,
    id: NodeId,
    later: Row<W>,
    issues: &mut Vec<GraphIssue>,
) {
    let child = &frame.qas[c];
    for p in later.members() {
        issues.push(GraphIssue {
            qa: c,
            message: format!(
                "{}: link {:?} points to a later stage ({} -> {}); dropped",
                child.id,
                id,
                frame.qas[p].stage.key(),
                child.stage.key()
            ),
        });
    }
}

/// The object edges: row `c` holds the QAs of earlier stages whose questions name a c-tag
/// that `c`'s question names (the frame's [`crate::agent::ctag::TagIndex`]). A malformed
/// tag is reported and its QA gets no object edges.
fn object_rows<const W: usize>(
    frame: &AgentFrame,
    stages: &StageRows<W>,
    issues: &mut Vec<GraphIssue>,
) -> Vec<Row<W>> {
    let qas = &frame.qas;
    let index = &frame.question_tags;
    for (q, e) in index.errors() {
        if let Some(qa) = qas.get(*q) {
            issues.push(GraphIssue {
                qa: *q,
                message: format!(
                    "{}.QA.{}: question: {e}; the QA is asked without object edges",
                    frame.id(),
                    qa.stage.key()
                ),
            });
        }
    }
    let mut naming = vec![Row::<W>::EMPTY; index.distinct()];
    for q in 0..qas.len() {
        for &t in index.tags(q) {
            naming[t as usize].insert(q);
        }
    }
    qas.iter()
        .enumerate()
        .map(|(c, q)| {
            let named = index
                .tags(c)
                .iter()
                .fold(Row::EMPTY, |r, &t| r | naming[t as usize]);
            named & stages.before[q.stage as usize]
        })
        .collect()
}

/// The edges of the three kinds, sorted by (child, parent, kind), each once.
fn edge_list<const W: usize>(
    qas: &[AgentQa],
    link: &[Row<W>],
    object: &[Row<W>],
    stage_row: Row<W>,
    any: &[Row<W>],
) -> Vec<Edge> {
    let stage = |c: usize| {
        if qas[c].stage == Stage::Behavior {
            stage_row
        } else {
            Row::EMPTY
        }
    };
    let total: usize = (0..any.len())
        .map(|c| link[c].count() + object[c].count() + stage(c).count())
        .sum();
    let mut edges = Vec::with_capacity(total);
    for (c, row) in any.iter().enumerate() {
        let stage = stage(c);
        // Members ascend by parent, kinds come in their order: the edges come out sorted.
        for p in row.members() {
            for (row, kind) in [
                (link[c], EdgeKind::Link),
                (object[c], EdgeKind::Object),
                (stage, EdgeKind::Stage),
            ] {
                if row.holds(p) {
                    edges.push(Edge {
                        parent: p,
                        child: c,
                        kind,
                    });
                }
            }
        }
    }
    edges
}

/// The answering order and each QA's parents in that order. Where the QAs' own order
/// (challenge order, which is (stage, index) order) already puts every parent first, as
/// in every frame the generator writes, that is the order Kahn's algorithm would give;
/// otherwise Kahn's algorithm runs.
fn order_and_parents<const W: usize>(
    frame: &AgentFrame,
    any: &[Row<W>],
    issues: &mut Vec<GraphIssue>,
) -> (Vec<usize>, Parents) {
    let qas = &frame.qas;
    let in_key_order = qas
        .windows(2)
        .all(|w| (w[0].stage, w[0].index) < (w[1].stage, w[1].index));
    let parents_first = any
        .iter()
        .enumerate()
        .all(|(c, row)| (*row & !Row::prefix(c)).is_empty());
    if in_key_order && parents_first {
        let order = (0..qas.len()).collect();
        let total = any.iter().map(Row::count).sum();
        let parents = Parents::from_rows(any.iter().map(|r| r.members()), total);
        return (order, parents);
    }
    let children = transpose(any);
    let order = topological_order(frame, any, &children, issues);
    let parents = parent_lists(any, &children, &order);
    (order, parents)
}

/// Parents to children.
fn transpose<const W: usize>(rows: &[Row<W>]) -> Vec<Row<W>> {
    let mut t = vec![Row::EMPTY; rows.len()];
    for (r, row) in rows.iter().enumerate() {
        for i in row.members() {
            t[i].insert(r);
        }
    }
    t
}

/// Each QA's parents in answering order: filled by walking the order, so no list needs
/// sorting; parents left out of the order (a cycle) follow, by position.
fn parent_lists<const W: usize>(any: &[Row<W>], children: &[Row<W>], order: &[usize]) -> Parents {
    let n = any.len();
    let mut starts = Vec::with_capacity(n + 1);
    starts.push(0);
    for (c, row) in any.iter().enumerate() {
        starts.push(starts[c] + row.count());
    }
    let mut flat = vec![0usize; starts[n]];
    let mut fill: Vec<usize> = starts[..n].to_vec();
    let mut placed = Row::<W>::EMPTY;
    for &p in order {
        placed.insert(p);
        for c in children[p].members() {
            flat[fill[c]] = p;
            fill[c] += 1;
        }
    }
    if order.len() < n {
        for (c, row) in any.iter().enumerate() {
            for p in (*row & !placed).members() {
                flat[fill[c]] = p;
                fill[c] += 1;
            }
        }
    }
    Parents { starts, flat }
}

/// Kahn's algorithm over the parent rows, taking the ready QA with the smallest (stage,
/// index) first; a cycle leaves its QAs out and is reported. The ready QAs are a row over
/// their rank in that key, so taking the smallest is a trailing-zero count.
fn topological_order<const W: usize>(
    frame: &AgentFrame,
    parents: &[Row<W>],
    children: &[Row<W>],
    issues: &mut Vec<GraphIssue>,
) -> Vec<usize> {
    let qas = &frame.qas;
    let n = qas.len();
    let mut by_rank: Vec<usize> = (0..n).collect();
    by_rank.sort_unstable_by_key(|&q| (qas[q].stage, qas[q].index, q));
    let mut rank = vec![0usize; n];
    for (r, &q) in by_rank.iter().enumerate() {
        rank[q] = r;
    }
    let mut indegree: Vec<usize> = parents.iter().map(Row::count).collect();
    let mut ready = Row::<W>::EMPTY;
    for q in (0..n).filter(|&q| indegree[q] == 0) {
        ready.insert(rank[q]);
    }
    let mut order = Vec::with_capacity(n);
    while let Some(r) = ready.first() {
        ready.remove(r);
        let q = by_rank[r];
        order.push(q);
        for c in children[q].members() {
            indegree[c] -= 1;
            if indegree[c] == 0 {
                ready.insert(rank[c]);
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

/// The graph of a frame of at most `64 * W` QAs.
pub(super) fn build<const W: usize>(frame: &AgentFrame) -> QaGraph {
    let qas = &frame.qas;
    debug_assert!(qas.len() <= Row::<W>::CAPACITY);
    let mut issues = Vec::new();
    let stages = StageRows::<W>::new(qas);
    let link = link_rows(frame, &stages, &mut issues);
    let object = object_rows(frame, &stages, &mut issues);
    // The behaviour QA aggregates every earlier stage.
    let stage_row = stages.before[Stage::Behavior as usize];
    let any: Vec<Row<W>> = qas
        .iter()
        .enumerate()
        .map(|(c, q)| {
            let row = link[c] | object[c];
            if q.stage == Stage::Behavior {
                row | stage_row
            } else {
                row
            }
        })
        .collect();
    let edges = edge_list(qas, &link, &object, stage_row, &any);
    let (order, parents) = order_and_parents(frame, &any, &mut issues);
    QaGraph {
        edges,
        parents,
        order,
        issues,
    }
}
