//! The threads of the server. One acceptor receives every request from tiny_http: it
//! answers the cheap ones itself (model list, unknown paths, wrong methods) and hands chat
//! requests to a bounded queue, answering HTTP 429 at once when the queue is full, so a
//! burst never waits unboundedly. W workers take chat requests from the queue and answer
//! them with the backend.
//!
//! Shutdown: the acceptor stops taking work, the workers finish what is queued and in
//! flight, and meanwhile new requests get HTTP 503; once the workers are done the listener
//! closes.

use super::config::ServeConfig;
use super::error::ApiError;
use super::handler::{route, Route, Service};
use super::response;
use crate::agent::backend::Backend;
use anyhow::{anyhow, bail, Context, Result};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex, Weak};
use std::thread::JoinHandle;
use std::time::Duration;

/// How often the acceptor looks whether the workers are done while it answers 503s during
/// a shutdown: short against a request's time, long enough not to spin.
const DRAIN_POLL: Duration = Duration::from_millis(20);

/// Stops a running server from any thread (a signal handler, a test).
#[derive(Clone)]
pub struct Stopper {
    stopping: Arc<AtomicBool>,
    // Weak, so that a stopper kept somewhere (a signal handler lives as long as the
    // process) does not keep the listener open after the server has stopped.
    server: Weak<tiny_http::Server>,
}

impl Stopper {
    /// Starts the graceful shutdown and returns at once; [`ServerHandle::wait`] returns
    /// when it is complete. Calling it again does nothing.
    pub fn stop(&self) {
        if !self.stopping.swap(true, Ordering::SeqCst) {
            if let Some(server) = self.server.upgrade() {
                server.unblock();
            }
        }
    }

    /// Whether a shutdown has started.
    pub fn is_stopping(&self) -> bool {
        self.stopping.load(Ordering::SeqCst)
    }
}

/// A running server.
pub struct ServerHandle {
    addr: SocketAddr,
    stopper: Stopper,
    acceptor: JoinHandle<Result<(), String>>,
}

impl ServerHandle {
    /// The address it listens on (with the port picked when the configuration said 0).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// A handle that stops the server from elsewhere.
    pub fn stopper(&self) -> Stopper {
        self.stopper.clone()
    }

    /// Stops accepting, lets the workers finish what is queued and in flight, and
    /// returns when every thread has stopped.
    pub fn shutdown(self) -> Result<()> {
        self.stopper.stop();
        self.wait()
    }

    /// Waits until the server has stopped (after [`Stopper::stop`], or when the listener
    /// fails); the error says why it stopped on its own.
    pub fn wait(self) -> Result<()> {
        match self.acceptor.join() {
            Ok(Ok(())) => Ok(()),
            Ok(Err(e)) => bail!("server on {}: {e}", self.addr),
            Err(_) => bail!("server on {}: the acceptor thread panicked", self.addr),
        }
    }
}

/// Starts serving `backend` as configured and returns once the server listens.
pub fn start(backend: Arc<dyn Backend>, config: ServeConfig) -> Result<ServerHandle> {
    if config.workers == 0 {
        bail!("workers: the server needs at least one worker");
    }
    // A zero-length channel hands a request over only to a worker blocked in `recv` at
    // that instant, and only one worker waits there at a time: idle workers would see
    // requests refused.
    if config.queue == 0 {
        bail!("queue: at least one request must be able to wait for a worker");
    }
    let server = tiny_http::Server::http(config.addr.as_str())
        .map_err(|e| anyhow!("cannot listen on {}: {e}", config.addr))?;
    let addr = server
        .server_addr()
        .to_ip()
        .with_context(|| format!("{}: not an IP address", config.addr))?;
    let server = Arc::new(server);
    let stopper = Stopper {
        stopping: Arc::new(AtomicBool::new(false)),
        server: Arc::downgrade(&server),
    };
    let service = Arc::new(Service::new(backend, config.model_name, config.max_body));
    let (tx, rx) = sync_channel::<tiny_http::Request>(config.queue);
    let rx = Arc::new(Mutex::new(rx));
    let mut workers = Vec::with_capacity(config.workers);
    for n in 0..config.workers {
        let (rx, service) = (rx.clone(), service.clone());
        let w = std::thread::Builder::new()
            .name(format!("serve-worker-{n}"))
            .spawn(move || work(&rx, &service))
            .context("cannot start a worker thread")?;
        workers.push(w);
    }
    let acceptor = {
        let stopper = stopper.clone();
        std::thread::Builder::new()
            .name("serve-acceptor".into())
            .spawn(move || accept(server, tx, workers, &service, &stopper))
            .context("cannot start the acceptor thread")?
    };
    Ok(ServerHandle {
        addr,
        stopper,
        acceptor,
    })
}

/// A worker: answers queued chat requests until the queue is closed and empty.
fn work(rx: &Mutex<Receiver<tiny_http::Request>>, service: &Service) {
    loop {
        // The lock is held only while waiting for the next request.
        let next = match rx.lock() {
            Ok(rx) => rx.recv(),
            Err(poisoned) => poisoned.into_inner().recv(),
        };
        let Ok(mut req) = next else { return };
        let reply = service.chat(&mut req);
        // A client that went away cannot be told anything.
        let _ = req.respond(reply);
    }
}

/// The acceptor: routes requests until the shutdown, then answers 503 until the workers
/// are done, then joins them. The server (and so the listener) is dropped on return.
fn accept(
    server: Arc<tiny_http::Server>,
    tx: SyncSender<tiny_http::Request>,
    workers: Vec<JoinHandle<()>>,
    service: &Service,
    stopper: &Stopper,
) -> Result<(), String> {
    let mut failure = None;
    while !stopper.is_stopping() {
        match server.recv() {
            Ok(req) => dispatch(req, &tx, service),
            // `recv` fails when unblocked by the stopper, or when tiny_http's listener
            // failed and stopped accepting (then nothing more arrives: stop too).
            Err(e) => {
                if !stopper.is_stopping() {
                    failure = Some(format!("the listener failed: {e}"));
                    stopper.stop();
                }
            }
        }
    }
    // Closing the queue lets each worker stop once the queue is empty.
    drop(tx);
    while !workers.iter().all(JoinHandle::is_finished) {
        if let Ok(Some(req)) = server.recv_timeout(DRAIN_POLL) {
            let _ = req.respond(response::error(&ApiError::shutting_down()));
        }
    }
    for w in workers {
        if w.join().is_err() && failure.is_none() {
            failure = Some("a worker thread panicked".into());
        }
    }
    failure.map_or(Ok(()), Err)
}

/// Answers a request at once or queues it for a worker.
fn dispatch(req: tiny_http::Request, tx: &SyncSender<tiny_http::Request>, service: &Service) {
    let reply = match route(req.method(), req.url()) {
        Route::Chat => match tx.try_send(req) {
            Ok(()) => return,
            Err(TrySendError::Full(req)) => (req, response::error(&ApiError::queue_full())),
            Err(TrySendError::Disconnected(req)) => {
                (req, response::error(&ApiError::shutting_down()))
            }
        },
        Route::Models => (req, service.models()),
        Route::WrongMethod(e, allow) => (req, response::error_allowing(&e, allow)),
        Route::NotFound(e) => (req, response::error(&e)),
    };
    let _ = reply.0.respond(reply.1);
}
