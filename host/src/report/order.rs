//! The order the agent answered a frame's QAs in (recorded by the runner), and the stage
//! and id index of a QA, so the tables read as the run asked.

use crate::agent::record::FrameRecord;
use crate::dataset::Stage;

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

/// The record's answering order when it is a permutation of its QAs (what the runner
/// writes), else the QAs in file order.
pub fn answering_order(r: &FrameRecord) -> Vec<usize> {
    let n = r.qas.len();
    let mut seen = vec![false; n];
    let valid = r.order.len() == n
        && r.order
            .iter()
            .all(|&q| q < n && !std::mem::replace(&mut seen[q], true));
    if valid {
        r.order.clone()
    } else {
        (0..n).collect()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::agent::record::QaRecord;

    pub(crate) fn qa(i: usize, stage: Stage) -> QaRecord {
        QaRecord {
            id: format!("s_f_{i}").into(),
            stage,
            node: None,
            question: format!("question {i}").into(),
            truth: "yes".into(),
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

    #[test]
    fn the_recorded_order_is_used_when_it_is_a_permutation() {
        let mut r: FrameRecord = serde_json::from_value(serde_json::json!({
            "scene": "s", "frame": "f", "complete": true, "images": [], "objects": [],
            "qas": [], "edges": [], "order": [], "behavior": null, "motion": null,
            "issues": [], "seconds": {"qa": [0.0, 0.0, 0.0, 0.0], "motion": 0.0},
            "tokens": {"prompt": [0, 0, 0, 0], "completion": [0, 0, 0, 0]}
        }))
        .unwrap();
        r.qas = vec![
            qa(0, Stage::Perception),
            qa(1, Stage::Perception),
            qa(2, Stage::Behavior),
        ];
        r.order = vec![1, 0, 2];
        assert_eq!(answering_order(&r), [1, 0, 2]);
        r.order = vec![1, 1, 2];
        assert_eq!(answering_order(&r), [0, 1, 2]);
        r.order = vec![0, 1];
        assert_eq!(answering_order(&r), [0, 1, 2]);
        assert_eq!(id_index("a_b_17", 3), 17);
        assert_eq!(id_index("odd", 3), 3);
    }
}
