//! Scenes, key frames, objects and QAs of DriveLM-nuScenes v1.1.

use indexmap::IndexMap;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// A whole file: scene token -> scene, in file order.
pub type DriveLmData = IndexMap<String, Scene>;

/// One scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// Free-text description (absent from the challenge's derived files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene_description: Option<String>,
    /// Frame token -> key frame, in file order.
    pub key_frames: IndexMap<String, KeyFrame>,
    /// Fields this version does not know, written back unchanged.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

/// One key frame: important objects, the QA graph and the camera images.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KeyFrame {
    /// c-tag (`<c1,CAM_BACK,1088.3,497.5>`) -> object (absent from derived files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub key_object_infos: Option<IndexMap<String, ObjectInfo>>,
    /// QAs by stage.
    #[serde(rename = "QA")]
    pub qa: QaSet,
    /// Camera name -> image path (null for cameras a data set does not render).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image_paths: Option<IndexMap<String, Option<String>>>,
    /// Fields this version does not know (e.g. data set extensions), written back unchanged.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

/// An important object of a key frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectInfo {
    /// "Vehicle", "Traffic element", "Pedestrian", ...
    #[serde(rename = "Category")]
    pub category: String,
    /// "Moving", "Stationary", or null.
    #[serde(rename = "Status")]
    pub status: Option<String>,
    /// e.g. "Brown SUV."
    #[serde(rename = "Visual_description")]
    pub visual_description: String,
    /// `[x_min, y_min, x_max, y_max]` in image pixels.
    #[serde(rename = "2d_bbox")]
    pub bbox_2d: Vec<f64>,
    /// Fields this version does not know.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

/// The GVQA stages whose QAs a key frame holds, in the order the graph is answered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Stage {
    /// P1: what is there.
    Perception,
    /// P2: what will it do.
    Prediction,
    /// P3: what should the ego do.
    Planning,
    /// B: the ego's behaviour.
    Behavior,
}

impl Stage {
    /// All stages in answering order (also the order of QA ids in the challenge).
    pub const ALL: [Stage; 4] = [
        Stage::Perception,
        Stage::Prediction,
        Stage::Planning,
        Stage::Behavior,
    ];

    /// The stage's key in the `QA` object.
    pub const fn key(self) -> &'static str {
        match self {
            Stage::Perception => "perception",
            Stage::Prediction => "prediction",
            Stage::Planning => "planning",
            Stage::Behavior => "behavior",
        }
    }
}

/// The QAs of a key frame, by stage.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct QaSet {
    /// P1 QAs.
    #[serde(default)]
    pub perception: Vec<Qa>,
    /// P2 QAs.
    #[serde(default)]
    pub prediction: Vec<Qa>,
    /// P3 QAs.
    #[serde(default)]
    pub planning: Vec<Qa>,
    /// B QAs.
    #[serde(default)]
    pub behavior: Vec<Qa>,
    /// Other stages a data set may add.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

impl QaSet {
    /// The QAs of one stage.
    pub fn stage(&self, s: Stage) -> &[Qa] {
        match s {
            Stage::Perception => &self.perception,
            Stage::Prediction => &self.prediction,
            Stage::Planning => &self.planning,
            Stage::Behavior => &self.behavior,
        }
    }

    /// Mutable QAs of one stage.
    pub fn stage_mut(&mut self, s: Stage) -> &mut Vec<Qa> {
        match s {
            Stage::Perception => &mut self.perception,
            Stage::Prediction => &mut self.prediction,
            Stage::Planning => &mut self.planning,
            Stage::Behavior => &mut self.behavior,
        }
    }

    /// Every QA in challenge order (perception, prediction, planning, behaviour), with its
    /// stage and its index in that order (the `index` of a `scene_frame_index` id).
    pub fn in_order(&self) -> impl Iterator<Item = (usize, Stage, &Qa)> {
        Stage::ALL
            .into_iter()
            .flat_map(move |s| self.stage(s).iter().map(move |qa| (s, qa)))
            .enumerate()
            .map(|(i, (s, qa))| (i, s, qa))
    }

    /// Number of QAs over all stages.
    pub fn len(&self) -> usize {
        Stage::ALL.iter().map(|s| self.stage(*s).len()).sum()
    }

