//! What the agent answers for one key frame: the selected QAs (as asked, with their ground
//! truth and graph metadata), the camera images, the c-tagged objects and the motion record.

use super::ctag::TagIndex;
use super::record::ObjectRecord;
use super::text::SharedStr;
use crate::dataset::motion::MotionFrame;
use crate::dataset::{KeyFrame, Qa, Stage};
use serde_json::Value;
use std::sync::Arc;

/// A `(chain, layer)` node id of DriveLM-CARLA's graph (`cluster`, `layer`).
pub type NodeId = (u8, u8);

/// One QA to answer.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentQa {
    /// Index in the frame's selected QAs in challenge order (the `index` of its id).
    pub index: usize,
    /// The challenge id, `scene_frame_index`. Shared (as are the texts below, all in one
    /// buffer per frame) so that the records of a run hold the data's strings without
    /// copying them.
    pub id: SharedStr,
    /// Stage.
    pub stage: Stage,
    /// The question as asked (multiple-choice options included where the selection made it
    /// multiple choice). Changed through [`AgentFrame::set_question`], which keeps the
    /// frame's index of c-tags in step.
    pub question: SharedStr,
    /// The ground-truth answer in the same form (a letter for multiple choice).
    pub truth: SharedStr,
    /// Challenge tags, when the selection gives them.
    pub tags: Option<Arc<[u8]>>,
    /// The node id, when the data has one.
    pub node: Option<NodeId>,
    /// Nodes this QA depends on (`con_down`): [`AgentFrame::con_down`] reads them.
    pub con_down: Span,
    /// Nodes that consume this QA (`con_up`): [`AgentFrame::con_up`] reads them.
    pub con_up: Span,
    /// The objects the QA is about (`object_tags` of generated data), if given: an index
    /// of [`AgentFrame::object_sets`], the same for QAs about the same objects.
    pub object_set: Option<u32>,
}

/// A run of [`AgentFrame::links`]. The graph metadata of a frame's QAs lives in the
/// frame's arenas rather than in a heap block per QA: the graph reads it for every QA of
/// every frame, and a pointer per QA to follow was most of the graph's time (a cache miss
/// each, measured with the `agent_speed` bench).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Span {
    /// First entry.
    pub start: u32,
    /// Entries.
    pub len: u32,
}

impl Span {
    fn range(self) -> std::ops::Range<usize> {
        let start = self.start as usize;
        start..start + self.len as usize
    }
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
    /// The c-tagged objects in file order, in the form a run records them (shared by the
    /// records of every run over the frame).
    pub objects: Arc<[ObjectRecord]>,
    /// The motion-stage record (generated data only).
    pub motion: Option<MotionFrame>,
    /// Problems found while reading the frame (its motion record), reported in the run.
    pub input_errors: Vec<String>,
    /// Every QA's `con_down` then `con_up` nodes, in QA order ([`AgentQa::con_down`]).
    pub links: Vec<NodeId>,
    /// The distinct `object_tags` sets of the QAs ([`AgentQa::object_set`]).
    pub object_sets: Vec<Vec<String>>,
    /// The c-tags each question names, by QA position (the graph's object edges).
    pub question_tags: TagIndex,
}

impl AgentFrame {
    /// The nodes QA `qa` (a position) depends on.
    pub fn con_down(&self, qa: usize) -> &[NodeId] {
        self.span(self.qas[qa].con_down)
    }

    /// The nodes that consume QA `qa`.
    pub fn con_up(&self, qa: usize) -> &[NodeId] {
        self.span(self.qas[qa].con_up)
    }

    /// The objects QA `qa` is about, when the data says.
    pub fn object_tags(&self, qa: usize) -> Option<&[String]> {
        let set = self.qas[qa].object_set?;
        self.object_sets.get(set as usize).map(Vec::as_slice)
    }

