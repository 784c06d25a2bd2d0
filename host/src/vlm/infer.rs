//! Answering with the local model: the key frame's image is encoded once into a
//! [`Session`] (the visual prefix's keys and values), and each question continues from a
//! copy of it: its prompt fed in one pass, then greedy decoding with the KV cache until
//! `<|end|>`.

use super::image::{bev_tensor, ImageError};
use super::net::{Session, VlmNet};
use super::tokenizer::{DriveTokenizer, Special};
use candle_core::{Tensor, D};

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

/// A trained model and its tokenizer, ready to answer.
pub struct LocalModel {
    net: VlmNet,
    tokenizer: DriveTokenizer,
}

impl LocalModel {
    /// A model from its network and tokenizer (a checkpoint's, [`super::train::load`]).
    pub fn new(net: VlmNet, tokenizer: DriveTokenizer) -> LocalModel {
        LocalModel { net, tokenizer }
    }

    /// The network.
    pub fn net(&self) -> &VlmNet {
        &self.net
    }

    /// The session of a key frame's image (PNG bytes): what every question of the frame
    /// continues from.
    pub fn encode_image(&self, png: &[u8]) -> Result<Session, InferError> {
        let image = bev_tensor(png, self.net.config().image_size)?;
        Ok(self.net.encode_image(&image)?)
    }

    /// Answers one prompt (the bytes of [`crate::agent::prompt::Prompt::render`]) from a
    /// copy of the frame's session, greedily.
    pub fn answer(&self, frame: &Session, prompt: &str) -> Result<Answer, InferError> {
        let context = self.net.config().max_text;
        let ids = self.tokenizer.encode(prompt)?;
        // The prompt and at least the answer's first token must fit.
        if ids.is_empty() || ids.len() >= context {
            return Err(InferError::PromptTooLong {
                tokens: ids.len(),
                context,
            });
        }
        let mut session = frame.clone();
        let mut logits = self.net.feed(&mut session, &ids)?;
        let end = self.tokenizer.special(Special::End);
        let mut out = Vec::new();
        let mut truncated = true;
        while out.len() < MAX_ANSWER_TOKENS {
            let next = last_argmax(&logits)?;
            if next == end {
                truncated = false;
                break;
            }
            out.push(next);
            if session.text_len() >= context {
                break;
            }
            logits = self.net.feed(&mut session, &[next])?;
        }
        let completion_tokens = out.len() + usize::from(!truncated);
        Ok(Answer {
            text: self.tokenizer.decode(&out)?,
            prompt_tokens: ids.len(),
            completion_tokens,
            truncated,
        })
    }
}

/// The most likely next token after the last position of `logits` `(len, vocab)`.
fn last_argmax(logits: &Tensor) -> anyhow::Result<u32> {
    let len = logits.dim(0)?;
    Ok(logits
        .narrow(0, len - 1, 1)?
        .squeeze(0)?
        .argmax(D::Minus1)?
        .to_scalar::<u32>()?)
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
        LocalModel::new(VlmNet::new(cfg, 5).unwrap(), tok)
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
        // The session itself is not consumed.
        assert_eq!(s.text_len(), 0);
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
