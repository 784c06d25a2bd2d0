//! The JSON the server reads and writes: the parts of OpenAI's chat-completions request it
//! looks at (any other field is accepted and ignored), and its reply, chunk, model list
//! and error objects.

use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};
use std::fmt;

/// A `POST /v1/chat/completions` body.
#[derive(Debug, Deserialize)]
pub struct ChatCompletionRequest {
    /// The model asked for; echoed in the reply (the server answers with its backend
    /// whatever the name).
    #[serde(default)]
    pub model: Option<String>,
    /// The conversation.
    pub messages: Vec<RequestMessage>,
    /// Whether to answer as Server-Sent Events.
    #[serde(default)]
    pub stream: Option<bool>,
    /// Number of choices wanted (only 1 is served).
    #[serde(default)]
    pub n: Option<u64>,
}

/// One message of a request.
#[derive(Debug, Deserialize)]
pub struct RequestMessage {
    /// `system`, `developer`, `user`, `assistant`, `tool`, ...
    pub role: String,
    /// The content; absent or null for some assistant messages.
    #[serde(default)]
    pub content: Option<RequestContent>,
}

/// A message's content: a string or a list of parts.
#[derive(Debug)]
pub enum RequestContent {
    /// `"content": "..."`.
    Text(String),
    /// `"content": [...]`.
    Parts(Vec<RequestPart>),
}

impl<'de> Deserialize<'de> for RequestContent {
    // Written out rather than `#[serde(untagged)]`, so that an error inside a part keeps
    // its JSON path (`messages[1].content[0].image_url`) instead of "no variant matched".
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct ContentVisitor;
        impl<'de> Visitor<'de> for ContentVisitor {
            type Value = RequestContent;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a string or an array of content parts")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Self::Value, E> {
                Ok(RequestContent::Text(v.to_string()))
            }
            fn visit_string<E: de::Error>(self, v: String) -> Result<Self::Value, E> {
                Ok(RequestContent::Text(v))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
                let mut parts = Vec::new();
                while let Some(p) = seq.next_element()? {
                    parts.push(p);
                }
                Ok(RequestContent::Parts(parts))
            }
        }
        d.deserialize_any(ContentVisitor)
    }
}

/// One part of a multi-part content.
#[derive(Debug, Deserialize)]
pub struct RequestPart {
    /// `text`, `image_url`, or a type this server does not read.
    #[serde(rename = "type")]
    pub kind: String,
    /// The text of a `text` part.
    #[serde(default)]
    pub text: Option<String>,
    /// The image of an `image_url` part.
    #[serde(default)]
    pub image_url: Option<RequestImageUrl>,
}

/// The `image_url` field of an image part.
#[derive(Debug, Deserialize)]
pub struct RequestImageUrl {
    /// The URL (only `data:` URLs are accepted).
    pub url: String,
}

/// Token counts of a reply.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Usage {
    /// Tokens of the prompt.
    pub prompt_tokens: u64,
    /// Tokens of the answer.
    pub completion_tokens: u64,
    /// Their sum.
    pub total_tokens: u64,
}

/// The assistant's message in a reply.
#[derive(Debug, Serialize)]
pub struct AssistantMessage {
    /// Always `assistant`.
    pub role: &'static str,
    /// The answer.
    pub content: String,
}

/// One choice of a reply.
#[derive(Debug, Serialize)]
pub struct Choice {
    /// Always 0 (one choice is served).
    pub index: u32,
    /// The answer.
    pub message: AssistantMessage,
    /// Always `stop`.
    pub finish_reason: &'static str,
}

/// A `chat.completion` object.
#[derive(Debug, Serialize)]
pub struct ChatCompletion {
    /// `chatcmpl-<n>`.
    pub id: String,
    /// Always `chat.completion`.
    pub object: &'static str,
    /// Unix time of the reply, seconds.
    pub created: u64,
    /// The model named by the request.
    pub model: String,
    /// One choice.
    pub choices: Vec<Choice>,
    /// Token counts.
    pub usage: Usage,
}

/// The `delta` of a streamed chunk.
#[derive(Debug, Default, Serialize)]
pub struct Delta {
    /// `assistant` in the first chunk.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub role: Option<&'static str>,
    /// The answer text of the chunk.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub content: Option<String>,
}

/// One choice of a streamed chunk.
#[derive(Debug, Serialize)]
pub struct ChunkChoice {
    /// Always 0.
    pub index: u32,
    /// What the chunk adds.
    pub delta: Delta,
    /// `stop` in the last chunk, null before.
    pub finish_reason: Option<&'static str>,
}

/// A `chat.completion.chunk` object.
#[derive(Debug, Serialize)]
pub struct ChatCompletionChunk {
    /// The same id in every chunk of a reply.
    pub id: String,
    /// Always `chat.completion.chunk`.
    pub object: &'static str,
    /// Unix time of the reply, seconds.
    pub created: u64,
    /// The model named by the request.
    pub model: String,
    /// One choice.
    pub choices: Vec<ChunkChoice>,
}

/// One entry of `GET /v1/models`.
#[derive(Debug, Serialize)]
pub struct ModelObject {
    /// The served model's name.
    pub id: String,
    /// Always `model`.
    pub object: &'static str,
    /// Always 0 (the model has no creation date).
    pub created: u64,
    /// Always `drivelm`.
    pub owned_by: &'static str,
}

/// The `GET /v1/models` reply.
#[derive(Debug, Serialize)]
pub struct ModelList {
    /// Always `list`.
    pub object: &'static str,
    /// The served model.
    pub data: Vec<ModelObject>,
}

/// The error object of OpenAI's API.
#[derive(Debug, Serialize)]
pub struct ErrorDetail {
    /// What went wrong.
    pub message: String,
    /// The class: `invalid_request_error`, `rate_limit_exceeded`, `server_error`.
    #[serde(rename = "type")]
    pub kind: &'static str,
    /// The request field at fault, when one is.
    pub param: Option<String>,
    /// A machine-readable code.
    pub code: Option<&'static str>,
}

/// `{"error": {...}}`.
#[derive(Debug, Serialize)]
pub struct ErrorBody {
    /// The error.
    pub error: ErrorDetail,
}
