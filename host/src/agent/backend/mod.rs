//! Question-answering backends behind one trait: the runner hands a backend a batch of
//! [`Query`]s (prompt text with its context, the frame's images) and gets one [`Reply`] or
//! [`BackendError`] per query, in order, with the time and tokens each took.
//!
//! - [`oracle`]: the frame's ground truth (the upper bound, and the pipeline's test double);
//! - [`prior`]: the most frequent training answer of the question's template (a blind
//!   language-only baseline);
//! - [`openai`]: any OpenAI-compatible chat-completions server;
//! - [`local`]: the project's own vision-language model on this machine's CPU.

pub mod local;
pub mod openai;
pub mod oracle;
pub mod prior;

use crate::agent::prompt::Prompt;
use std::sync::Arc;
use std::time::Instant;

/// One camera image of a key frame, as bytes (PNG or JPEG).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    /// The camera (`CAM_FRONT`, ...), or a name given by a client.
    pub camera: String,
    /// MIME type: `image/png` or `image/jpeg`.
    pub mime: String,
    /// The encoded image.
    pub bytes: Arc<[u8]>,
}

impl Image {
    /// An image whose type is read from its first bytes (PNG or JPEG signature).
    pub fn sniff(camera: impl Into<String>, bytes: Arc<[u8]>) -> Result<Image, String> {
        let mime = mime_of(&bytes).ok_or_else(|| {
            "not a PNG or JPEG image (unknown signature in the first bytes)".to_string()
        })?;
        Ok(Image {
            camera: camera.into(),
            mime: mime.to_string(),
            bytes,
        })
    }
}

/// The MIME type of PNG or JPEG bytes.
pub fn mime_of(bytes: &[u8]) -> Option<&'static str> {
    // Signatures: PNG (ISO/IEC 15948, 8 bytes), JPEG SOI marker (FF D8 FF).
    const PNG: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];
    const JPEG: [u8; 3] = [0xFF, 0xD8, 0xFF];
    if bytes.starts_with(&PNG) {
        Some("image/png")
    } else if bytes.starts_with(&JPEG) {
        Some("image/jpeg")
    } else {
        None
    }
}

/// One question to answer.
#[derive(Debug, Clone, Copy)]
pub struct Query<'a> {
    /// The QA's id (`scene_frame_index`), for logs and errors.
    pub id: &'a str,
    /// Optional system message (remote chat backends send it; local ones ignore it).
    pub system: Option<&'a str>,
    /// The prompt: the question and its context, as parts ([`Prompt::render`] gives the
    /// bytes [`crate::agent::prompt`] documents).
    pub prompt: Prompt<'a>,
    /// The frame's images (empty for backends that do not look at them).
    pub images: &'a [Image],
    /// The ground-truth answer. Only the `oracle` backend reads it; it is `None` where no
    /// ground truth exists (a server request).
    pub truth: Option<&'a str>,
}

/// A backend's answer to one query.
#[derive(Debug, Clone, PartialEq)]
pub struct Reply {
    /// The answer text (reasoning blocks already removed).
    pub text: String,
    /// Tokens of the prompt, as the backend counts them ([`approx_tokens`] for local ones).
    pub prompt_tokens: u64,
    /// Tokens of the answer.
    pub completion_tokens: u64,
    /// Wall time spent on this query, seconds (a batch's time is shared by its queries).
    pub seconds: f64,
    /// Whether the answer came from a response cache.
    pub cached: bool,
}

/// Why a backend gave no answer.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BackendError {
    /// A failure that may pass on another attempt (network, timeout, HTTP 429 / 5xx, a
    /// malformed reply): the runner redoes the frame when the run is resumed.
    #[error("{0}")]
    Transient(String),
    /// A failure that another attempt would repeat.
    #[error("{0}")]
    Permanent(String),
    /// A query this backend cannot take as posed (no image for a model that reads one, an
    /// image it cannot read, a prompt longer than its context): permanent, and the asker's
    /// to mend (`drivelm serve` answers HTTP 400).
    #[error("{0}")]
    Rejected(String),
}

impl BackendError {
    /// Whether a resumed run should ask again.
    pub fn is_transient(&self) -> bool {
        matches!(self, BackendError::Transient(_))
    }
}

/// A question-answering backend.
pub trait Backend: Send + Sync {
    /// A short name for reports (`prior`, `oracle`, `openai:MODEL@URL`).
    fn name(&self) -> String;

