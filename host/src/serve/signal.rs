//! Serving until the process is told to stop: SIGINT (Ctrl-C) or SIGTERM (what service
//! managers and container runtimes send) starts the graceful shutdown.

use super::server::ServerHandle;
use anyhow::{Context, Result};

/// Installs the SIGINT / SIGTERM handler, then waits until the server has shut down
/// gracefully (queued and in-flight requests answered). A process has one such handler,
/// so this can be called once.
pub fn serve_until_signal(handle: ServerHandle) -> Result<()> {
    let stopper = handle.stopper();
    ctrlc::set_handler(move || stopper.stop()).with_context(|| {
        format!(
            "server on {}: cannot install the signal handler",
            handle.addr()
        )
    })?;
    handle.wait()
}
