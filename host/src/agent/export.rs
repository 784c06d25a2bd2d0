//! Teacher-forcing pairs for training any model on the graph: each QA's prompt with its
//! context filled from the *ground-truth* answers of its context parents (the training
//! counterpart of `gt` context; `none` gives bare questions), its answer and its images,
//! one JSON object per line:
//!
//! ```json
//! {"id": "scene_frame_3", "stage": "prediction", "prompt": "Context: Q: ... A: ...\nQuestion: ...",
//!  "answer": "...", "images": [{"camera": "CAM_FRONT", "path": "data/train/s/f.png"}]}
//! ```

use super::ego::{ego_answer, ego_pair};
use super::frame::AgentFrame;
use super::graph::QaGraph;
use super::prompt::{self, ContextMode, ContextPair};
use super::run::ImageResolver;
use crate::dataset::Stage;
use serde::Serialize;
use std::io::Write;
use std::path::Path;

#[derive(Serialize)]
struct Pair<'a> {
    id: String,
    stage: Stage,
    prompt: String,
    answer: &'a str,
    images: Vec<Image>,
}

#[derive(Serialize)]
struct Image {
    camera: String,
    path: String,
}

/// A frame's teacher-forcing prompts, and what they lack.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FramePrompts {
    /// Each QA's position and its prompt, in answering order.
    pub prompts: Vec<(usize, String)>,
    /// What the prompts lack, naming the frame: none when the graph cannot order the
    /// frame's QAs (their links form a cycle, or the frame holds more QAs than a graph
    /// does), as the agent then asks none of them; the ego-state pair, when asked for and
    /// the frame has no motion record.
    pub issues: Vec<String>,
}

/// The teacher-forcing prompts of a frame under `mode`, in answering order: each QA's
/// position and its prompt with the ground-truth answers of its context parents, after the
/// ego-state pair when `ego_state` is set and the frame has a motion record.
pub fn teacher_prompts(f: &AgentFrame, mode: ContextMode, ego_state: bool) -> FramePrompts {
    // Parents always contribute their ground truth here, whatever the mode's own answers.
    let parents_mode = if mode == ContextMode::Gt {
        ContextMode::Graph
    } else {
        mode
    };
    let graph = QaGraph::build(f);
    if let Some(why) = graph.not_asked() {
        return FramePrompts {
            prompts: Vec::new(),
            issues: vec![format!(
                "{}: none of its {} QAs has a prompt ({why}; the agent does not ask the frame)",
                f.id(),
                f.qas.len()
            )],
        };
    }
    let context = graph.context(f, parents_mode);
    let ego = ego_state.then(|| ego_answer(f)).flatten();
    let mut issues = Vec::new();
    if ego_state && ego.is_none() {
        issues.push(format!(
            "{}: no motion record, so its prompts lack the ego-state pair",
            f.id()
        ));
    }
    let prompts = graph
        .order
        .iter()
        .map(|&qa| {
            let pairs: Vec<ContextPair<'_>> = ego
                .as_deref()
                .map(ego_pair)
                .into_iter()
                .chain(context[qa].iter().map(|&p| ContextPair {
                    question: &f.qas[p].question,
                    answer: &f.qas[p].truth,
                }))
                .collect();
            (qa, prompt::build(&pairs, &f.qas[qa].question))
        })
        .collect();
    FramePrompts { prompts, issues }
}

/// What [`write_pairs`] wrote.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Exported {
    /// Pairs written.
    pub pairs: usize,
    /// What the frames' pairs lack ([`FramePrompts::issues`]).
    pub issues: Vec<String>,
}

/// Writes the pairs of `frames` under `mode` (with the ego-state pair first when
/// `ego_state` is set) to `out` (atomically).
pub fn write_pairs(
    frames: &[AgentFrame],
    mode: ContextMode,
    ego_state: bool,
    images: &ImageResolver,
    out: &Path,
) -> anyhow::Result<Exported> {
    let mut done = Exported::default();
    crate::atomic::write_atomic(out, |w| {
        for f in frames {
            let imgs: Vec<Image> = f
                .images
                .iter()
                .map(|(camera, p)| Image {
                    camera: camera.clone(),
                    path: images.resolve(p).display().to_string(),
                })
                .collect();
            let prompts = teacher_prompts(f, mode, ego_state);
            done.issues.extend(prompts.issues);
            for (qa, prompt) in prompts.prompts {
                let q = &f.qas[qa];
                let line = Pair {
                    id: f.qa_id(q.index),
                    stage: q.stage,
                    prompt,
                    answer: &q.truth,
                    images: imgs
                        .iter()
                        .map(|i| Image {
                            camera: i.camera.clone(),
                            path: i.path.clone(),
                        })
                        .collect(),
                };
                serde_json::to_writer(&mut *w, &line)?;
                w.write_all(b"\n")?;
                done.pairs += 1;
            }
        }
        Ok(())
    })?;
    Ok(done)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::select::{self, Selection};
    use crate::dataset::DriveLmData;

    /// One frame of four QAs whose two perception QAs link to each other (a cycle), and a
    /// prediction and a behaviour QA outside it.
    fn cyclic_frame() -> AgentFrame {
        let qa = |q: &str, layer: u8, down: serde_json::Value| serde_json::json!({"Q": q, "A": "yes", "cluster": 0, "layer": layer, "con_down": down});
        let data: DriveLmData = serde_json::from_value(serde_json::json!({
            "s": {"key_frames": {"f": {
                "QA": {
                    "perception": [qa("p0?", 0, serde_json::json!([[0, 1]])), qa("p1?", 1, serde_json::json!([[0, 0]]))],
                    "prediction": [qa("q?", 2, serde_json::Value::Null)],
                    "planning": [],
                    "behavior": [qa("b?", 3, serde_json::Value::Null)]
                },
                "image_paths": {"CAM_FRONT": "f.png"}
            }}}
        }))
        .unwrap();
        select::frames(&data, &Selection::All).unwrap().remove(0)
    }

    #[test]
    fn qas_the_graph_cannot_order_are_reported_not_dropped_silently() {
        let f = cyclic_frame();
        let prompts = teacher_prompts(&f, ContextMode::Graph, false);
        // The agent asks no QA of the frame, not even the prediction QA outside the cycle.
        assert!(prompts.prompts.is_empty());
        assert_eq!(
            prompts.issues,
            [
                "s_f: none of its 4 QAs has a prompt (the QA links form a cycle; the agent does \
              not ask the frame)"
            ]
        );
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("pairs.jsonl");
        let images = ImageResolver {
            root: dir.path().to_path_buf(),
            prefixes: Vec::new(),
        };
        let done = write_pairs(&[f], ContextMode::None, true, &images, &out).unwrap();
        assert_eq!(done.pairs, 0);
        assert_eq!(done.issues, prompts.issues);
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "");
    }

    #[test]
    fn a_frame_without_a_motion_record_is_named_when_the_ego_state_is_asked_for() {
        let mut f = cyclic_frame();
        // Without its links the frame orders; it has no motion record (not generated).
        f.links.clear();
        for q in &mut f.qas {
            q.con_down = Default::default();
        }
        assert!(teacher_prompts(&f, ContextMode::None, false)
            .issues
            .is_empty());
        let with_ego = teacher_prompts(&f, ContextMode::None, true);
        assert_eq!(with_ego.prompts.len(), 4);
        assert_eq!(
            with_ego.issues,
            ["s_f: no motion record, so its prompts lack the ego-state pair"]
        );
    }
}
