//! A lean, read-only view of the files `drivelm eval` reads: only the fields the
//! evaluation uses, deserialised straight into typed values (unknown fields are skipped
//! while parsing, not buffered), which reads large files several times faster than the
//! full round-trip types of [`super::frame`]. Texts borrow from the file's bytes unless
//! they hold escapes.

use indexmap::IndexMap;
use serde::Deserialize;
use std::borrow::Cow;

/// An evaluation file (`test_eval.json`): scene -> frames, in file order.
pub type EvalData<'a> = IndexMap<String, EvalScene<'a>>;

/// A scene of an evaluation file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct EvalScene<'a> {
    /// Frame token -> frame, in file order.
    #[serde(borrow)]
    pub key_frames: IndexMap<String, EvalFrame<'a>>,
}

/// A key frame of an evaluation file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct EvalFrame<'a> {
    /// QAs by stage.
    #[serde(rename = "QA", borrow)]
    pub qa: EvalQaSet<'a>,
}

/// The QAs of a frame, by stage.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
pub struct EvalQaSet<'a> {
    /// P1 QAs.
    #[serde(default, borrow)]
    pub perception: Vec<EvalQa<'a>>,
    /// P2 QAs.
    #[serde(default, borrow)]
    pub prediction: Vec<EvalQa<'a>>,
    /// P3 QAs.
    #[serde(default, borrow)]
    pub planning: Vec<EvalQa<'a>>,
    /// B QAs.
    #[serde(default, borrow)]
    pub behavior: Vec<EvalQa<'a>>,
}

impl<'a> EvalQaSet<'a> {
    /// The QAs of one stage.
    pub fn stage(&self, s: super::Stage) -> &[EvalQa<'a>] {
        match s {
            super::Stage::Perception => &self.perception,
            super::Stage::Prediction => &self.prediction,
            super::Stage::Planning => &self.planning,
            super::Stage::Behavior => &self.behavior,
        }
    }

    /// Every QA in challenge order with its stage and index (as [`super::QaSet::in_order`]).
    pub fn in_order(&self) -> impl Iterator<Item = (usize, super::Stage, &EvalQa<'a>)> {
        super::Stage::ALL
            .into_iter()
            .flat_map(move |s| self.stage(s).iter().map(move |qa| (s, qa)))
            .enumerate()
            .map(|(i, (s, qa))| (i, s, qa))
    }
}

/// A QA of an evaluation file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct EvalQa<'a> {
    /// The question.
    #[serde(rename = "Q", borrow)]
    pub q: Cow<'a, str>,
    /// The answer.
    #[serde(rename = "A", borrow)]
    pub a: Cow<'a, str>,
    /// Challenge tags.
    #[serde(default)]
    pub tag: Option<Vec<u8>>,
}

impl EvalQa<'_> {
    /// The QA's challenge tags, or the first number that is not a tag.
    pub fn challenge_tags(&self) -> Option<Result<Vec<super::ChallengeTag>, u8>> {
        self.tag.as_deref().map(super::ChallengeTag::parse_list)
    }
}

/// A predicted answer: the id and the answer (other fields are not read).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct PredictedAnswer<'a> {
    /// `scene_frame_index`.
    #[serde(borrow)]
    pub id: Cow<'a, str>,
    /// The model's answer.
    #[serde(borrow)]
    pub answer: Cow<'a, str>,
}
