//! A backend that asks any OpenAI-compatible chat-completions server (a hosted model, a
//! local vLLM or llama.cpp server, or `drivelm`'s own [`crate::serve`]).
//!
//! Each query is one request: the system message (the query's, else the configured one),
//! then one user message. Without images its content is the prompt string; with images it
//! is a list of parts: each image as a base64 `data:` URL (preceded by a `"<camera>:"` text
//! part when there are several, so the model can tell the views apart), then the prompt as
//! the last text part. [`crate::serve`] reads exactly this shape back into the same prompt.

use super::{approx_tokens, Backend, BackendError, Query, Reply};
use crate::llm::{
    body_key, map_bounded, strip_think, ChatClient, ChatReply, ChatRequest, ClientConfig, Content,
    ImageUrl, Message, Part, RequestError, ResponseCache, Role,
};
use anyhow::{bail, Result};
use base64::Engine as _;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Default reply length limit, tokens: DriveLM's longest answers (the planning and
/// behaviour explanations) are well under 200 tokens; 512 leaves room for a short
/// reasoning preamble without letting a runaway reply cost much.
pub const DEFAULT_MAX_TOKENS: u32 = 512;
/// Default requests in flight: what hosted APIs accept from one key without throttling,
/// and what a single local inference server batches well.
pub const DEFAULT_CONCURRENCY: usize = 8;
/// Default timeout of one attempt: vision requests with six camera images take tens of
/// seconds on a busy server.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(120);
/// Default retries after the first attempt (as the judge's client).
pub const DEFAULT_RETRIES: u32 = 4;
/// Default first backoff, doubled after each failed attempt (as the judge's client).
pub const DEFAULT_BACKOFF: Duration = Duration::from_millis(500);

/// How to reach the server and what to ask it.
#[derive(Debug, Clone)]
pub struct OpenAiConfig {
    /// Base URL of the API, e.g. `http://127.0.0.1:8000/v1`.
    pub base_url: String,
    /// Model name.
    pub model: String,
    /// API key, sent as a bearer token.
    pub api_key: Option<String>,
    /// System message for queries that carry none.
    pub system: Option<String>,
    /// Sampling temperature (default 0: the same prompt gets the same answer).
    pub temperature: f64,
    /// Nucleus sampling mass (default: not sent).
    pub top_p: Option<f64>,
    /// Reply length limit, tokens.
    pub max_tokens: u32,
    /// Whole-request timeout of one attempt.
    pub timeout: Duration,
    /// Retries after the first attempt.
    pub retries: u32,
    /// First backoff; doubled after each failed attempt.
    pub backoff: Duration,
    /// Requests in flight at once.
    pub concurrency: usize,
    /// Response cache folder ([`crate::llm::cache`]); none means every query is sent.
    pub cache_dir: Option<PathBuf>,
}

impl OpenAiConfig {
    /// The defaults against `base_url` and `model`.
    pub fn new(base_url: impl Into<String>, model: impl Into<String>) -> Self {
        OpenAiConfig {
            base_url: base_url.into(),
            model: model.into(),
            api_key: None,
            system: None,
            temperature: 0.0,
            top_p: None,
            max_tokens: DEFAULT_MAX_TOKENS,
            timeout: DEFAULT_TIMEOUT,
            retries: DEFAULT_RETRIES,
            backoff: DEFAULT_BACKOFF,
            concurrency: DEFAULT_CONCURRENCY,
            cache_dir: None,
        }
    }

    /// Rejects settings no server would accept, naming the field.
    fn check(&self) -> Result<()> {
        if !(self.base_url.starts_with("http://") || self.base_url.starts_with("https://")) {
            bail!(
                "base_url {:?}: expected an http:// or https:// URL",
                self.base_url
            );
        }
        if self.model.is_empty() {
            bail!("model: empty model name");
        }
        if !(self.temperature.is_finite() && self.temperature >= 0.0) {
            bail!(
                "temperature {}: expected a finite number >= 0",
                self.temperature
            );
        }
        if let Some(p) = self.top_p {
            if !(p > 0.0 && p <= 1.0) {
                bail!("top_p {p}: expected a number in (0, 1]");
            }
        }
        if self.max_tokens == 0 {
            bail!("max_tokens: must be at least 1");
        }
        if self.concurrency == 0 {
            bail!("concurrency: must be at least 1");
        }
        if self.timeout.is_zero() {
            bail!("timeout: must be longer than zero");
        }
        Ok(())
    }
}

