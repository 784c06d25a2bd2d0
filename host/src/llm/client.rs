//! A blocking OpenAI-compatible chat-completions client: `POST {base}/chat/completions`
//! over ureq, a timeout per attempt, retries with exponential backoff (or the server's
//! `Retry-After`) on transport errors, HTTP 429 and 5xx replies and malformed bodies.

use super::message::{ChatReply, ChatRequest};
use std::sync::Arc;
use std::time::Duration;

/// How to reach a server and how hard to try.
#[derive(Debug, Clone)]
pub struct ClientConfig {
    /// Base URL of the API, e.g. `https://api.openai.com/v1` or `http://127.0.0.1:8000/v1`.
    pub base_url: String,
    /// API key, sent as a bearer token.
    pub api_key: Option<String>,
    /// Whole-request timeout of one attempt.
    pub timeout: Duration,
    /// Retries after the first attempt.
    pub retries: u32,
    /// First backoff; doubled after each failed attempt.
    pub backoff: Duration,
}

/// The longest pause between two attempts, whatever the backoff or the server's
/// `Retry-After` say: a minute keeps a long run moving while a rate limit passes.
pub const MAX_WAIT: Duration = Duration::from_secs(60);

/// How much of a failed reply's body an error message quotes, in characters: enough for
/// an API's error object, short enough for a log line.
const QUOTED_CHARS: usize = 200;

/// Why one request failed after its retries.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RequestError {
    /// Every attempt failed in a way that may pass later (network, timeout, HTTP 429 /
    /// 5xx, a malformed reply).
    #[error("{0}")]
    Transient(String),
    /// The server refused the request itself (HTTP 4xx other than 429): asking again
    /// would repeat it.
    #[error("{0}")]
    Permanent(String),
}

/// The outcome of one failed attempt.
enum Failure {
    /// May pass on a new attempt; the server may say when to try again.
    Retry(String, Option<Duration>),
    /// Would fail again.
    Fatal(String),
}

/// A chat-completions client (cheap to share between threads: ureq's agent pools
/// connections behind a lock).
pub struct ChatClient {
    config: ClientConfig,
    url: String,
    agent: ureq::Agent,
}

impl ChatClient {
    /// A client for `config`.
    pub fn new(config: ClientConfig) -> Self {
        // ring rather than the default aws-lc provider keeps the build free of a long C
        // compile; a chat client does not need post-quantum key exchange.
        #[allow(deprecated)]
        let provider = rustls::crypto::ring::default_provider();
        let tls = ureq::tls::TlsConfig::builder()
            .unversioned_rustls_crypto_provider(Arc::new(provider))
            .build();
        let agent: ureq::Agent = ureq::Agent::config_builder()
            .timeout_global(Some(config.timeout))
            .http_status_as_error(false)
            .tls_config(tls)
            .build()
            .into();
        let url = format!("{}/chat/completions", config.base_url.trim_end_matches('/'));
        ChatClient { config, url, agent }
    }

    /// The configuration.
    pub fn config(&self) -> &ClientConfig {
        &self.config
    }

    /// The endpoint requests go to.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// Sends `request` and returns the reply.
    pub fn send(&self, request: &ChatRequest) -> Result<ChatReply, RequestError> {
        let body = request.to_body().map_err(|e| {
            RequestError::Permanent(format!("{}: cannot encode the request: {e}", self.url))
        })?;
        self.send_body(&body)
    }

    /// Sends a request body as it is (the caller encoded it, e.g. to hash the bytes) and
    /// returns the reply.
    pub fn send_body(&self, body: &str) -> Result<ChatReply, RequestError> {
        let mut wait = self.config.backoff;
        let mut last = String::new();
        for attempt in 0..=self.config.retries {
            match self.attempt(body) {
                Ok(reply) => return Ok(reply),
                Err(Failure::Fatal(m)) => return Err(RequestError::Permanent(m)),
                Err(Failure::Retry(m, after)) => {
                    last = m;
                    if attempt < self.config.retries {
                        std::thread::sleep(after.unwrap_or(wait).min(MAX_WAIT));
                        wait = wait.saturating_mul(2);
                    }
                }
            }
        }
        Err(RequestError::Transient(format!(
            "{last} (gave up after {} attempts)",
            u64::from(self.config.retries) + 1
        )))
    }

    fn attempt(&self, body: &str) -> Result<ChatReply, Failure> {
        let url = &self.url;
        let mut req = self
            .agent
            .post(url)
            .header("Content-Type", "application/json");
        if let Some(key) = &self.config.api_key {
            req = req.header("Authorization", &format!("Bearer {key}"));
        }
        let mut resp = req
            .send(body)
            .map_err(|e| Failure::Retry(format!("{url}: {e}"), None))?;
        let status = resp.status().as_u16();
        // Only the delay-seconds form: servers that rate-limit send it, and an HTTP date
        // would need a clock agreement this client cannot check.
        let retry_after = resp
            .headers()
            .get("retry-after")
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.trim().parse::<u64>().ok())
            .map(Duration::from_secs);
        let text = resp
            .body_mut()
            .read_to_string()
            .map_err(|e| Failure::Retry(format!("{url}: reading the reply: {e}"), None))?;
        let short: String = text.chars().take(QUOTED_CHARS).collect();
        if status == 429 || status >= 500 {
            return Err(Failure::Retry(
                format!("{url}: HTTP {status}: {short}"),
                retry_after,
            ));
        }
        if status >= 400 {
            return Err(Failure::Fatal(format!("{url}: HTTP {status}: {short}")));
        }
        let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
            Failure::Retry(format!("{url}: reply is not JSON ({e}): {short}"), None)
        })?;
        ChatReply::from_json(&v).map_err(|m| Failure::Retry(format!("{url}: {m}: {short}"), None))
    }
}
