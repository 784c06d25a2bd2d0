//! What the server does with one request: which endpoint it is for, and the answers of
//! `GET /v1/models` and `POST /v1/chat/completions`.

use super::error::ApiError;
use super::query::{read_request, Asked};
use super::response::{self, HttpResponse};
use super::wire::{
    AssistantMessage, ChatCompletion, ChatCompletionRequest, Choice, ModelList, ModelObject, Usage,
};
use crate::agent::backend::{Backend, BackendError, Query, Reply};
use hyper::Method;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{SystemTime, UNIX_EPOCH};

/// The chat endpoint.
pub const CHAT_PATH: &str = "/v1/chat/completions";
/// The model list endpoint.
pub const MODELS_PATH: &str = "/v1/models";

/// Which endpoint a request is for.
#[derive(Debug, PartialEq, Eq)]
pub enum Route {
    /// `POST /v1/chat/completions` (queued for a worker).
    Chat,
    /// `GET /v1/models` (answered at once).
    Models,
    /// A known path with the wrong method, and the methods it takes.
    WrongMethod(ApiError, &'static str),
    /// An unknown path.
    NotFound(ApiError),
}

/// The endpoint of `method` and `url` (the query string is ignored).
pub fn route(method: &Method, url: &str) -> Route {
    let path = url.split(['?', '#']).next().unwrap_or(url);
    let (want, allow) = match path {
        CHAT_PATH => (Method::POST, "POST"),
        MODELS_PATH => (Method::GET, "GET"),
        _ => return Route::NotFound(ApiError::not_found(path)),
    };
    if *method != want {
        return Route::WrongMethod(ApiError::wrong_method(method.as_str(), path, allow), allow);
    }
    if path == CHAT_PATH {
        Route::Chat
    } else {
        Route::Models
    }
}

/// The backend behind the endpoints, and what the replies need.
pub struct Service {
    backend: Arc<dyn Backend>,
    model_name: String,
    /// The largest request body read, bytes.
    pub max_body: usize,
    next_id: AtomicU64,
}

impl Service {
    /// A service answering with `backend` as `model_name`, reading bodies of at most
    /// `max_body` bytes.
    pub fn new(backend: Arc<dyn Backend>, model_name: String, max_body: usize) -> Service {
        Service {
            backend,
            model_name,
            max_body,
            next_id: AtomicU64::new(1),
        }
    }

    /// The `GET /v1/models` reply.
    pub fn models(&self) -> HttpResponse {
        response::json(
            200,
            &ModelList {
                object: "list",
                data: vec![ModelObject {
                    id: self.model_name.clone(),
                    object: "model",
                    created: 0,
                    owned_by: "drivelm",
                }],
            },
        )
    }

    /// The `POST /v1/chat/completions` reply to a request body already read: everything the
    /// endpoint does past the socket (the fuzz target `chat_request` drives it with
    /// arbitrary bytes).
    pub fn chat_body(&self, body: &[u8]) -> Result<HttpResponse, ApiError> {
        let parsed = parse(body)?;
        let asked = read_request(parsed)?;
        let id = format!("chatcmpl-{}", self.next_id.fetch_add(1, Ordering::Relaxed));
        let reply = self.ask(&id, &asked)?;
        let created = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        let model = asked.model.unwrap_or_else(|| self.model_name.clone());
        if asked.stream {
            return Ok(response::events(&id, created, &model, reply.text));
        }
        Ok(response::json(
            200,
            &ChatCompletion {
                id,
                object: "chat.completion",
                created,
                model,
                choices: vec![Choice {
                    index: 0,
                    message: AssistantMessage {
                        role: "assistant",
                        content: reply.text,
                    },
                    finish_reason: "stop",
                }],
                usage: Usage {
                    prompt_tokens: reply.prompt_tokens,
                    completion_tokens: reply.completion_tokens,
                    total_tokens: reply.prompt_tokens.saturating_add(reply.completion_tokens),
                },
            },
        ))
    }

