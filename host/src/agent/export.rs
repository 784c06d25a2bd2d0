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

/// The teacher-forcing prompts of a frame under `mode`, in answering order: each QA's
/// position and its prompt with the ground-truth answers of its context parents, after the
/// ego-state pair when `ego_state` is set and the frame has a motion record.
pub fn teacher_prompts(f: &AgentFrame, mode: ContextMode, ego_state: bool) -> Vec<(usize, String)> {
    // Parents always contribute their ground truth here, whatever the mode's own answers.
    let parents_mode = if mode == ContextMode::Gt {
        ContextMode::Graph
    } else {
        mode
    };
    let graph = QaGraph::build(f);
    let context = graph.context(f, parents_mode);
    let ego = ego_state.then(|| ego_answer(f)).flatten();
    graph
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
        .collect()
}

/// Writes the pairs of `frames` under `mode` to `out` (atomically); returns their count.
pub fn write_pairs(
    frames: &[AgentFrame],
    mode: ContextMode,
    images: &ImageResolver,
    out: &Path,
) -> anyhow::Result<usize> {
    let mut count = 0;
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
            for (qa, prompt) in teacher_prompts(f, mode, false) {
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
                count += 1;
            }
        }
        Ok(())
    })?;
    Ok(count)
}
