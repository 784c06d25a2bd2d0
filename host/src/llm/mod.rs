//! The OpenAI-compatible chat-completions client shared by the LLM judge
//! ([`crate::eval::judge`]) and the agent's remote backend
//! ([`crate::agent::backend::openai`]).
//!
//! - [`message`]: the request (text and image parts, sampling parameters) and the reply;
//! - [`client`]: the blocking HTTP client with timeouts, retries and backoff;
//! - [`think`]: removing the reasoning blocks of reasoning models, as DriveLM does;
//! - [`cache`]: the agent's response cache, keyed by the request bytes;
//! - [`bounded`]: at most N requests in flight, results in input order.

pub mod bounded;
pub mod cache;
pub mod client;
pub mod message;
pub mod think;

pub use bounded::map_bounded;
pub use cache::{body_key, ResponseCache, ResponseEntry};
pub use client::{ChatClient, ClientConfig, RequestError, MAX_WAIT};
pub use message::{ChatReply, ChatRequest, Content, ImageUrl, Message, Part, Role, RoleText};
pub use think::strip_think;
