//! Prediction files: `output.json`, a list of `{id, question, gt_answer, answer}` where
//! `id` is `scene_frame_index` (index over the frame's QAs in challenge order).

use crate::json::JsonError;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::path::Path;

/// One predicted answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// `scene_frame_index`.
    pub id: String,
    /// The question as asked (may carry an `<image>\n` prefix).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub question: Option<String>,
    /// The ground-truth answer, when the file carries it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gt_answer: Option<String>,
    /// The model's answer.
    pub answer: String,
    /// Fields this version does not know.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

/// Reads a prediction file (a JSON list).
pub fn read_predictions(path: &Path) -> Result<Vec<Prediction>, JsonError> {
    crate::json::read(path)
}
