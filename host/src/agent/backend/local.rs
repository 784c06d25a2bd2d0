//! The `local` backend: the project's own vision-language model (`drivelm train-vlm`),
//! answering on this machine's CPU. The queries of a batch are grouped by key frame: the
//! frame's image is encoded once (its visual prefix, a KV cache) and every question of the
//! frame continues from it; frames are answered in parallel.

use super::{Backend, BackendError, Query, Reply};
use crate::vlm::infer::{Engine, FrameState, InferError, LocalModel};
use rayon::prelude::*;
use std::path::Path;
use std::time::Instant;

/// The local model as a backend.
pub struct LocalBackend {
    model: LocalModel,
    name: String,
    /// Whether the checkpoint was trained with the ego-state pair, when it says.
    ego_state: Option<bool>,
}

impl LocalBackend {
    /// The model of a checkpoint written by `drivelm train-vlm`.
    pub fn read(path: &Path) -> anyhow::Result<LocalBackend> {
        let c = crate::vlm::train::load(path)?;
        let stem = path
            .file_stem()
            .map_or_else(|| "model".into(), |s| s.to_string_lossy());
        Ok(LocalBackend {
            model: LocalModel::new(c.net, c.tokenizer)?,
            name: format!("local:{stem}"),
            ego_state: c.ego_state,
        })
    }

    /// The same model computed by another pass (quantized weights, or the candle
    /// reference of the speed bench).
    pub fn with_engine(mut self, engine: Engine) -> anyhow::Result<LocalBackend> {
        self.model = self.model.with_engine(engine)?;
        if engine != Engine::default() {
            self.name = format!("{}:{}", self.name, engine.name());
        }
        Ok(self)
    }

    /// A backend over a model already in memory.
    pub fn new(model: LocalModel, name: impl Into<String>) -> LocalBackend {
        LocalBackend {
            model,
            name: name.into(),
            ego_state: None,
        }
    }

    /// The frame's session, or why there is none.
    fn encode(&self, q: &Query<'_>) -> Result<FrameState, BackendError> {
        let image = q.images.first().ok_or_else(|| {
            BackendError::Rejected(format!(
                "{}: the local model needs the frame's bird's-eye image, and the query has none",
                q.id
            ))
        })?;
        self.model.encode_image(&image.bytes).map_err(|e| match e {
            InferError::Image(_) => {
                BackendError::Rejected(format!("{}: image {}: {e}", q.id, image.camera))
            }
            _ => BackendError::Permanent(format!("{}: image {}: {e}", q.id, image.camera)),
        })
    }

