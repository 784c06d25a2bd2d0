//! What a run records per key frame (one JSON line of `frames.jsonl` each): every QA as it
//! was asked, with its context parents, its answer or error, time and tokens; the graph's
//! edges; the behaviour read from the B answer; the motion plan. The report and the scores
//! are computed from these records alone.

use super::behavior::BehaviorSource;
use super::graph::Edge;
use super::motion::MotionRecord;
use super::text::SharedStr;
use crate::dataset::Stage;
use drivelm_core::behavior::Behavior;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Why a QA has no answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorKind {
    /// The backend failed.
    Backend,
    /// Not asked: a context parent has no answer, or the frame could not be asked.
    NotAsked,
}

/// A QA's error item.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct QaError {
    /// What kind of failure.
    pub kind: ErrorKind,
    /// The message.
    pub message: String,
    /// Whether a resumed run asks again.
    pub transient: bool,
}

/// One QA of a frame record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QaRecord {
    /// `scene_frame_index`. The texts are shared with the frame the run read.
    pub id: SharedStr,
    /// Stage.
    pub stage: Stage,
    /// `(chain, layer)` node id, when the data has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub node: Option<(u8, u8)>,
    /// The question as asked (without context).
    pub question: SharedStr,
    /// The ground truth.
    pub truth: SharedStr,
    /// Challenge tags, when the selection has them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tags: Option<Arc<[u8]>>,
    /// Context parents (positions in the frame's QAs), in the order the prompt holds them.
    pub context: Vec<usize>,
    /// The answer, when there is one.
    pub answer: Option<String>,
    /// The error item, when there is no answer.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<QaError>,
    /// Backend time, seconds.
    pub seconds: f64,
    /// Prompt tokens (as the backend counts them).
    pub prompt_tokens: u64,
    /// Answer tokens.
    pub completion_tokens: u64,
    /// Answered from a response cache.
    #[serde(default)]
    pub cached: bool,
}

/// The behaviour read from the frame's B answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BehaviorRecord {
    /// The B QA (position in the frame's QAs).
    pub qa: usize,
    /// The true behaviour (of the motion record, else read from the ground-truth answer).
    pub truth: Option<Behavior>,
    /// The behaviour read from the answer.
    pub predicted: Option<Behavior>,
    /// How it was read.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<BehaviorSource>,
    /// Why the answer could not be read (the error item, with the raw answer in the QA).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// An image of the frame.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ImageRecord {
    /// Camera.
    pub camera: String,
    /// The file the run read (resolved path).
    pub path: String,
}

/// A c-tagged object of the frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectRecord {
    /// The c-tag.
    pub tag: String,
    /// Category.
    pub category: String,
    /// Visual description.
    pub description: String,
    /// `[x_min, y_min, x_max, y_max]` in image pixels.
    pub bbox: Vec<f64>,
}

/// Seconds spent per stage of one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StageSeconds {
    /// Backend time of P1, P2, P3 and B QAs.
    pub qa: [f64; 4],
    /// M: planning.
    pub motion: f64,
}

/// Tokens per stage of one frame (P1, P2, P3, B).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StageTokens {
    /// Prompt tokens.
    pub prompt: [u64; 4],
    /// Answer tokens.
    pub completion: [u64; 4],
}

/// One key frame's record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameRecord {
    /// Scene token.
    pub scene: String,
    /// Frame token.
    pub frame: String,
    /// False when something a resumed run should redo failed.
    pub complete: bool,
    /// Images.
    pub images: Vec<ImageRecord>,
    /// c-tagged objects (shared with the frame the run read).
    pub objects: Arc<[ObjectRecord]>,
    /// The QAs in challenge order.
    pub qas: Vec<QaRecord>,
    /// The graph's edges.
    pub edges: Vec<Edge>,
    /// The answering order (positions in `qas`): parents first, stage by stage; QAs a
    /// cycle left unasked follow in (stage, index) order, so each appears once.
    pub order: Vec<usize>,
    /// The behaviour, when the frame has a B QA.
    pub behavior: Option<BehaviorRecord>,
    /// The motion plan, when the frame has a motion record.
    pub motion: Option<MotionRecord>,
    /// Input problems of the frame (error items that are not a QA's).
    pub issues: Vec<String>,
    /// Time per stage.
    pub seconds: StageSeconds,
    /// Tokens per stage.
    pub tokens: StageTokens,
}

impl FrameRecord {
    /// The frame's id, `scene_frame`.
    pub fn id(&self) -> String {
        format!("{}_{}", self.scene, self.frame)
    }
}
