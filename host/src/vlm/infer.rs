//! Answering with the local model: the key frame's image is encoded once into a
//! [`FrameState`] (the visual prefix's keys and values), and each question continues from
//! it: its prompt fed in one pass, then greedy decoding with the KV cache until `<|end|>`.
//! Two passes compute the same network: the candle-free [`CpuNet`] answers, the candle
//! [`VlmNet`] (the training pass) is the reference the speed bench sets beside it.

use super::cpu::{CpuNet, Prefix};
use super::image::{bev_tensor, bev_values, ImageError};
use super::net::{Session, VlmNet};
use super::tokenizer::{DriveTokenizer, Special};
use drivelm_core::quant::DType;

/// Longest answer generated, tokens: the generator's longest answers (the "notice, in
/// which order" lists of five objects) take about 220 tokens with the project's tokenizer.
pub const MAX_ANSWER_TOKENS: usize = 320;

/// Why the model gave no answer.
#[derive(Debug, thiserror::Error)]
pub enum InferError {
    /// The frame's image is not one the model reads.
    #[error("image: {0}")]
    Image(#[from] ImageError),
    /// The prompt does not fit the model's context after the image.
    #[error("the prompt takes {tokens} tokens, more than the model's context of {context}")]
    PromptTooLong {
        /// Tokens of the prompt.
        tokens: usize,
        /// Text tokens the model reads after the image.
        context: usize,
    },
    /// Tokenizing, or the network itself, failed.
    #[error("{0:#}")]
    Model(#[from] anyhow::Error),
}

/// One answer and what it cost.
#[derive(Debug, Clone, PartialEq)]
pub struct Answer {
    /// The answer text.
    pub text: String,
    /// Tokens of the prompt.
    pub prompt_tokens: usize,
    /// Tokens generated (`<|end|>` included when it came).
    pub completion_tokens: usize,
    /// Whether decoding stopped at the context's end or [`MAX_ANSWER_TOKENS`] rather than
    /// at `<|end|>`.
    pub truncated: bool,
}

/// Which pass computes the network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Engine {
    /// The candle-free pass with f32 weights (what answers).
    #[default]
    Cpu,
    /// The candle-free pass with Q8_0 matrices through the core's kernels.
    CpuQ8_0,
    /// The candle-free pass with Q4_0 matrices through the core's kernels.
    CpuQ4_0,
    /// The candle net (the training pass; the reference).
    Candle,
}

impl Engine {
    /// Every engine, the reference first.
    pub const ALL: [Engine; 4] = [
        Engine::Candle,
        Engine::Cpu,
        Engine::CpuQ8_0,
        Engine::CpuQ4_0,
    ];

    /// A short name (`candle`, `f32`, `q8_0`, `q4_0`).
    pub fn name(self) -> &'static str {
        match self {
            Engine::Candle => "candle",
            Engine::Cpu => "f32",
            Engine::CpuQ8_0 => "q8_0",
            Engine::CpuQ4_0 => "q4_0",
        }
    }

    /// The weight type of the candle-free pass (`None` for candle).
    fn dtype(self) -> Option<DType> {
        match self {
            Engine::Candle => None,
            Engine::Cpu => Some(DType::F32),
            Engine::CpuQ8_0 => Some(DType::Q8_0),
            Engine::CpuQ4_0 => Some(DType::Q4_0),
        }
    }
}

/// A key frame's encoded image, in the form of the engine that encoded it.
pub enum FrameState {
    /// The visual prefix of the candle-free pass.
    Cpu(Prefix),
    /// The KV-cache session of the candle net.
    Candle(Session),
}

impl std::fmt::Debug for FrameState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // The keys and values are megabytes of numbers: the kind says enough.
        f.write_str(match self {
            FrameState::Cpu(_) => "FrameState::Cpu",
            FrameState::Candle(_) => "FrameState::Candle",
        })
    }
}

/// A trained model and its tokenizer, ready to answer.
pub struct LocalModel {
    net: VlmNet,
    cpu: CpuNet,
    tokenizer: DriveTokenizer,
    engine: Engine,
}

impl LocalModel {
    /// A model from its network and tokenizer (a checkpoint's, [`super::train::load`]),
    /// answering with the candle-free pass.
    pub fn new(net: VlmNet, tokenizer: DriveTokenizer) -> anyhow::Result<LocalModel> {
        Ok(LocalModel {
            cpu: CpuNet::new(&net)?,
            net,
            tokenizer,
            engine: Engine::Cpu,
        })
    }

    /// The same model computed by `engine` (its matrices quantized for the quantized
    /// engines).
    pub fn with_engine(mut self, engine: Engine) -> anyhow::Result<LocalModel> {
        if let Some(dtype) = engine.dtype().filter(|d| *d != self.cpu.dtype()) {
            self.cpu = CpuNet::with_weights(&self.net, dtype)?;
        }
        self.engine = engine;
        Ok(self)
    }

    /// The network.
    pub fn net(&self) -> &VlmNet {
        &self.net
    }

    /// The state of a key frame's image (PNG bytes): what every question of the frame
    /// continues from.
    pub fn encode_image(&self, png: &[u8]) -> Result<FrameState, InferError> {
        let size = self.net.config().image_size;
        Ok(match self.engine {
            Engine::Candle => FrameState::Candle(self.net.encode_image(&bev_tensor(png, size)?)?),
            Engine::Cpu | Engine::CpuQ8_0 | Engine::CpuQ4_0 => {
                FrameState::Cpu(self.cpu.encode_image(&bev_values(png, size)?)?)
            }
        })
    }

