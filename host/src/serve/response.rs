//! HTTP replies: JSON bodies, error objects with their `Retry-After`, and the
//! Server-Sent Events of a streamed answer.

use super::error::ApiError;
use super::wire::{ChatCompletionChunk, ChunkChoice, Delta};
use serde::Serialize;
use std::io::Cursor;
use tiny_http::{Header, Response};

/// A reply with its body in memory.
pub type HttpResponse = Response<Cursor<Vec<u8>>>;

/// A header from constant ASCII; `None` only for a non-ASCII value, which callers never pass.
fn header(name: &str, value: &str) -> Option<Header> {
    Header::from_bytes(name.as_bytes(), value.as_bytes()).ok()
}

fn with_headers(mut r: HttpResponse, headers: &[(&str, &str)]) -> HttpResponse {
    for (name, value) in headers {
        if let Some(h) = header(name, value) {
            r.add_header(h);
        }
    }
    r
}

/// `value` as a JSON reply with `status`.
pub fn json<T: Serialize>(status: u16, value: &T) -> HttpResponse {
    match serde_json::to_vec(value) {
        Ok(body) => with_headers(
            Response::from_data(body).with_status_code(status),
            &[("Content-Type", "application/json")],
        ),
        // Our reply types have string keys and no custom serialisation, so this is not
        // reached; answering 500 keeps a worker alive if it ever is.
        Err(e) => error(&ApiError::internal(format!("cannot encode the reply: {e}"))),
    }
}

/// The error reply of `e`, with `Retry-After` when the client should ask again.
pub fn error(e: &ApiError) -> HttpResponse {
    let body = serde_json::to_vec(&e.body()).unwrap_or_default();
    let mut r = with_headers(
        Response::from_data(body).with_status_code(e.status),
        &[("Content-Type", "application/json")],
    );
    if let Some(s) = e.retry_after {
        r = with_headers(r, &[("Retry-After", &s.to_string())]);
    }
    r
}

/// An error reply that also says which methods the endpoint takes (HTTP 405 needs it).
pub fn error_allowing(e: &ApiError, allow: &str) -> HttpResponse {
    with_headers(error(e), &[("Allow", allow)])
}

/// A streamed answer: one chunk with the role and the whole content, one with the finish
/// reason, then `[DONE]` (the answer exists whole before the reply starts, so splitting it
/// further would only cost bytes).
pub fn events(id: &str, created: u64, model: &str, content: String) -> HttpResponse {
    let chunk = |delta: Delta, finish_reason: Option<&'static str>| ChatCompletionChunk {
        id: id.to_string(),
        object: "chat.completion.chunk",
        created,
        model: model.to_string(),
        choices: vec![ChunkChoice {
            index: 0,
            delta,
            finish_reason,
        }],
    };
    let chunks = [
        chunk(
            Delta {
                role: Some("assistant"),
                content: Some(content),
            },
            None,
        ),
        chunk(Delta::default(), Some("stop")),
    ];
    let mut body = String::new();
    for c in &chunks {
        match serde_json::to_string(c) {
            Ok(s) => {
                body.push_str("data: ");
                body.push_str(&s);
                body.push_str("\n\n");
            }
            Err(e) => return error(&ApiError::internal(format!("cannot encode the reply: {e}"))),
        }
    }
    body.push_str("data: [DONE]\n\n");
    with_headers(
        Response::from_string(body),
        &[
            ("Content-Type", "text/event-stream"),
            ("Cache-Control", "no-cache"),
        ],
    )
}
