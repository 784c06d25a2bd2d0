//! What the agent answers for one key frame: the selected QAs (as asked, with their ground
//! truth and graph metadata), the camera images, the c-tagged objects and the motion record.

use crate::dataset::motion::MotionFrame;
use crate::dataset::{KeyFrame, ObjectInfo, Qa, Stage};
use serde_json::Value;
use std::sync::Arc;

/// A `(chain, layer)` node id of DriveLM-CARLA's graph (`cluster`, `layer`).
pub type NodeId = (u8, u8);

/// One QA to answer.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentQa {
    /// Index in the frame's selected QAs in challenge order (the `index` of its id).
    pub index: usize,
    /// The challenge id, `scene_frame_index`. Shared (as are the texts below) so that the
    /// records of a run hold the data's strings without copying them.
    pub id: Arc<str>,
    /// Stage.
    pub stage: Stage,
    /// The question as asked (multiple-choice options included where the selection made it
    /// multiple choice).
    pub question: Arc<str>,
    /// The ground-truth answer in the same form (a letter for multiple choice).
    pub truth: Arc<str>,
    /// Challenge tags, when the selection gives them.
    pub tags: Option<Arc<[u8]>>,
    /// The node id, when the data has one.
    pub node: Option<NodeId>,
    /// Nodes this QA depends on (`con_down`), when the data has them.
    pub con_down: Vec<NodeId>,
    /// Nodes that consume this QA (`con_up`), when the data has them.
    pub con_up: Vec<NodeId>,
    /// The objects the QA is about (`object_tags` of generated data), if given.
    pub object_tags: Option<Vec<String>>,
}

/// One key frame to answer.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentFrame {
    /// Scene token.
    pub scene: String,
    /// Frame token.
    pub frame: String,
    /// The selected QAs, in challenge order.
    pub qas: Vec<AgentQa>,
    /// Camera -> image path as the data gives it (cameras without an image left out).
    pub images: Vec<(String, String)>,
    /// c-tag -> object, in file order.
    pub objects: Vec<(String, ObjectInfo)>,
    /// The motion-stage record (generated data only).
    pub motion: Option<MotionFrame>,
    /// Problems found while reading the frame (its motion record), reported in the run.
    pub input_errors: Vec<String>,
}

impl AgentFrame {
    /// The id of QA `index`: `scene_frame_index`, as the challenge numbers them.
    pub fn qa_id(&self, index: usize) -> String {
        qa_id(&self.scene, &self.frame, index)
    }

    /// The frame's id, `scene_frame`.
    pub fn id(&self) -> String {
        format!("{}_{}", self.scene, self.frame)
    }
}

/// `scene_frame_index`.
fn qa_id(scene: &str, frame: &str, index: usize) -> String {
    format!("{scene}_{frame}_{index}")
}

fn node_id(v: &Value) -> Option<NodeId> {
    let a = v.as_array()?;
    match a.as_slice() {
        [c, l] => Some((
            u8::try_from(c.as_u64()?).ok()?,
            u8::try_from(l.as_u64()?).ok()?,
        )),
        _ => None,
    }
}

/// `[[chain, layer], ...]` or `-1` / null as node ids (entries of another shape are
/// ignored: DriveLM-nuScenes leaves the links null).
fn links(v: &Value) -> Vec<NodeId> {
    v.as_array()
        .map(|a| a.iter().filter_map(node_id).collect())
        .unwrap_or_default()
}

fn small(v: &Value) -> Option<u8> {
    v.as_u64().and_then(|n| u8::try_from(n).ok())
}

impl AgentQa {
    /// The agent's view of a data set QA at `index` of `stage`, with challenge id `id`.
    pub fn of(id: String, index: usize, stage: Stage, qa: &Qa) -> AgentQa {
        let node = match (small(&qa.cluster), small(&qa.layer)) {
            (Some(c), Some(l)) => Some((c, l)),
            _ => None,
        };
        let object_tags = qa.extra.get("object_tags").and_then(|v| {
            v.as_array().map(|a| {
                a.iter()
                    .filter_map(|t| t.as_str().map(str::to_string))
                    .collect()
            })
        });
        AgentQa {
            index,
            id: id.into(),
            stage,
            question: qa.q.as_str().into(),
            truth: qa.a.as_str().into(),
            tags: qa.tag.as_deref().map(Arc::from),
            node,
            con_down: links(&qa.con_down),
            con_up: links(&qa.con_up),
            object_tags,
        }
    }
}

impl AgentFrame {
    /// A frame whose QAs are `qas` (already selected, possibly converted), with the images,
    /// objects and motion record of `source`.
    pub fn new(scene: &str, frame: &str, qas: &crate::dataset::QaSet, source: &KeyFrame) -> Self {
        let qas = qas
            .in_order()
            .map(|(i, stage, qa)| AgentQa::of(qa_id(scene, frame, i), i, stage, qa))
            .collect();
        let images = source
            .image_paths
            .iter()
            .flatten()
            .filter_map(|(cam, p)| p.as_ref().map(|p| (cam.clone(), p.clone())))
            .collect();
        let objects = source
            .key_object_infos
            .iter()
            .flatten()
            .map(|(t, o)| (t.clone(), o.clone()))
            .collect();
        let mut input_errors = Vec::new();
        let motion = match crate::dataset::motion::motion_of(source) {
            Ok(m) => m,
            Err(e) => {
                input_errors.push(format!(
                    "{scene}.key_frames.{frame}.{}: {e}",
                    crate::dataset::motion::MOTION_KEY
                ));
                None
            }
        };
        AgentFrame {
            scene: scene.to_string(),
            frame: frame.to_string(),
            qas,
            images,
            objects,
            motion,
            input_errors,
        }
    }
}