    /// Answers one prompt (the bytes of [`crate::agent::prompt::Prompt::render`]) after the
    /// frame's image, greedily.
    pub fn answer(&self, frame: &FrameState, prompt: &str) -> Result<Answer, InferError> {
        let context = self.net.config().max_text;
        let ids = self.tokenizer.encode(prompt)?;
        // The prompt and at least the answer's first token must fit.
        if ids.is_empty() || ids.len() >= context {
            return Err(InferError::PromptTooLong {
                tokens: ids.len(),
                context,
            });
        }
        let (out, truncated) = match frame {
            FrameState::Cpu(prefix) => {
                let mut cache = self.cpu.start(prefix);
                self.greedy(&ids, |t| self.cpu.feed(&mut cache, t))?
            }
            FrameState::Candle(session) => {
                let mut session = session.clone();
                self.greedy(&ids, |t| {
                    let logits = self.net.feed(&mut session, t)?;
                    Ok(logits.get(t.len() - 1)?.to_vec1::<f32>()?)
                })?
            }
        };
        let completion_tokens = out.len() + usize::from(!truncated);
        Ok(Answer {
            text: self.tokenizer.decode(&out)?,
            prompt_tokens: ids.len(),
            completion_tokens,
            truncated,
        })
    }

    /// Greedy decoding after the prompt `ids`: `feed` takes tokens and gives the logits
    /// after the last of them. Returns the answer's tokens and whether it stopped short of
    /// `<|end|>` (the context's end or [`MAX_ANSWER_TOKENS`]).
    fn greedy(
        &self,
        ids: &[u32],
        mut feed: impl FnMut(&[u32]) -> anyhow::Result<Vec<f32>>,
    ) -> anyhow::Result<(Vec<u32>, bool)> {
        let context = self.net.config().max_text;
        let end = self.tokenizer.special(Special::End);
        let mut logits = feed(ids)?;
        let mut out = Vec::new();
        while out.len() < MAX_ANSWER_TOKENS {
            let next = argmax(&logits);
            if next == end {
                return Ok((out, false));
            }
            out.push(next);
            // `next` is fed only if it fits: the text then holds the prompt and `out`.
            if ids.len() + out.len() > context {
                break;
            }
            logits = feed(&[next])?;
        }
        Ok((out, true))
    }
}

/// The first most likely token.
fn argmax(logits: &[f32]) -> u32 {
    let mut best = 0;
    for (i, v) in logits.iter().enumerate() {
        if *v > logits[best] {
            best = i;
        }
    }
    best as u32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vlm::fixtures;

    fn png(rgb: [u8; 3], side: u32) -> Vec<u8> {
        fixtures::png(side, |_| rgb)
    }

    fn model(max_text: usize) -> LocalModel {
        let tok = fixtures::tokenizer();
        let cfg = fixtures::config(tok.vocab_size(), 16, 1, max_text);
        LocalModel::new(VlmNet::new(cfg, 5).unwrap(), tok).unwrap()
    }

    #[test]
    fn greedy_answers_are_deterministic_and_bounded_by_the_context() {
        let m = model(24);
        let s = m.encode_image(&png([200, 30, 30], 16)).unwrap();
        let a = m.answer(&s, "Is the road clear?").unwrap();
        let b = m.answer(&s, "Is the road clear?").unwrap();
        assert_eq!(a, b);
        // An untrained model rarely says `<|end|>`: decoding stops at the context's end.
        assert!(a.prompt_tokens + a.completion_tokens <= 24 + 1, "{a:?}");
        assert!(a.truncated || a.completion_tokens >= 1);
        // Cut by the context, the answer uses every position: the last token generated is
        // the one that no longer fits.
        if a.truncated {
            assert_eq!(a.prompt_tokens + a.completion_tokens, 24 + 1, "{a:?}");
        }
        // The candle net gives the same answer.
        let m = m.with_engine(Engine::Candle).unwrap();
        let c = m.encode_image(&png([200, 30, 30], 16)).unwrap();
        assert_eq!(m.answer(&c, "Is the road clear?").unwrap(), a);
        match c {
            FrameState::Candle(session) => assert_eq!(session.text_len(), 0),
            FrameState::Cpu(_) => panic!("a candle state was asked for"),
        }
    }

    #[test]
    fn bad_images_and_long_prompts_are_typed_errors() {
        let m = model(24);
        let e = m.encode_image(&png([1, 2, 3], 32)).unwrap_err();
        assert!(
            matches!(e, InferError::Image(ImageError::Size { .. })),
            "{e}"
        );
        let e = m.encode_image(b"not a png").unwrap_err();
        assert!(matches!(e, InferError::Image(ImageError::Decode(_))), "{e}");
        let s = m.encode_image(&png([1, 2, 3], 16)).unwrap();
        let long = "Is the road clear? ".repeat(20);
        let e = m.answer(&s, &long).unwrap_err();
        assert!(
            matches!(e, InferError::PromptTooLong { context: 24, .. }),
            "{e}"
        );
        let e = m.answer(&s, "").unwrap_err();
        assert!(
            matches!(e, InferError::PromptTooLong { tokens: 0, .. }),
            "{e}"
        );
    }
}
