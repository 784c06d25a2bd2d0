//! The files a finished run writes beside its records, each atomically:
//!
//! - `output.json`: the predictions in the official challenge format, a list of
//!   `{"id", "question", "answer", "gt_answer"}` (as the official baseline's sample); a QA
//!   without an answer (its error item is in `frames.jsonl`) has the answer `""`, which
//!   every metric counts as wrong;
//! - `questions.json`: the asked QAs as an evaluation file (`test_eval.json` form), the
//!   ground truth `drivelm eval` scores `output.json` against; written when the selection
//!   gives challenge tags;
//! - `trajectories.json`: the plans in the trajectory-file format of `drivelm analyze`
//!   (plan, truth, the agents' true future boxes);
//! - `scores.json`: the run's summary and, with tags, the `drivelm eval` report.

use super::record::FrameRecord;
use crate::dataset::motion::MotionFrame;
use anyhow::Result;
use serde::Serialize;
use serde_json::{json, Value};
use std::path::Path;

/// `output.json`.
pub const OUTPUT: &str = "output.json";
/// `questions.json`.
pub const QUESTIONS: &str = "questions.json";
/// `trajectories.json`.
pub const TRAJECTORIES: &str = "trajectories.json";
/// `scores.json`.
pub const SCORES: &str = "scores.json";

#[derive(Serialize)]
struct Prediction<'a> {
    id: &'a str,
    question: &'a str,
    answer: &'a str,
    gt_answer: &'a str,
}

/// Writes `output.json`.
pub fn write_predictions(dir: &Path, records: &[&FrameRecord]) -> Result<()> {
    let preds: Vec<Prediction<'_>> = records
        .iter()
        .flat_map(|r| r.qas.iter())
        .map(|q| Prediction {
            id: &q.id,
            question: &q.question,
            answer: q.answer.as_deref().unwrap_or(""),
            gt_answer: &q.truth,
        })
        .collect();
    crate::atomic::write_json_atomic(&dir.join(OUTPUT), &preds)
}

fn agent_json(a: &crate::dataset::motion::AgentMotion) -> Value {
    let mut last = a.current;
    let forecast: Vec<[f64; 3]> = (0..drivelm_core::HORIZON)
        .map(|i| {
            if let Some(Some(p)) = a.future.get(i) {
                last = *p;
            }
            last
        })
        .collect();
    json!({"id": a.id, "length": a.length, "width": a.width, "forecast": forecast})
}

/// Writes `trajectories.json` for the frames that were planned.
pub fn write_trajectories(
    dir: &Path,
    records: &[&FrameRecord],
    motion: &[Option<&MotionFrame>],
) -> Result<()> {
    let mut footprint = Value::Null;
    let cases: Vec<Value> = records
        .iter()
        .zip(motion)
        .filter_map(|(r, m)| Some((r, r.motion.as_ref()?, (*m)?)))
        .map(|(r, plan, m)| {
            if footprint.is_null() {
                footprint = serde_json::to_value(m.ego.footprint()).unwrap_or_default();
            }
            json!({
                "id": r.id(),
                "plan": plan.plan,
                "truth": plan.truth,
                "agents": m.agents.iter().map(agent_json).collect::<Vec<_>>(),
            })
        })
        .collect();
    let file = json!({
        "config": {"thresholds": null, "tokenizer": null, "footprint": footprint},
        "trajectories": cases,
    });
    crate::atomic::write_json_atomic(&dir.join(TRAJECTORIES), &file)
}
