//! HTTP replies: JSON bodies, error objects with their `Retry-After`, and the
//! Server-Sent Events of a streamed answer.

use super::error::ApiError;
use super::wire::{ChatCompletionChunk, ChunkChoice, Delta};
use http_body_util::Full;
use hyper::body::Bytes;
use hyper::header::{HeaderName, HeaderValue};
use hyper::{Response, StatusCode};
use serde::Serialize;

/// A reply with its body in memory.
pub type HttpResponse = Response<Full<Bytes>>;

/// A reply of `status` carrying `body`.
fn reply(status: u16, body: impl Into<Bytes>) -> HttpResponse {
    let mut r = Response::new(Full::new(body.into()));
    // Our statuses are constants between 200 and 503.
    *r.status_mut() = StatusCode::from_u16(status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
    r
}

fn with_headers(mut r: HttpResponse, headers: &[(&'static str, &str)]) -> HttpResponse {
    for (name, value) in headers {
        // Values are ASCII constants or numbers, so none is refused.
        if let Ok(v) = HeaderValue::from_str(value) {
            r.headers_mut().append(HeaderName::from_static(name), v);
        }
    }
    r
}

/// `value` as a JSON reply with `status`.
pub fn json<T: Serialize>(status: u16, value: &T) -> HttpResponse {
    match serde_json::to_vec(value) {
        Ok(body) => with_headers(reply(status, body), &[("content-type", "application/json")]),
        // Our reply types have string keys and no custom serialisation, so this is not
        // reached; answering 500 keeps a worker alive if it ever is.
        Err(e) => error(&ApiError::internal(format!("cannot encode the reply: {e}"))),
    }
}

/// The error reply of `e`, with `Retry-After` when the client should ask again.
pub fn error(e: &ApiError) -> HttpResponse {
    let body = serde_json::to_vec(&e.body()).unwrap_or_default();
    let mut r = with_headers(
        reply(e.status, body),
        &[("content-type", "application/json")],
    );
    if let Some(s) = e.retry_after {
        r = with_headers(r, &[("retry-after", &s.to_string())]);
    }
    r
}

/// An error reply that also says which methods the endpoint takes (HTTP 405 needs it).
pub fn error_allowing(e: &ApiError, allow: &str) -> HttpResponse {
    with_headers(error(e), &[("allow", allow)])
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
        reply(200, body),
        &[
            ("content-type", "text/event-stream"),
            ("cache-control", "no-cache"),
        ],
    )
}
