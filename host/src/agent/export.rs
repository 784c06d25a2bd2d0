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

/// A frame's teacher-forcing prompts, and why some of its QAs have none.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FramePrompts {
    /// Each QA's position and its prompt, in answering order.
    pub prompts: Vec<(usize, String)>,
    /// When the graph could not order some of the frame's QAs (their links form a cycle,
    /// or the frame holds more QAs than a graph does): how many, and why, naming the frame.
    /// Those QAs have no prompt, as the agent does not ask them.
    pub left_out: Option<String>,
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
    let context = graph.context(f, parents_mode);
    let ego = ego_state.then(|| ego_answer(f)).flatten();
    let left_out = graph.not_asked().map(|why| {
        format!(
            "{}: {} of {} QAs have no prompt ({why})",
            f.id(),
            f.qas.len() - graph.order.len(),
            f.qas.len()
        )
    });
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
    FramePrompts { prompts, left_out }
}

/// What [`write_pairs`] wrote.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Exported {
    /// Pairs written.
    pub pairs: usize,
    /// The frames some of whose QAs have no pair ([`FramePrompts::left_out`]).
    pub left_out: Vec<String>,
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
            done.left_out.extend(prompts.left_out);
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
        // The behaviour QA waits for the cycle too; the prediction QA does not.
        assert_eq!(prompts.prompts.len(), 1);
        assert_eq!(
            prompts.left_out.as_deref(),
            Some("s_f: 3 of 4 QAs have no prompt (the QA links form a cycle)")
        );
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("pairs.jsonl");
        let images = ImageResolver {
            root: dir.path().to_path_buf(),
            prefixes: Vec::new(),
        };
        let done = write_pairs(&[f], ContextMode::None, false, &images, &out).unwrap();
        assert_eq!(done.pairs, 1);
        assert_eq!(done.left_out.len(), 1);
        assert_eq!(std::fs::read_to_string(&out).unwrap().lines().count(), 1);
    }
}
