//! `drivelm serve --backend prior --prior FILE --addr 127.0.0.1:8000`: an OpenAI-compatible
//! chat-completions endpoint answering with a local backend, until SIGINT / SIGTERM.

use super::backend::{BackendArgs, BackendKind};
use crate::serve::{self, config, ServeConfig};
use anyhow::{bail, Result};
use std::sync::Arc;

/// Serves a backend over OpenAI's chat-completions API (`/v1/chat/completions`,
/// `/v1/models`).
#[derive(Debug, clap::Args)]
pub struct ServeArgs {
    /// The backend.
    #[command(flatten)]
    pub backend: BackendArgs,
    /// Address to listen on (loopback by default: the server has no authentication).
    #[arg(long, default_value = config::DEFAULT_ADDR)]
    pub addr: String,
    /// The model name `/v1/models` lists (requests may name any model).
    #[arg(long, default_value = config::DEFAULT_MODEL_NAME)]
    pub model_name: String,
    /// Worker threads answering requests.
    #[arg(long, default_value_t = config::DEFAULT_WORKERS)]
    pub workers: usize,
    /// Requests waiting beyond the ones being answered; more get HTTP 429.
    #[arg(long, default_value_t = config::DEFAULT_QUEUE)]
    pub queue: usize,
    /// Largest request body, bytes (HTTP 413 beyond).
    #[arg(long, default_value_t = config::DEFAULT_MAX_BODY)]
    pub max_body: usize,
    /// Seconds a request body may take to arrive (HTTP 408 beyond).
    #[arg(long, default_value_t = config::DEFAULT_BODY_TIMEOUT.as_secs_f64())]
    pub body_timeout: f64,
}

/// Runs `drivelm serve`.
pub fn run(a: &ServeArgs) -> Result<()> {
    if a.backend.backend == BackendKind::Oracle {
        bail!("the oracle answers from the data's ground truth, which a server request does not carry: serve the prior (or another model)");
    }
    // Checked before the backend loads (a model can take seconds).
    let body_timeout = std::time::Duration::try_from_secs_f64(a.body_timeout)
        .ok()
        .filter(|d| !d.is_zero())
        .ok_or_else(|| {
            anyhow::anyhow!(
                "--body-timeout: {} is not a positive number of seconds",
                a.body_timeout
            )
        })?;
    let backend: Arc<dyn crate::agent::backend::Backend> = Arc::from(a.backend.build()?);
    let name = backend.name();
    let handle = serve::start(
        backend,
        ServeConfig {
            addr: a.addr.clone(),
            model_name: a.model_name.clone(),
            workers: a.workers,
            queue: a.queue,
            max_body: a.max_body,
            body_timeout,
        },
    )?;
    eprintln!(
        "serving {name} as `{}` at http://{}/v1 (Ctrl-C stops)",
        a.model_name,
        handle.addr()
    );
    serve::serve_until_signal(handle)
}
