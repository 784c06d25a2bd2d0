//! The threads of the server. One acceptor thread runs the connections on a one-thread
//! tokio runtime with hyper: it reads requests, answers the cheap ones itself (model list,
//! unknown paths, wrong methods), reads a chat request's body, and hands it to a bounded
//! queue, answering HTTP 429 at once when the queue is full, so a burst never waits
//! unboundedly. W worker threads take chat requests from the queue and answer them with
//! the backend. A connection costs a task, not a thread: any number of keep-alive
//! connections are served side by side (tiny_http, before, kept four connection threads
//! and could leave a fifth connection of a burst unserved until another one closed).
//!
//! Shutdown: the acceptor stops taking work, the workers finish what is queued and in
//! flight, and meanwhile new requests get HTTP 503; once the workers are done the listener
//! closes, idle connections close at once and busy ones after their reply.

use super::config::ServeConfig;
use super::error::ApiError;
use super::handler::{route, Route, Service};
use super::response::{self, HttpResponse};
use anyhow::{bail, Context, Result};
use http_body_util::{BodyExt, LengthLimitError, Limited};
use hyper::body::{Bytes, Incoming};
use hyper::server::conn::http1;
use hyper::service::service_fn;
use hyper::Request;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::server::graceful::GracefulShutdown;
use std::convert::Infallible;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;
use tokio::sync::{oneshot, Notify};

/// How long the last connections may take to close after the workers are done: a client
/// that stopped halfway through a request holds its connection open, and must not hold
/// the shutdown.
const CLOSE_GRACE: Duration = Duration::from_secs(5);
/// The pause after a failed `accept` (out of file descriptors, say) before the next try:
/// retrying at once would spin while nothing can change.
const ACCEPT_BACKOFF: Duration = Duration::from_millis(10);

/// Stops a running server from any thread (a signal handler, a test).
#[derive(Clone)]
pub struct Stopper {
    stopping: Arc<AtomicBool>,
    wake: Arc<Notify>,
}