    /// Whether the backend looks at images (the runner reads image files only then, and a
    /// frame without images is an error item only then).
    fn needs_images(&self) -> bool;

    /// Whether the backend's model learnt from prompts with the ego-state pair first
    /// (`train-vlm --ego-state`), when it knows: a run must then give the same
    /// (`--ego-state`), or every prompt differs from what the model was trained on.
    fn trained_with_ego_state(&self) -> Option<bool> {
        None
    }

    /// Whether the backend gains from batches that span a chunk of frames (a remote
    /// server keeps many requests in flight, a model fills its batches). A backend that
    /// answers in microseconds says no, and the runner then takes each frame through all
    /// its phases at once ([`crate::agent::run::Pipeline`]).
    fn batches_across_frames(&self) -> bool {
        true
    }

    /// Answers a batch; the result has one entry per query, in order.
    fn answer(&self, queries: &[Query<'_>]) -> Vec<Result<Reply, BackendError>>;
}

/// The token count local backends report: each maximal run of letters and digits is one
/// token, and so is each other non-space character. Close to what subword tokenizers give
/// for DriveLM's English, and independent of any vocabulary.
pub fn approx_tokens(text: &str) -> u64 {
    let mut n = 0u64;
    let mut in_word = false;
    if text.is_ascii() {
        // The common case, byte by byte (the same rule as below for ASCII).
        for &b in text.as_bytes() {
            if b.is_ascii_alphanumeric() {
                n += u64::from(!in_word);
                in_word = true;
            } else {
                in_word = false;
                // `char::is_whitespace` on ASCII: `is_ascii_whitespace` plus the vertical tab.
                n += u64::from(!(b.is_ascii_whitespace() || b == 0x0B));
            }
        }
        return n;
    }
    for c in text.chars() {
        if c.is_alphanumeric() {
            n += u64::from(!in_word);
            in_word = true;
        } else {
            in_word = false;
            n += u64::from(!c.is_whitespace());
        }
    }
    n
}

/// Runs `answer_one` over a batch on the rayon pool, counting each reply's tokens there
/// too, and shares the batch's wall time out evenly, for local backends whose answers are
/// independent and cheap.
pub fn answer_in_parallel<F>(
    queries: &[Query<'_>],
    answer_one: F,
) -> Vec<Result<Reply, BackendError>>
where
    F: Fn(&Query<'_>) -> Result<String, BackendError> + Sync,
{
    use rayon::prelude::*;
    let started = Instant::now();
    let reply = |q: &Query<'_>| {
        answer_one(q).map(|text| Reply {
            prompt_tokens: q.prompt.approx_tokens(),
            completion_tokens: approx_tokens(&text),
            text,
            seconds: 0.0,
            cached: false,
        })
    };
    let mut replies: Vec<Result<Reply, BackendError>> = if queries.len() < PARALLEL_FROM {
        queries.iter().map(reply).collect()
    } else {
        queries.par_iter().map(reply).collect()
    };
    let share = started.elapsed().as_secs_f64() / queries.len().max(1) as f64;
    for r in replies.iter_mut().flatten() {
        r.seconds = share;
    }
    replies
}

/// Below this many queries a batch is answered on the calling thread: starting rayon
/// tasks costs more than a few table look-ups (measured with the `agent_speed` bench).
const PARALLEL_FROM: usize = 64;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn token_counts() {
        assert_eq!(approx_tokens(""), 0);
        assert_eq!(approx_tokens("Going ahead."), 3);
        assert_eq!(approx_tokens("<c1,CAM_FRONT,86.0,131.0>"), 15);
        assert_eq!(approx_tokens("  a  b\n"), 2);
        assert_eq!(approx_tokens("naïve café"), 2);
    }

    #[test]
    fn sniffs_png_and_jpeg() {
        let png: Arc<[u8]> = Arc::from(&[0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A, 0][..]);
        assert_eq!(Image::sniff("CAM_FRONT", png).unwrap().mime, "image/png");
        let jpg: Arc<[u8]> = Arc::from(&[0xFF, 0xD8, 0xFF, 0xE0][..]);
        assert_eq!(Image::sniff("CAM_FRONT", jpg).unwrap().mime, "image/jpeg");
        assert!(Image::sniff("x", Arc::from(&b"GIF89a"[..])).is_err());
    }
}