    /// The backend's answer to `asked`.
    fn ask(&self, id: &str, asked: &Asked) -> Result<Reply, ApiError> {
        // The bytes back into parts, as the runner hands them to an in-process backend.
        let (context, question) = crate::agent::prompt::parse(&asked.prompt);
        let query = Query {
            id,
            system: asked.system.as_deref(),
            prompt: crate::agent::prompt::Prompt {
                context: &context,
                question,
            },
            images: &asked.images,
            truth: None,
        };
        // A panicking backend fails its request, not the worker that runs it.
        let answered =
            catch_unwind(AssertUnwindSafe(|| self.backend.answer(&[query]))).map_err(|_| {
                ApiError::internal(format!("{}: the backend panicked", self.backend.name()))
            })?;
        match answered.into_iter().next() {
            Some(Ok(reply)) => Ok(reply),
            Some(Err(BackendError::Transient(m))) => Err(ApiError::backend_unavailable(m)),
            Some(Err(BackendError::Permanent(m))) => Err(ApiError::backend_failed(m)),
            Some(Err(BackendError::Rejected(m))) => Err(ApiError::rejected(m)),
            None => Err(ApiError::internal(format!(
                "{}: the backend gave no answer",
                self.backend.name()
            ))),
        }
    }
}

/// The chat request in `body`; the error names the JSON path at fault.
fn parse(body: &[u8]) -> Result<ChatCompletionRequest, ApiError> {
    let de = &mut serde_json::Deserializer::from_slice(body);
    match serde_path_to_error::deserialize::<_, ChatCompletionRequest>(de) {
        Ok(r) => Ok(r),
        Err(e) => {
            // A syntax error has no field to name; a type error names the path of its value.
            let path = e.path().to_string();
            let data_error = e.inner().classify() == serde_json::error::Category::Data;
            let param = (data_error && path != ".").then_some(path);
            let message = match &param {
                Some(p) => format!("invalid request body at {p}: {}", e.inner()),
                None => format!("invalid request body: {}", e.inner()),
            };
            Err(ApiError::bad_json(param, message))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn routes() {
        assert_eq!(
            route(&Method::POST, "/v1/chat/completions?x=1"),
            Route::Chat
        );
        assert_eq!(route(&Method::GET, "/v1/models"), Route::Models);
        assert!(
            matches!(route(&Method::GET, "/v1/chat/completions"), Route::WrongMethod(e, "POST") if e.status == 405)
        );
        assert!(
            matches!(route(&Method::POST, "/v1/models"), Route::WrongMethod(e, "GET") if e.status == 405)
        );
        assert!(matches!(route(&Method::GET, "/"), Route::NotFound(e) if e.status == 404));
    }

    /// A backend failing every query with the error it was given.
    struct Failing(BackendError);

    impl Backend for Failing {
        fn name(&self) -> String {
            "failing".into()
        }

        fn needs_images(&self) -> bool {
            false
        }

        fn answer(&self, queries: &[Query<'_>]) -> Vec<Result<Reply, BackendError>> {
            queries.iter().map(|_| Err(self.0.clone())).collect()
        }
    }

    #[test]
    fn backend_errors_map_to_the_asker_or_the_server() {
        let asked = Asked {
            model: None,
            system: None,
            prompt: "Is the road clear?".into(),
            images: Vec::new(),
            stream: false,
        };
        for (error, status) in [
            (BackendError::Rejected("no image".into()), 400),
            (BackendError::Permanent("broken".into()), 500),
            (BackendError::Transient("busy".into()), 503),
        ] {
            let service = Service::new(Arc::new(Failing(error)), "m".into(), 1 << 20);
            let e = service.ask("q", &asked).unwrap_err();
            assert_eq!(e.status, status, "{e:?}");
        }
    }

    #[test]
    fn json_errors_name_the_path() {
        let e = parse(b"{not json").unwrap_err();
        assert_eq!((e.status, e.param.as_deref()), (400, None));
        let e = parse(br#"{"messages":[{"role":"user","content":[{"type":"text","text":5}]}]}"#)
            .unwrap_err();
        assert_eq!(
            e.param.as_deref(),
            Some("messages[0].content[0].text"),
            "{e:?}"
        );
        let e = parse(br#"{"model":"m"}"#).unwrap_err();
        assert!(e.message.contains("messages"), "{e:?}");
    }
}