impl Stopper {
    /// Starts the graceful shutdown and returns at once; [`ServerHandle::wait`] returns
    /// when it is complete. Calling it again does nothing.
    pub fn stop(&self) {
        if !self.stopping.swap(true, Ordering::SeqCst) {
            // A permit is kept when the acceptor is not waiting at this instant.
            self.wake.notify_one();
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

    /// Waits until the server has stopped (after [`Stopper::stop`]); the error says what
    /// went wrong on the way.
    pub fn wait(self) -> Result<()> {
        match self.acceptor.join() {
            Ok(Ok(())) => Ok(()),
            Ok(Err(e)) => bail!("server on {}: {e}", self.addr),
            Err(_) => bail!("server on {}: the acceptor thread panicked", self.addr),
        }
    }
}

/// A chat request waiting for a worker: its body, and where its reply goes.
struct Job {
    body: Bytes,
    reply: oneshot::Sender<HttpResponse>,
}

/// What every connection's requests share.
struct Shared {
    service: Arc<Service>,
    body_timeout: Duration,
    stopper: Stopper,
    /// The workers' queue; taken (closed) when the shutdown starts.
    queue: Mutex<Option<SyncSender<Job>>>,
}

impl Shared {
    fn queue(&self) -> MutexGuard<'_, Option<SyncSender<Job>>> {
        // The guarded value is a channel end, whole whatever a panicking holder did.
        self.queue.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The reply to one request.
    async fn answer(&self, req: Request<Incoming>) -> HttpResponse {
        if self.stopper.is_stopping() {
            return response::error(&ApiError::shutting_down());
        }
        match route(req.method(), req.uri().path()) {
            Route::Chat => self.chat(req).await,
            Route::Models => self.service.models(),
            Route::WrongMethod(e, allow) => response::error_allowing(&e, allow),
            Route::NotFound(e) => response::error(&e),
        }
    }

    /// A chat request: its body read here, answered by a worker.
    async fn chat(&self, req: Request<Incoming>) -> HttpResponse {
        let body = match read_body(req, self.service.max_body, self.body_timeout).await {
            Ok(body) => body,
            Err(e) => return response::error(&e),
        };
        let (reply, replied) = oneshot::channel();
        let sent = match self.queue().as_ref() {
            Some(queue) => queue.try_send(Job { body, reply }),
            None => return response::error(&ApiError::shutting_down()),
        };
        match sent {
            Ok(()) => replied.await.unwrap_or_else(|_| {
                response::error(&ApiError::internal(
                    "the worker answering this request stopped".to_string(),
                ))
            }),
            Err(TrySendError::Full(_)) => response::error(&ApiError::queue_full()),
            Err(TrySendError::Disconnected(_)) => response::error(&ApiError::shutting_down()),
        }
    }
}

/// The body of `req`, refused (413) past `max` bytes: by its declared length before
/// anything is read, else while reading (a chunked body has no declared length); and
/// refused (408) when it takes longer than `limit` to arrive.
async fn read_body(req: Request<Incoming>, max: usize, limit: Duration) -> Result<Bytes, ApiError> {
    let declared = req
        .headers()
        .get(hyper::header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > max as u64) {
        return Err(ApiError::too_large(max));
    }
    let read = tokio::time::timeout(limit, Limited::new(req.into_body(), max).collect());
    let Ok(read) = read.await else {
        return Err(ApiError::too_slow(limit));
    };
    match read {
        Ok(collected) => Ok(collected.to_bytes()),
        Err(e) if e.downcast_ref::<LengthLimitError>().is_some() => Err(ApiError::too_large(max)),
        Err(e) => Err(ApiError::bad_request(
            "body",
            format!("cannot read the request body: {e}"),
        )),
    }
}

/// The worker threads still running, and a wake-up for the acceptor when none is.
#[derive(Default)]
struct Workers {
    running: AtomicUsize,
    done: Notify,
}

impl Workers {
    /// Returns once every worker has stopped.
    async fn all_done(&self) {
        while self.running.load(Ordering::SeqCst) > 0 {
            self.done.notified().await;
        }
    }
}

/// Counts a worker out when its thread ends, however it ends.
struct Running(Arc<Workers>);

impl Drop for Running {
    fn drop(&mut self) {
        if self.0.running.fetch_sub(1, Ordering::SeqCst) == 1 {
            self.0.done.notify_one();
        }
    }
}

/// Starts serving `backend` as configured and returns once the server listens.
pub fn start(
    backend: Arc<dyn crate::agent::backend::Backend>,
    config: ServeConfig,
) -> Result<ServerHandle> {
    if config.workers == 0 {
        bail!("workers: the server needs at least one worker");
    }
    // A zero-length channel hands a request over only to a worker blocked in `recv` at
    // that instant, and only one worker waits there at a time: idle workers would see
    // requests refused.
    if config.queue == 0 {
        bail!("queue: at least one request must be able to wait for a worker");
    }
    let listener = std::net::TcpListener::bind(config.addr.as_str())
        .with_context(|| format!("cannot listen on {}", config.addr))?;
    let addr = listener
        .local_addr()
        .with_context(|| format!("{}: no local address", config.addr))?;
    listener
        .set_nonblocking(true)
        .with_context(|| format!("{addr}: cannot make the listener non-blocking"))?;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_io()
        .enable_time()
        .build()
        .context("cannot start the server's runtime")?;
    let stopper = Stopper {
        stopping: Arc::new(AtomicBool::new(false)),
        wake: Arc::new(Notify::new()),
    };
    let body_timeout = config.body_timeout;
    let service = Arc::new(Service::new(backend, config.model_name, config.max_body));
    let (tx, rx) = sync_channel::<Job>(config.queue);
    let rx = Arc::new(Mutex::new(rx));
    let workers = Arc::new(Workers::default());
    let mut threads = Vec::with_capacity(config.workers);
    for n in 0..config.workers {
        let (rx, service) = (rx.clone(), service.clone());
        workers.running.fetch_add(1, Ordering::SeqCst);
        let running = Running(workers.clone());
        let w = std::thread::Builder::new()
            .name(format!("serve-worker-{n}"))
            .spawn(move || {
                let _running = running;
                work(&rx, &service);
            })
            .context("cannot start a worker thread")?;
        threads.push(w);
    }
    let shared = Arc::new(Shared {
        service,
        body_timeout,
        stopper: stopper.clone(),
        queue: Mutex::new(Some(tx)),
    });
    let acceptor = std::thread::Builder::new()
        .name("serve-acceptor".into())
        .spawn(move || {
            let served = runtime.block_on(accept(listener, shared, workers));
            drop(runtime);
            finish(served, threads)
        })
        .context("cannot start the acceptor thread")?;
    Ok(ServerHandle {
        addr,
        stopper,
        acceptor,
    })
}

/// A worker: answers queued chat requests until the queue is closed and empty.
fn work(rx: &Mutex<Receiver<Job>>, service: &Service) {
    loop {
        // The lock is held only while waiting for the next request.
        let next = match rx.lock() {
            Ok(rx) => rx.recv(),
            Err(poisoned) => poisoned.into_inner().recv(),
        };
        let Ok(job) = next else { return };
        let reply = service
            .chat_body(&job.body)
            .unwrap_or_else(|e| response::error(&e));
        // A client that went away cannot be told anything.
        let _ = job.reply.send(reply);
    }
}

/// The acceptor's serving and draining, on the runtime; the error is why serving failed.
async fn accept(
    listener: std::net::TcpListener,
    shared: Arc<Shared>,
    workers: Arc<Workers>,
) -> Result<(), String> {
    let listener = tokio::net::TcpListener::from_std(listener)
        .map_err(|e| format!("cannot serve on the listener: {e}"))?;
    let connections = GracefulShutdown::new();
    let wake = shared.stopper.wake.clone();
    while !shared.stopper.is_stopping() {
        tokio::select! {
            accepted = listener.accept() => take(accepted, &shared, &connections).await,
            () = wake.notified() => {}
        }
    }
    // Closing the queue lets each worker stop once the queue is empty; meanwhile every
    // new request gets HTTP 503 (`Shared::answer`).
    drop(shared.queue().take());
    loop {
        tokio::select! {
            accepted = listener.accept() => take(accepted, &shared, &connections).await,
            () = workers.all_done() => break,
        }
    }
    drop(listener);
    // Idle keep-alive connections close now, and none is busy: the workers are done.
    let _ = tokio::time::timeout(CLOSE_GRACE, connections.shutdown()).await;
    Ok(())
}

/// Serves an accepted connection on a task of its own (a failed `accept` is waited out).
async fn take(
    accepted: std::io::Result<(tokio::net::TcpStream, SocketAddr)>,
    shared: &Arc<Shared>,
    connections: &GracefulShutdown,
) {
    let stream = match accepted {
        Ok((stream, _)) => stream,
        Err(_) => {
            tokio::time::sleep(ACCEPT_BACKOFF).await;
            return;
        }
    };
    // Replies are written whole; waiting to fill a packet would only add latency.
    let _ = stream.set_nodelay(true);
    let shared = shared.clone();
    let service = service_fn(move |req| {
        let shared = shared.clone();
        async move { Ok::<_, Infallible>(shared.answer(req).await) }
    });
    // With a timer, hyper closes a connection whose request head takes over 30 s to arrive,
    // and so also one left idle for 30 s between requests.
    let connection = http1::Builder::new()
        .timer(TokioTimer::new())
        .serve_connection(TokioIo::new(stream), service);
    let connection = connections.watch(connection);
    // A client that goes away mid-request is not the server's failure.
    tokio::spawn(async move {
        let _ = connection.await;
    });
}

/// Joins the workers once serving has ended; the error says what failed.
fn finish(served: Result<(), String>, workers: Vec<JoinHandle<()>>) -> Result<(), String> {
    let mut failure = served.err();
    for w in workers {
        if w.join().is_err() && failure.is_none() {
            failure = Some("a worker thread panicked".into());
        }
    }
    failure.map_or(Ok(()), Err)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_last_worker_to_stop_wakes_the_acceptor() {
        let workers = Arc::new(Workers::default());
        workers.running.store(2, Ordering::SeqCst);
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_time()
            .build()
            .unwrap();
        let (a, b) = (Running(workers.clone()), Running(workers.clone()));
        drop(a);
        let waiting = rt.block_on(async {
            tokio::time::timeout(Duration::from_millis(20), workers.all_done())
                .await
                .is_err()
        });
        assert!(waiting, "one worker still runs");
        drop(b);
        rt.block_on(async {
            tokio::time::timeout(Duration::from_secs(5), workers.all_done())
                .await
                .expect("woken once both stopped");
        });
    }
}
