//! Serving until the process is told to stop: SIGINT (Ctrl-C) or SIGTERM (what service
//! managers and container runtimes send) starts the graceful shutdown.

use super::server::ServerHandle;
use anyhow::{Context, Result};

/// Exit status after a second signal: 128 + SIGINT (2), what shells report for a process
/// ended by Ctrl-C.
const FORCED_EXIT: i32 = 130;

/// Installs the SIGINT / SIGTERM handler, then waits until the server has shut down
/// gracefully (queued and in-flight requests answered). A second signal during the
/// shutdown ends the process at once, for a backend request that would take too long.
/// A process has one such handler, so this can be called once.
pub fn serve_until_signal(handle: ServerHandle) -> Result<()> {
    let stopper = handle.stopper();
    let addr = handle.addr();
    let on_signal = move || {
        if stopper.is_stopping() {
            eprintln!("server on {addr}: second signal, exiting without waiting");
            std::process::exit(FORCED_EXIT);
        }
        eprintln!(
            "server on {addr}: finishing the requests in progress (signal again to exit now)"
        );
        stopper.stop();
    };
    ctrlc::set_handler(on_signal)
        .with_context(|| format!("server on {addr}: cannot install the signal handler"))?;
    handle.wait()
}
