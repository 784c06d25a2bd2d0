//! The order the agent answered a frame's QAs in, recovered from the record's edges: the
//! graph's own rule ([`crate::agent::graph::QaGraph`]: Kahn's algorithm taking the ready QA
//! with the smallest stage, then data index, first), so the table reads as the run asked.

use crate::agent::graph::Edge;
use crate::agent::record::QaRecord;
use crate::dataset::Stage;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Position of a stage in [`Stage::ALL`] (P1 = 0 .. B = 3).
pub fn stage_index(s: Stage) -> usize {
    Stage::ALL.iter().position(|x| *x == s).unwrap_or(0)
}

/// The index a QA id ends with (`scene_frame_INDEX`), else `fallback`.
pub fn id_index(id: &str, fallback: usize) -> usize {
    id.rsplit('_')
        .next()
        .and_then(|s| s.parse().ok())
        .unwrap_or(fallback)
}

/// The answering order of `qas` (positions). Edges naming a position out of range are
/// ignored; QAs a cycle leaves unordered (a cyclic frame is recorded unasked) follow in
/// (stage, index) order, so every QA appears exactly once.
pub fn answering_order(qas: &[QaRecord], edges: &[Edge]) -> Vec<usize> {
    let n = qas.len();
    let key = |q: usize| (stage_index(qas[q].stage), id_index(&qas[q].id, q), q);
    let mut indegree = vec![0usize; n];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut pairs: Vec<(usize, usize)> = edges
        .iter()
        .filter(|e| e.parent < n && e.child < n && e.parent != e.child)
        .map(|e| (e.parent, e.child))
        .collect();
    // An edge of two kinds between the same QAs is one dependency.
    pairs.sort_unstable();
    pairs.dedup();
    for (p, c) in pairs {
        indegree[c] += 1;
        children[p].push(c);
    }
    let mut ready: BinaryHeap<_> = (0..n)
        .filter(|&q| indegree[q] == 0)
        .map(|q| Reverse(key(q)))
        .collect();
    let mut order = Vec::with_capacity(n);
    let mut placed = vec![false; n];
    while let Some(Reverse((_, _, q))) = ready.pop() {
        order.push(q);
        placed[q] = true;
        for &c in &children[q] {
            indegree[c] -= 1;
            if indegree[c] == 0 {
                ready.push(Reverse(key(c)));
            }
        }
    }
    let mut rest: Vec<usize> = (0..n).filter(|&q| !placed[q]).collect();
    rest.sort_by_key(|&q| key(q));
    order.extend(rest);
    order
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::agent::graph::EdgeKind;

    pub(crate) fn qa(i: usize, stage: Stage) -> QaRecord {
        QaRecord {
            id: format!("s_f_{i}"),
            stage,
            node: None,
            question: format!("question {i}"),
            truth: "yes".to_string(),
            tags: None,
            context: Vec::new(),
            answer: Some("yes".to_string()),
            error: None,
            seconds: 0.0,
            prompt_tokens: 0,
            completion_tokens: 0,
            cached: false,
        }
    }

    fn edge(parent: usize, child: usize) -> Edge {
        Edge {
            parent,
            child,
            kind: EdgeKind::Link,
        }
    }

    #[test]
    fn parents_come_first_then_stage_and_index() {
        let qas = vec![
            qa(0, Stage::Perception),
            qa(1, Stage::Perception),
            qa(2, Stage::Perception),
            qa(3, Stage::Behavior),
        ];
        // 0 waits for 2 within P1; out-of-range and self edges are ignored.
        let edges = [edge(2, 0), edge(0, 3), edge(9, 1), edge(1, 1)];
        assert_eq!(answering_order(&qas, &edges), [1, 2, 0, 3]);
        // A cycle leaves its QAs to the end, in (stage, index) order.
        assert_eq!(
            answering_order(&qas, &[edge(0, 1), edge(1, 0)]),
            [2, 3, 0, 1]
        );
        assert_eq!(id_index("a_b_17", 3), 17);
        assert_eq!(id_index("odd", 3), 3);
    }
}
