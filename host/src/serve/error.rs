//! The server's error replies, in the shape of OpenAI's API
//! (`{"error": {"message", "type", "param", "code"}}`), so clients report them as they
//! report the API's own.

use super::wire::{ErrorBody, ErrorDetail};

/// The `type` of a request the server will not serve as it is.
const INVALID: &str = "invalid_request_error";
/// The `type` of a request refused for load.
const RATE_LIMITED: &str = "rate_limit_exceeded";
/// The `type` of a failure on the server's side.
const SERVER: &str = "server_error";

/// Seconds a client is told to wait (`Retry-After`) before asking again after a full queue,
/// a passing backend failure or a shutdown: long enough for a worker to free up, short
/// enough not to stall a client's run.
pub const RETRY_AFTER_SECONDS: u64 = 1;

/// An error reply.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ApiError {
    /// HTTP status.
    pub status: u16,
    /// OpenAI's error class.
    pub kind: &'static str,
    /// What went wrong.
    pub message: String,
    /// The request field at fault.
    pub param: Option<String>,
    /// A machine-readable code.
    pub code: Option<&'static str>,
    /// Seconds for the `Retry-After` header, when the client should try again.
    pub retry_after: Option<u64>,
}

impl ApiError {
    fn new(status: u16, kind: &'static str, code: &'static str, message: String) -> ApiError {
        ApiError {
            status,
            kind,
            message,
            param: None,
            code: Some(code),
            retry_after: None,
        }
    }

    /// 400: the request is wrong; `param` names the field.
    pub fn bad_request(param: impl Into<String>, message: impl Into<String>) -> ApiError {
        ApiError {
            param: Some(param.into()),
            ..ApiError::new(400, INVALID, "invalid_request", message.into())
        }
    }

    /// 400: the body is not the JSON of a chat request.
    pub fn bad_json(param: Option<String>, message: String) -> ApiError {
        ApiError {
            param,
            ..ApiError::new(400, INVALID, "invalid_json", message)
        }
    }

    /// 404: no such endpoint.
    pub fn not_found(path: &str) -> ApiError {
        ApiError::new(
            404,
            INVALID,
            "unknown_url",
            format!(
                "unknown URL {path}: this server has POST /v1/chat/completions and GET /v1/models"
            ),
        )
    }

    /// 405: the endpoint exists for another method.
    pub fn wrong_method(method: &str, path: &str, allowed: &str) -> ApiError {
        ApiError::new(
            405,
            INVALID,
            "method_not_allowed",
            format!("{method} {path}: this endpoint takes {allowed}"),
        )
    }

    /// 413: the body is longer than the server reads.
    pub fn too_large(limit: usize) -> ApiError {
        ApiError::new(
            413,
            INVALID,
            "request_too_large",
            format!("the request body is larger than this server's limit of {limit} bytes"),
        )
    }

    /// 408: the body did not arrive within the server's time limit.
    pub fn too_slow(limit: std::time::Duration) -> ApiError {
        ApiError::new(
            408,
            INVALID,
            "request_timeout",
            format!(
                "the request body did not arrive within this server's limit of {} s",
                limit.as_secs_f64()
            ),
        )
    }

    /// 429: the queue is full.
    pub fn queue_full() -> ApiError {
        ApiError {
            retry_after: Some(RETRY_AFTER_SECONDS),
            ..ApiError::new(
                429,
                RATE_LIMITED,
                "rate_limit_exceeded",
                "the server's queue is full; try again shortly".into(),
            )
        }
    }

    /// 503: the backend failed in a way that may pass.
    pub fn backend_unavailable(message: String) -> ApiError {
        ApiError {
            retry_after: Some(RETRY_AFTER_SECONDS),
            ..ApiError::new(503, SERVER, "backend_unavailable", message)
        }
    }

    /// 400: the backend cannot take this request as posed (an image it cannot read, a
    /// prompt beyond its context).
    pub fn rejected(message: String) -> ApiError {
        ApiError::new(400, INVALID, "unanswerable_request", message)
    }

    /// 500: the backend could not answer this request.
    pub fn backend_failed(message: String) -> ApiError {
        ApiError::new(500, SERVER, "backend_error", message)
    }

    /// 500: reading the request or writing the reply failed on the server's side.
    pub fn internal(message: String) -> ApiError {
        ApiError::new(500, SERVER, "internal_error", message)
    }

    /// 503: the server is shutting down.
    pub fn shutting_down() -> ApiError {
        ApiError {
            retry_after: Some(RETRY_AFTER_SECONDS),
            ..ApiError::new(
                503,
                SERVER,
                "shutting_down",
                "the server is shutting down".into(),
            )
        }
    }

    /// The JSON body.
    pub fn body(&self) -> ErrorBody {
        ErrorBody {
            error: ErrorDetail {
                message: self.message.clone(),
                kind: self.kind,
                param: self.param.clone(),
                code: self.code,
            },
        }
    }
}