    /// Replaces QA `qa`'s question (nothing when there is no such QA) and indexes the
    /// questions' c-tags again.
    pub fn set_question(&mut self, qa: usize, question: impl Into<SharedStr>) {
        if let Some(q) = self.qas.get_mut(qa) {
            q.question = question.into();
            self.question_tags = TagIndex::of(&self.qas);
        }
    }

    fn span(&self, s: Span) -> &[NodeId] {
        self.links.get(s.range()).unwrap_or_default()
    }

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

/// Appends `[[chain, layer], ...]` (or `-1` / null: none) as node ids to `arena`; entries of
/// another shape are ignored (DriveLM-nuScenes leaves the links null).
fn push_links(v: &Value, arena: &mut Vec<NodeId>) -> Span {
    let start = arena.len();
    if let Some(a) = v.as_array() {
        arena.extend(a.iter().filter_map(node_id));
    }
    span(start, arena.len())
}

fn span(start: usize, end: usize) -> Span {
    // A frame holds at most a few thousand links: u32 is far from its limit.
    Span {
        start: start as u32,
        len: (end - start) as u32,
    }
}

/// The index of `tags` in `sets`, added when new.
fn intern(sets: &mut Vec<Vec<String>>, tags: Vec<String>) -> u32 {
    let at = sets.iter().position(|s| *s == tags).unwrap_or_else(|| {
        sets.push(tags);
        sets.len() - 1
    });
    at as u32
}

fn small(v: &Value) -> Option<u8> {
    v.as_u64().and_then(|n| u8::try_from(n).ok())
}

/// The arenas a frame's QAs are read into.
#[derive(Debug, Default)]
pub struct Arenas {
    /// [`AgentFrame::links`].
    pub links: Vec<NodeId>,
    /// [`AgentFrame::object_sets`].
    pub object_sets: Vec<Vec<String>>,
}

impl AgentQa {
    /// The agent's view of a data set QA at `index` of `stage`, with its `[id, question,
    /// answer]` texts as shared slices ([`SharedStr::join`]); its links and objects go to
    /// the frame's `arenas`.
    pub fn of(
        [id, question, truth]: [SharedStr; 3],
        index: usize,
        stage: Stage,
        qa: &Qa,
        arenas: &mut Arenas,
    ) -> AgentQa {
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
            id,
            stage,
            question,
            truth,
            tags: qa.tag.as_deref().map(Arc::from),
            node,
            con_down: push_links(&qa.con_down, &mut arenas.links),
            con_up: push_links(&qa.con_up, &mut arenas.links),
            object_set: object_tags.map(|t| intern(&mut arenas.object_sets, t)),
        }
    }
}

impl AgentFrame {
    /// A frame whose QAs are `qas` (already selected, possibly converted), with the images,
    /// objects and motion record of `source`.
    pub fn new(scene: &str, frame: &str, qas: &crate::dataset::QaSet, source: &KeyFrame) -> Self {
        let mut arenas = Arenas::default();
        let list: Vec<_> = qas.in_order().collect();
        let ids: Vec<String> = list.iter().map(|(i, ..)| qa_id(scene, frame, *i)).collect();
        let texts = SharedStr::join(
            list.iter()
                .zip(&ids)
                .flat_map(|((_, _, qa), id)| [id.as_str(), qa.q.as_str(), qa.a.as_str()]),
        );
        let mut texts = texts.into_iter();
        let mut next = || texts.next().unwrap_or_else(|| SharedStr::from(""));
        let qas: Vec<AgentQa> = list
            .iter()
            .map(|&(i, stage, qa)| AgentQa::of([next(), next(), next()], i, stage, qa, &mut arenas))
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
            .map(|(tag, o)| ObjectRecord {
                tag: tag.clone(),
                category: o.category.clone(),
                description: o.visual_description.clone(),
                bbox: o.bbox_2d.clone(),
            })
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
            question_tags: TagIndex::of(&qas),
            qas,
            images,
            objects,
            motion,
            input_errors,
            links: arenas.links,
            object_sets: arenas.object_sets,
        }
    }
}