/// The OpenAI-compatible backend.
pub struct OpenAiBackend {
    config: OpenAiConfig,
    client: ChatClient,
    cache: Option<ResponseCache>,
}

impl OpenAiBackend {
    /// A backend for `config`, after checking its values.
    pub fn new(config: OpenAiConfig) -> Result<Self> {
        config.check()?;
        let client = ChatClient::new(ClientConfig {
            base_url: config.base_url.clone(),
            api_key: config.api_key.clone(),
            timeout: config.timeout,
            retries: config.retries,
            backoff: config.backoff,
        });
        let cache = config.cache_dir.clone().map(ResponseCache::new);
        Ok(OpenAiBackend {
            config,
            client,
            cache,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &OpenAiConfig {
        &self.config
    }

    /// The request a query becomes.
    pub fn request(&self, query: &Query<'_>) -> ChatRequest {
        let mut messages = Vec::with_capacity(2);
        if let Some(system) = query.system.or(self.config.system.as_deref()) {
            messages.push(Message::text(Role::System, system));
        }
        let content = if query.images.is_empty() {
            Content::Text(query.prompt.render())
        } else {
            let labelled = query.images.len() > 1;
            let mut parts = Vec::with_capacity(query.images.len() * 2 + 1);
            for image in query.images {
                if labelled {
                    parts.push(Part::Text {
                        text: format!("{}:", image.camera),
                    });
                }
                let data = base64::engine::general_purpose::STANDARD.encode(&image.bytes);
                parts.push(Part::ImageUrl {
                    image_url: ImageUrl {
                        url: format!("data:{};base64,{data}", image.mime),
                    },
                });
            }
            parts.push(Part::Text {
                text: query.prompt.render(),
            });
            Content::Parts(parts)
        };
        messages.push(Message {
            role: Role::User,
            content,
        });
        ChatRequest {
            model: self.config.model.clone(),
            messages,
            temperature: self.config.temperature,
            top_p: self.config.top_p,
            max_tokens: self.config.max_tokens,
        }
    }

    /// Answers one query: from the cache when it holds the request, else from the server
    /// (and then into the cache).
    fn answer_one(&self, query: &Query<'_>) -> Result<Reply, BackendError> {
        let started = Instant::now();
        let request = self.request(query);
        let body = request.to_body().map_err(|e| {
            BackendError::Permanent(format!(
                "{}: cannot encode the request: {e}",
                self.client.url()
            ))
        })?;
        let key = body_key(body.as_bytes());
        let cached = match &self.cache {
            Some(cache) => cache.get(&key).map_err(BackendError::Permanent)?,
            None => None,
        };
        let (reply, from_cache) = match cached {
            Some(reply) => (reply, true),
            None => {
                let reply = self.client.send_body(&body).map_err(|e| match e {
                    RequestError::Transient(m) => BackendError::Transient(m),
                    RequestError::Permanent(m) => BackendError::Permanent(m),
                })?;
                if let Some(cache) = &self.cache {
                    // A reply that cannot be kept is reported rather than used: a rerun
                    // would otherwise pay for it again without anyone knowing why.
                    cache.put(&key, &request, &reply).map_err(|e| {
                        BackendError::Transient(format!("answered, but caching failed: {e:#}"))
                    })?;
                }
                (reply, false)
            }
        };
        Ok(self.reply(query, reply, from_cache, started))
    }

    /// The backend's reply to `query`: think blocks removed, the server's token counts
    /// or, where it gave none, the local estimate of the prompt (as local backends count).
    fn reply(&self, query: &Query<'_>, raw: ChatReply, cached: bool, started: Instant) -> Reply {
        let text = strip_think(&raw.content).into_owned();
        Reply {
            prompt_tokens: raw
                .prompt_tokens
                .unwrap_or_else(|| query.prompt.approx_tokens()),
            completion_tokens: raw
                .completion_tokens
                .unwrap_or_else(|| approx_tokens(&text)),
            text,
            seconds: started.elapsed().as_secs_f64(),
            cached,
        }
    }
}

impl Backend for OpenAiBackend {
    fn name(&self) -> String {
        format!("openai:{}@{}", self.config.model, self.config.base_url)
    }

    fn needs_images(&self) -> bool {
        true
    }

    fn answer(&self, queries: &[Query<'_>]) -> Vec<Result<Reply, BackendError>> {
        map_bounded(queries, self.config.concurrency, |q| self.answer_one(q))
    }
}