    /// True when no stage has a QA.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One question-answer node of the graph.
///
/// `C`, `con_up`, `con_down`, `cluster` and `layer` are kept as raw JSON: DriveLM-nuScenes
/// leaves them null, DriveLM-CARLA stores `-1` or lists of `[chain, layer]` pairs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Qa {
    /// The question.
    #[serde(rename = "Q")]
    pub q: String,
    /// The answer.
    #[serde(rename = "A")]
    pub a: String,
    /// Context field (unused by the release data).
    #[serde(rename = "C", default)]
    pub c: Value,
    /// Nodes that consume this answer.
    #[serde(default)]
    pub con_up: Value,
    /// Nodes this answer depends on.
    #[serde(default)]
    pub con_down: Value,
    /// The node's chain id.
    #[serde(default)]
    pub cluster: Value,
    /// The node's layer within its chain.
    #[serde(default)]
    pub layer: Value,
    /// Challenge tags (0 accuracy, 1 GPT, 2 language, 3 match), in derived files only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tag: Option<Vec<u8>>,
    /// Fields this version does not know.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

impl Qa {
    /// A QA with no graph links and no tag.
    pub fn new(q: impl Into<String>, a: impl Into<String>) -> Self {
        Qa {
            q: q.into(),
            a: a.into(),
            c: Value::Null,
            con_up: Value::Null,
            con_down: Value::Null,
            cluster: Value::Null,
            layer: Value::Null,
            tag: None,
            extra: Map::new(),
        }
    }
}

/// What a challenge tag asks the evaluation to compute for a QA (`test_eval.json`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChallengeTag {
    /// 0: exact-match accuracy (multiple choice, yes / no).
    Accuracy,
    /// 1: the LLM judge's score.
    Judge,
    /// 2: the caption metrics (BLEU, ROUGE_L, CIDEr).
    Language,
    /// 3: the coordinate match, averaged with the judge's score.
    Match,
}

impl ChallengeTag {
    /// All tags in number order.
    pub const ALL: [ChallengeTag; 4] = [
        ChallengeTag::Accuracy,
        ChallengeTag::Judge,
        ChallengeTag::Language,
        ChallengeTag::Match,
    ];

    /// The tag of a number, if it is one.
    pub const fn from_number(n: u8) -> Option<ChallengeTag> {
        match n {
            0 => Some(ChallengeTag::Accuracy),
            1 => Some(ChallengeTag::Judge),
            2 => Some(ChallengeTag::Language),
            3 => Some(ChallengeTag::Match),
            _ => None,
        }
    }

    /// The number written in the files.
    pub const fn number(self) -> u8 {
        self as u8
    }

    /// The tags of a `tag` list, or the first number that is not a tag.
    pub fn parse_list(numbers: &[u8]) -> Result<Vec<ChallengeTag>, u8> {
        numbers
            .iter()
            .map(|&n| ChallengeTag::from_number(n).ok_or(n))
            .collect()
    }
}

impl Qa {
    /// The QA's challenge tags (`None` without a `tag`), or the first number that is not
    /// a tag.
    pub fn challenge_tags(&self) -> Option<Result<Vec<ChallengeTag>, u8>> {
        self.tag.as_deref().map(ChallengeTag::parse_list)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = r#"{
    "scene-1": {
        "scene_description": "A street.",
        "key_frames": {
            "frame-1": {
                "key_object_infos": {
                    "<c1,CAM_FRONT,800.0,450.0>": {
                        "Category": "Vehicle",
                        "Status": null,
                        "Visual_description": "Red car.",
                        "2d_bbox": [700.0, 400.0, 900.0, 500.0],
                        "Depth": 12.5
                    }
                },
                "QA": {
                    "perception": [{"Q": "q1", "A": "a1", "C": null, "con_up": null, "con_down": null, "cluster": null, "layer": null}],
                    "prediction": [],
                    "planning": [{"Q": "q2", "A": "a2", "C": null, "con_up": [[6, 0]], "con_down": -1, "cluster": 4, "layer": 3, "tag": [1]}],
                    "behavior": [{"Q": "q3", "A": "a3", "C": null, "con_up": null, "con_down": null, "cluster": null, "layer": null}],
                    "motion": [{"Q": "m", "A": "n"}]
                },
                "image_paths": {"CAM_FRONT": "img.png", "CAM_BACK": null},
                "ego_future": [[0, 1]]
            }
        }
    }
}"#;

    #[test]
    fn keeps_unknown_fields_and_order() {
        let data: DriveLmData = serde_json::from_str(SAMPLE).unwrap();
        let f = &data["scene-1"].key_frames["frame-1"];
        assert_eq!(f.extra["ego_future"], serde_json::json!([[0, 1]]));
        assert!(f.qa.extra.contains_key("motion"));
        let obj = &f.key_object_infos.as_ref().unwrap()["<c1,CAM_FRONT,800.0,450.0>"];
        assert_eq!(obj.extra["Depth"], serde_json::json!(12.5));
        let ids: Vec<(usize, Stage, &str)> =
            f.qa.in_order()
                .map(|(i, s, q)| (i, s, q.q.as_str()))
                .collect();
        assert_eq!(
            ids,
            vec![
                (0, Stage::Perception, "q1"),
                (1, Stage::Planning, "q2"),
                (2, Stage::Behavior, "q3")
            ]
        );
        assert_eq!(f.qa.planning[0].tag, Some(vec![1]));
        let again: DriveLmData =
            serde_json::from_str(&serde_json::to_string(&data).unwrap()).unwrap();
        assert_eq!(again, data);
    }
}
