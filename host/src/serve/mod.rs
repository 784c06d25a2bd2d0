//! An OpenAI-compatible HTTP server over any agent backend ([`crate::agent::backend`]), so
//! that tools written for OpenAI's API (its Python client, evaluation harnesses, a UI) can
//! ask `drivelm`'s backends, and so that [`crate::agent::backend::openai`] pointed at it
//! gets exactly the backend's own answers.
//!
//! - `POST /v1/chat/completions`: the last user message (its text and `data:` URL images)
//!   and the system message become one backend query ([`query`] documents the reading);
//!   the reply is a `chat.completion`, or Server-Sent Events with `"stream": true`;
//! - `GET /v1/models`: the served model;
//! - errors in the shape of OpenAI's (`{"error": {"message", "type", "param", "code"}}`):
//!   400 for a bad request (naming the field), 404, 405, 408 for a body that does not
//!   arrive in time, 413 past the body limit, 429 when the queue is full, 503 for a
//!   passing backend failure or during shutdown, 500 for a backend that cannot answer.
//!
//! HTTP/1.1 on hyper, the connections on one acceptor thread's tokio runtime, a bounded
//! queue, W worker threads ([`server`]); graceful shutdown through [`ServerHandle`] or
//! [`serve_until_signal`]. A body must arrive within [`ServeConfig::body_timeout`]
//! (HTTP 408 beyond).
//!
//! The server has no authentication: listen on loopback (the default) or behind a proxy
//! that adds it.

pub mod config;
pub mod error;
pub mod handler;
pub mod image;
pub mod query;
pub mod response;
pub mod server;
pub mod signal;
pub mod wire;

pub use config::ServeConfig;
pub use server::{start, ServerHandle, Stopper};
pub use signal::serve_until_signal;
