//! A lean, read-only view of the files `drivelm eval` reads: only the fields the
//! evaluation uses, deserialised straight into typed values (unknown fields are skipped
//! while parsing, not buffered), which reads large files several times faster than the
//! full round-trip types of [`super::frame`].

use indexmap::IndexMap;
use serde::Deserialize;

/// An evaluation file (`test_eval.json`): scene -> frames, in file order.
pub type EvalData = IndexMap<String, EvalScene>;

/// A scene of an evaluation file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct EvalScene {
    /// Frame token -> frame, in file order.
    pub key_frames: IndexMap<String, EvalFrame>,
}

/// A key frame of an evaluation file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct EvalFrame {
    /// QAs by stage.
    #[serde(rename = "QA")]
    pub qa: EvalQaSet,
}

/// The QAs of a frame, by stage.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
pub struct EvalQaSet {
    /// P1 QAs.
    #[serde(default)]
    pub perception: Vec<EvalQa>,
    /// P2 QAs.
    #[serde(default)]
    pub prediction: Vec<EvalQa>,
    /// P3 QAs.
    #[serde(default)]
    pub planning: Vec<EvalQa>,
    /// B QAs.
    #[serde(default)]
    pub behavior: Vec<EvalQa>,
}

impl EvalQaSet {
    /// The QAs of one stage.
    pub fn stage(&self, s: super::Stage) -> &[EvalQa] {
        match s {
            super::Stage::Perception => &self.perception,
            super::Stage::Prediction => &self.prediction,
            super::Stage::Planning => &self.planning,
            super::Stage::Behavior => &self.behavior,
        }
    }

    /// Every QA in challenge order with its stage and index (as [`super::QaSet::in_order`]).
    pub fn in_order(&self) -> impl Iterator<Item = (usize, super::Stage, &EvalQa)> {
        super::Stage::ALL
            .into_iter()
            .flat_map(move |s| self.stage(s).iter().map(move |qa| (s, qa)))
            .enumerate()
            .map(|(i, (s, qa))| (i, s, qa))
    }
}

/// A QA of an evaluation file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct EvalQa {
    /// The question.
    #[serde(rename = "Q")]
    pub q: String,
    /// The answer.
    #[serde(rename = "A")]
    pub a: String,
    /// Challenge tags.
    #[serde(default)]
    pub tag: Option<Vec<u8>>,
}

impl EvalQa {
    /// The QA's challenge tags, or the first number that is not a tag.
    pub fn challenge_tags(&self) -> Option<Result<Vec<super::ChallengeTag>, u8>> {
        self.tag.as_ref().map(|t| {
            t.iter()
                .map(|&n| super::ChallengeTag::from_number(n).ok_or(n))
                .collect()
        })
    }
}

/// A predicted answer: the id and the answer (other fields are not read).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct PredictedAnswer {
    /// `scene_frame_index`.
    pub id: String,
    /// The model's answer.
    pub answer: String,
}
