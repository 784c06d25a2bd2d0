//! An OpenAI-compatible chat-completions client for the judge: `POST {base}/chat/completions`
//! with the official messages, blocking HTTP (ureq), a timeout per request, retries with
//! exponential backoff on transport errors, 429 and 5xx replies and malformed bodies.

use serde_json::{json, Value};
use std::sync::Arc;
use std::time::Duration;

/// How to reach the judge.
#[derive(Debug, Clone)]
pub struct JudgeConfig {
    /// Base URL of the API, e.g. `https://api.openai.com/v1` or `http://127.0.0.1:8000/v1`.
    pub base_url: String,
    /// Model name (the official script uses `gpt-3.5-turbo`).
    pub model: String,
    /// API key (from the environment variable the user names), sent as a bearer token.
    pub api_key: Option<String>,
    /// Sampling temperature (official: 0.6).
    pub temperature: f64,
    /// Reply length limit (official: 3000).
    pub max_tokens: u32,
    /// Whole-request timeout.
    pub timeout: Duration,
    /// Retries after the first attempt.
    pub retries: u32,
    /// First backoff; doubled after each failed attempt.
    pub backoff: Duration,
    /// Requests in flight at once.
    pub concurrency: usize,
}

impl JudgeConfig {
    /// The official parameters against `base_url` and `model`.
    pub fn official(base_url: impl Into<String>, model: impl Into<String>) -> Self {
        JudgeConfig {
            base_url: base_url.into(),
            model: model.into(),
            api_key: None,
            temperature: 0.6,
            max_tokens: 3000,
            timeout: Duration::from_secs(60),
            retries: 4,
            backoff: Duration::from_millis(500),
            concurrency: 8,
        }
    }
}

/// A chat-completions client.
pub struct ChatClient {
    config: JudgeConfig,
    agent: ureq::Agent,
}

/// Why one request failed after its retries.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct RequestError(pub String);

/// Whether a failure may pass on a new attempt.
enum Failure {
    Retry(String, Option<Duration>),
    Fatal(String),
}

impl ChatClient {
    /// A client for `config`.
    pub fn new(config: JudgeConfig) -> Self {
        // ring rather than the default aws-lc provider keeps the build free of a long C
        // compile; a judge client does not need post-quantum key exchange.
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
        ChatClient { config, agent }
    }

    /// The configuration.
    pub fn config(&self) -> &JudgeConfig {
        &self.config
    }

    fn attempt(&self, body: &str) -> Result<String, Failure> {
        let url = format!(
            "{}/chat/completions",
            self.config.base_url.trim_end_matches('/')
        );
        let mut req = self
            .agent
            .post(&url)
            .header("Content-Type", "application/json");
        if let Some(key) = &self.config.api_key {
            req = req.header("Authorization", &format!("Bearer {key}"));
        }
        let mut resp = req
            .send(body)
            .map_err(|e| Failure::Retry(format!("{url}: {e}"), None))?;
        let status = resp.status().as_u16();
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
        let short: String = text.chars().take(200).collect();
        if status == 429 || status >= 500 {
            return Err(Failure::Retry(
                format!("{url}: HTTP {status}: {short}"),
                retry_after,
            ));
        }
        if status >= 400 {
            return Err(Failure::Fatal(format!("{url}: HTTP {status}: {short}")));
        }
        let v: Value = serde_json::from_str(&text).map_err(|e| {
            Failure::Retry(format!("{url}: reply is not JSON ({e}): {short}"), None)
        })?;
        match v
            .pointer("/choices/0/message/content")
            .and_then(Value::as_str)
        {
            Some(c) => Ok(c.to_string()),
            None => Err(Failure::Retry(
                format!("{url}: reply has no choices[0].message.content: {short}"),
                None,
            )),
        }
    }

    /// Sends one chat request and returns the reply text.
    pub fn ask(&self, system: &str, user: &str) -> Result<String, RequestError> {
        let body = json!({
            "model": self.config.model,
            "messages": [
                {"role": "system", "content": system},
                {"role": "user", "content": user},
            ],
            "temperature": self.config.temperature,
            "max_tokens": self.config.max_tokens,
        })
        .to_string();
        let mut wait = self.config.backoff;
        let mut last = String::new();
        for attempt in 0..=self.config.retries {
            match self.attempt(&body) {
                Ok(reply) => return Ok(reply),
                Err(Failure::Fatal(m)) => return Err(RequestError(m)),
                Err(Failure::Retry(m, after)) => {
                    last = m;
                    if attempt < self.config.retries {
                        std::thread::sleep(after.unwrap_or(wait).min(Duration::from_secs(60)));
                        wait = wait.saturating_mul(2);
                    }
                }
            }
        }
        Err(RequestError(format!(
            "{last} (gave up after {} attempts)",
            self.config.retries + 1
        )))
    }
}
