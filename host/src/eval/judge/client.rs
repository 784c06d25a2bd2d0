//! The judge's client: the shared chat client ([`crate::llm::ChatClient`]) with the
//! judge's model and sampling parameters, sending the official two messages.

use crate::llm::{self, ChatRequest, ClientConfig, Message, RequestError, Role};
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

    /// The transport part of the configuration.
    pub fn client_config(&self) -> ClientConfig {
        ClientConfig {
            base_url: self.base_url.clone(),
            api_key: self.api_key.clone(),
            timeout: self.timeout,
            retries: self.retries,
            backoff: self.backoff,
        }
    }
}

/// The judge's chat client.
pub struct ChatClient {
    config: JudgeConfig,
    chat: llm::ChatClient,
}

impl ChatClient {
    /// A client for `config`.
    pub fn new(config: JudgeConfig) -> Self {
        let chat = llm::ChatClient::new(config.client_config());
        ChatClient { config, chat }
    }

    /// The configuration.
    pub fn config(&self) -> &JudgeConfig {
        &self.config
    }

    /// Sends one chat request (the system and user messages as plain strings) and returns
    /// the reply text as received.
    pub fn ask(&self, system: &str, user: &str) -> Result<String, RequestError> {
        let request = ChatRequest {
            model: self.config.model.clone(),
            messages: vec![
                Message::text(Role::System, system),
                Message::text(Role::User, user),
            ],
            temperature: self.config.temperature,
            top_p: None,
            max_tokens: self.config.max_tokens,
        };
        self.chat.send(&request).map(|r| r.content)
    }
}
