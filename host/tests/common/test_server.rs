//! A fault-injecting HTTP server for the OpenAI-style clients (the agent's `openai`
//! backend, the evaluation's judge): each request is served on its own thread with a
//! reply chosen by the test from the request number and what was sent, after a chosen
//! delay; the server records every request and the largest number in flight at once.

use serde_json::Value;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// What the test server saw of one request.
#[derive(Debug, Clone)]
pub struct Seen {
    /// The JSON body (`null` when it is not JSON).
    pub body: Value,
    /// The `Authorization` header.
    pub authorization: Option<String>,
    /// The request path.
    pub path: String,
}

/// The test server's reply: status, body, delay before replying, extra headers.
pub struct Canned {
    pub status: u16,
    pub body: String,
    pub delay: Duration,
    pub headers: Vec<(&'static str, &'static str)>,
}

/// A reply with `status` and `body`, at once and without extra headers.
pub fn canned(status: u16, body: impl Into<String>) -> Canned {
    Canned {
        status,
        body: body.into(),
        delay: Duration::ZERO,
        headers: Vec::new(),
    }
}

impl From<(u16, String, Duration)> for Canned {
    fn from((status, body, delay): (u16, String, Duration)) -> Canned {
        Canned {
            delay,
            ..canned(status, body)
        }
    }
}

/// The running server; dropping it stops it.
pub struct TestServer {
    server: Arc<tiny_http::Server>,
    /// Its base URL, `http://127.0.0.1:PORT/v1`.
    pub url: String,
    seen: Arc<Mutex<Vec<Seen>>>,
    /// The largest number of requests in flight at once.
    pub max_in_flight: Arc<AtomicUsize>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl TestServer {
    /// Serves each request on its own thread with `reply(n, seen)` (n = 0, 1, ... in
    /// arrival order).
    pub fn start<R: Into<Canned>>(
        reply: impl Fn(usize, &Seen) -> R + Send + Sync + 'static,
    ) -> Self {
        let server = Arc::new(tiny_http::Server::http("127.0.0.1:0").unwrap());
        let port = server.server_addr().to_ip().unwrap().port();
        let seen = Arc::new(Mutex::new(Vec::new()));
        let in_flight = Arc::new(AtomicUsize::new(0));
        let max_in_flight = Arc::new(AtomicUsize::new(0));
        let reply = Arc::new(reply);
        let thread = {
            let (server, seen, max_in_flight) =
                (server.clone(), seen.clone(), max_in_flight.clone());
            std::thread::spawn(move || {
                let mut workers = Vec::new();
                for mut req in server.incoming_requests() {
                    let (seen, reply) = (seen.clone(), reply.clone());
                    let (in_flight, max_in_flight) = (in_flight.clone(), max_in_flight.clone());
                    workers.push(std::thread::spawn(move || {
                        let now = in_flight.fetch_add(1, Ordering::SeqCst) + 1;
                        max_in_flight.fetch_max(now, Ordering::SeqCst);
                        let mut body = String::new();
                        req.as_reader().read_to_string(&mut body).unwrap();
                        let s = Seen {
                            body: serde_json::from_str(&body).unwrap_or(Value::Null),
                            authorization: req
                                .headers()
                                .iter()
                                .find(|h| h.field.equiv("Authorization"))
                                .map(|h| h.value.as_str().to_string()),
                            path: req.url().to_string(),
                        };
                        let n = {
                            let mut all = seen.lock().unwrap();
                            all.push(s.clone());
                            all.len() - 1
                        };
                        let c: Canned = reply(n, &s).into();
                        std::thread::sleep(c.delay);
                        in_flight.fetch_sub(1, Ordering::SeqCst);
                        let mut r =
                            tiny_http::Response::from_string(c.body).with_status_code(c.status);
                        for (k, v) in c.headers {
                            r.add_header(tiny_http::Header::from_bytes(k, v).unwrap());
                        }
                        let _ = req.respond(r);
                    }));
                }
                for w in workers {
                    let _ = w.join();
                }
            })
        };
        TestServer {
            server,
            url: format!("http://127.0.0.1:{port}/v1"),
            seen,
            max_in_flight,
            thread: Some(thread),
        }
    }

    /// Every request so far, in arrival order.
    pub fn requests(&self) -> Vec<Seen> {
        self.seen.lock().unwrap().clone()
    }
}

impl Drop for TestServer {
    fn drop(&mut self) {
        self.server.unblock();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