    /// Answers the queries of one key frame, in order.
    fn answer_frame(&self, queries: &[&Query<'_>]) -> Vec<Result<Reply, BackendError>> {
        let started = Instant::now();
        let session = match queries.first().map(|q| self.encode(q)) {
            Some(Ok(s)) => s,
            Some(Err(e)) => return vec![Err(e); queries.len()],
            None => return Vec::new(),
        };
        // The image's time is shared by the frame's questions.
        let image_share = started.elapsed().as_secs_f64() / queries.len() as f64;
        queries
            .iter()
            .map(|q| {
                let t = Instant::now();
                let a = self
                    .model
                    .answer(&session, &q.prompt.render())
                    .map_err(|e| match e {
                        InferError::PromptTooLong { .. } => {
                            BackendError::Rejected(format!("{}: {e}", q.id))
                        }
                        _ => BackendError::Permanent(format!("{}: {e}", q.id)),
                    })?;
                Ok(Reply {
                    text: a.text,
                    prompt_tokens: a.prompt_tokens as u64,
                    completion_tokens: a.completion_tokens as u64,
                    seconds: image_share + t.elapsed().as_secs_f64(),
                    cached: false,
                })
            })
            .collect()
    }
}

/// Which queries of a batch share a key frame: the same image bytes (the runner hands every
/// query of a frame the same images).
fn frame_groups(queries: &[Query<'_>]) -> Vec<Vec<usize>> {
    /// Where a frame's first image lives, and its length: one key per frame.
    type FrameKey = Option<(*const u8, usize)>;
    let key =
        |q: &Query<'_>| -> FrameKey { q.images.first().map(|i| (i.bytes.as_ptr(), i.bytes.len())) };
    let mut groups: Vec<(FrameKey, Vec<usize>)> = Vec::new();
    for (i, q) in queries.iter().enumerate() {
        let k = key(q);
        match groups.iter_mut().find(|(g, _)| *g == k && k.is_some()) {
            Some((_, members)) => members.push(i),
            None => groups.push((k, vec![i])),
        }
    }
    groups.into_iter().map(|(_, m)| m).collect()
}

impl Backend for LocalBackend {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn needs_images(&self) -> bool {
        true
    }

    fn trained_with_ego_state(&self) -> Option<bool> {
        self.ego_state
    }

    fn answer(&self, queries: &[Query<'_>]) -> Vec<Result<Reply, BackendError>> {
        let groups = frame_groups(queries);
        let answered: Vec<Vec<Result<Reply, BackendError>>> = groups
            .par_iter()
            .map(|g| {
                let members: Vec<&Query<'_>> = g.iter().map(|&i| &queries[i]).collect();
                self.answer_frame(&members)
            })
            .collect();
        let mut out: Vec<Option<Result<Reply, BackendError>>> = vec![None; queries.len()];
        for (g, replies) in groups.iter().zip(answered) {
            for (&i, r) in g.iter().zip(replies) {
                out[i] = Some(r);
            }
        }
        out.into_iter()
            .map(|r| r.unwrap_or_else(|| Err(BackendError::Permanent("no reply".into()))))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::backend::Image;
    use crate::agent::prompt::Prompt;
    use crate::vlm::fixtures;
    use crate::vlm::net::VlmNet;
    use std::sync::Arc;

    fn png(side: u32) -> Arc<[u8]> {
        Arc::from(fixtures::png(side, |i| {
            let v = (i * 21) as u8;
            [v, v.wrapping_add(7), v.wrapping_add(14)]
        }))
    }

    fn backend() -> LocalBackend {
        let tok = fixtures::tokenizer();
        let cfg = fixtures::config(tok.vocab_size(), 16, 1, 20);
        LocalBackend::new(
            LocalModel::new(VlmNet::new(cfg, 9).unwrap(), tok).unwrap(),
            "local:test",
        )
    }

    fn query<'a>(id: &'a str, question: &'a str, images: &'a [Image]) -> Query<'a> {
        Query {
            id,
            system: None,
            prompt: Prompt {
                context: &[],
                question,
            },
            images,
            truth: None,
        }
    }

    #[test]
    fn frames_are_answered_in_order_and_bad_queries_are_error_items() {
        let b = backend();
        let good = [Image::sniff("CAM_FRONT", png(16)).unwrap()];
        let big = [Image::sniff("CAM_FRONT", png(32)).unwrap()];
        let long = "Is the road clear? ".repeat(10);
        let qs = [
            query("a_0", "Is the road clear?", &good),
            query("b_0", "Is the road clear?", &big),
            query("a_1", &long, &good),
            query("c_0", "Is the road clear?", &[]),
            query("a_2", "Is the road clear?", &good),
        ];
        let r = b.answer(&qs);
        assert_eq!(r.len(), 5);
        let a0 = r[0].as_ref().unwrap();
        assert_eq!(
            r[4].as_ref().unwrap().text,
            a0.text,
            "one frame, one session"
        );
        assert!(a0.prompt_tokens > 0 && a0.seconds > 0.0);
        let err = |i: usize| r[i].as_ref().unwrap_err().to_string();
        assert!(
            err(1).contains("b_0: image CAM_FRONT") && err(1).contains("32 x 32"),
            "{}",
            err(1)
        );
        assert!(
            err(2).contains("a_1") && err(2).contains("context"),
            "{}",
            err(2)
        );
        assert!(
            err(3).contains("c_0") && err(3).contains("image"),
            "{}",
            err(3)
        );
        // Each is the asker's to mend.
        for bad in &r[1..4] {
            assert!(matches!(bad, Err(BackendError::Rejected(_))), "{bad:?}");
        }
        // The same answers one query at a time.
        let alone = b.answer(&qs[4..]);
        assert_eq!(alone[0].as_ref().unwrap().text, a0.text);
    }
}
