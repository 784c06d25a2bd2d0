//! The OpenAI-compatible server over a test backend: our own OpenAI backend pointed at it
//! gets exactly the backend's direct answers; the model list; each error status and its
//! body; the streamed format; a full queue; a burst of keep-alive connections; the graceful
//! shutdown.

use drivelm::agent::backend::openai::{OpenAiBackend, OpenAiConfig};
use drivelm::agent::backend::{Backend, BackendError, Image, Query, Reply};
use drivelm::agent::prompt::Prompt;
use drivelm::serve::{self, ServeConfig, ServerHandle};
use serde_json::{json, Value};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Answers with a deterministic function of the query; `transient` and `permanent`
/// prompts fail that way. When gated, each answer waits until the gate opens.
#[derive(Default)]
struct Echo {
    gated: bool,
    open: AtomicBool,
    started: AtomicUsize,
}

/// How long a gated answer waits at most, so a failing test cannot hang.
const GATE_LIMIT: Duration = Duration::from_secs(10);

impl Echo {
    fn gated() -> Arc<Echo> {
        Arc::new(Echo {
            gated: true,
            ..Echo::default()
        })
    }

    fn wait_started(&self, n: usize) {
        let t = Instant::now();
        while self.started.load(Ordering::SeqCst) < n {
            assert!(t.elapsed() < GATE_LIMIT, "the backend was never asked");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    fn text(q: &Query<'_>) -> String {
        let images: Vec<String> = q
            .images
            .iter()
            .map(|i| {
                let sum: u64 = i.bytes.iter().map(|&b| u64::from(b)).sum();
                // Camera names only travel with two images or more (single ones are unlabelled).
                let cam = if q.images.len() > 1 {
                    i.camera.as_str()
                } else {
                    "-"
                };
                format!("{cam}/{}/{}/{sum}", i.mime, i.bytes.len())
            })
            .collect();
        format!(
            "system={:?} prompt={:?} images={images:?}",
            q.system,
            q.prompt.render()
        )
    }
}

impl Backend for Echo {
    fn name(&self) -> String {
        "echo".into()
    }

    fn needs_images(&self) -> bool {
        true
    }

    fn answer(&self, queries: &[Query<'_>]) -> Vec<Result<Reply, BackendError>> {
        self.started.fetch_add(1, Ordering::SeqCst);
        let t = Instant::now();
        while self.gated && !self.open.load(Ordering::SeqCst) && t.elapsed() < GATE_LIMIT {
            std::thread::sleep(Duration::from_millis(5));
        }
        queries
            .iter()
            .map(|q| match q.prompt.render().as_str() {
                "transient" => Err(BackendError::Transient("busy, try later".into())),
                "permanent" => Err(BackendError::Permanent("cannot answer this".into())),
                _ => Ok(Reply {
                    text: Echo::text(q),
                    prompt_tokens: q.prompt.render().len() as u64,
                    completion_tokens: 7,
                    seconds: 0.0,
                    cached: false,
                }),
            })
            .collect()
    }
}

fn start(backend: Arc<Echo>, tune: impl FnOnce(&mut ServeConfig)) -> ServerHandle {
    let mut c = ServeConfig::new("drivelm-echo");
    c.addr = "127.0.0.1:0".into();
    tune(&mut c);
    serve::start(backend, c).unwrap()
}

fn url(h: &ServerHandle, path: &str) -> String {
    format!("http://{}{path}", h.addr())
}

/// Status, `Retry-After`, `Content-Type` and body of a reply.
struct Got {
    status: u16,
    retry_after: Option<String>,
    content_type: String,
    allow: Option<String>,
    body: String,
}

impl Got {
    fn json(&self) -> Value {
        serde_json::from_str(&self.body).unwrap_or_else(|e| panic!("{e}: {}", self.body))
    }
}

fn agent() -> ureq::Agent {
    ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs(20)))
        .build()
        .into()
}

fn got(mut r: ureq::http::Response<ureq::Body>) -> Got {
    let h = |name: &str| {
        r.headers()
            .get(name)
            .and_then(|v| v.to_str().ok())
            .map(str::to_string)
    };
    let (retry_after, allow) = (h("retry-after"), h("allow"));
    let content_type = h("content-type").unwrap_or_default();
    Got {
        status: r.status().as_u16(),
        retry_after,
        allow,
        content_type,
        body: r.body_mut().read_to_string().unwrap(),
    }
}

fn post(url: &str, body: &str) -> Got {
    got(agent()
        .post(url)
        .header("Content-Type", "application/json")
        .send(body)
        .unwrap())
}

fn get(url: &str) -> Got {
    got(agent().get(url).call().unwrap())
}

fn chat(prompt: &str) -> String {
    json!({"model": "m", "messages": [{"role": "user", "content": prompt}]}).to_string()
}

/// The error object of a reply, after checking its status and shape.
fn error_of(g: &Got, status: u16) -> Value {
    assert_eq!(g.status, status, "{}", g.body);
    assert!(
        g.content_type.starts_with("application/json"),
        "{}",
        g.content_type
    );
    let e = g.json()["error"].clone();
    for field in ["message", "type", "param", "code"] {
        assert!(e.get(field).is_some(), "no {field} in {e}");
    }
    assert!(e["message"].as_str().is_some_and(|m| !m.is_empty()), "{e}");
    e
}

fn image(camera: &str, bytes: Vec<u8>) -> Image {
    Image::sniff(camera, Arc::from(bytes)).unwrap()
}

fn png(payload: u8) -> Vec<u8> {
    let mut b = vec![0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];
    b.extend((0..300u32).map(|i| (i as u8).wrapping_mul(payload)));
    b
}

fn jpeg() -> Vec<u8> {
    vec![0xFF, 0xD8, 0xFF, 0xE0, 0, 16, b'J', b'F', b'I', b'F']
}

#[test]
fn our_openai_backend_gets_the_backends_own_answers() {
    let echo = Arc::new(Echo::default());
    let h = start(echo.clone(), |_| {});
    let one = [image("CAM_FRONT", png(3))];
    let three = [
        image("CAM_FRONT", png(5)),
        image("CAM_BACK", jpeg()),
        image("CAM_FRONT_LEFT", png(7)),
    ];
    let two = [image("CAM_FRONT", png(1)), image("CAM_BACK", jpeg())];
    let q = |system, prompt, images| Query {
        id: "s_f_0",
        system,
        prompt: Prompt::bare(prompt),
        images,
        truth: None,
    };
    let queries = [
        q(None, "What is ahead?", &[][..]),
        q(
            Some("You drive."),
            "Context: Q: a A: b\nQuestion: c",
            &one[..],
        ),
        q(None, "multi\nline  prompt ", &three[..]),
        q(None, "Answer:", &two[..]),
        q(None, "", &two[..]),
        q(None, "CAM_FRONT:", &[][..]),
    ];
    let direct = echo.answer(&queries);
    let mut cfg = OpenAiConfig::new(format!("http://{}/v1", h.addr()), "drivelm-echo");
    cfg.concurrency = 3;
    let remote = OpenAiBackend::new(cfg).unwrap().answer(&queries);
    for (d, r) in direct.iter().zip(&remote) {
        let (d, r) = (d.as_ref().unwrap(), r.as_ref().unwrap());
        assert_eq!(r.text, d.text);
        assert_eq!(
            (r.prompt_tokens, r.completion_tokens),
            (d.prompt_tokens, d.completion_tokens)
        );
    }
    h.shutdown().unwrap();
}

#[test]
fn lists_the_served_model() {
    let h = start(Arc::new(Echo::default()), |_| {});
    let g = get(&url(&h, "/v1/models"));
    assert_eq!(g.status, 200);
    assert_eq!(
        g.json(),
        json!({"object": "list", "data": [
            {"id": "drivelm-echo", "object": "model", "created": 0, "owned_by": "drivelm"}
        ]})
    );
    h.shutdown().unwrap();
}

#[test]
fn answers_in_the_chat_completion_shape() {
    let h = start(Arc::new(Echo::default()), |_| {});
    let g = post(&url(&h, "/v1/chat/completions"), &chat("hello"));
    assert_eq!(g.status, 200, "{}", g.body);
    let v = g.json();
    assert!(v["id"].as_str().unwrap().starts_with("chatcmpl-"), "{v}");
    assert_eq!(v["object"], "chat.completion");
    assert!(v["created"].as_u64().unwrap() > 1_600_000_000);
    assert_eq!(v["model"], "m", "the request's model is echoed");
    assert_eq!(v["choices"][0]["message"]["role"], "assistant");
    assert_eq!(
        v["choices"][0]["message"]["content"],
        "system=None prompt=\"hello\" images=[]"
    );
    assert_eq!(v["choices"][0]["finish_reason"], "stop");
    assert_eq!(
        v["usage"],
        json!({"prompt_tokens": 5, "completion_tokens": 7, "total_tokens": 12})
    );
    h.shutdown().unwrap();
}

#[test]
fn streams_server_sent_events() {
    let h = start(Arc::new(Echo::default()), |_| {});
    let body = json!({"model": "m", "stream": true,
                      "messages": [{"role": "user", "content": [{"type": "text", "text": "hi"}]}]});
    let g = post(&url(&h, "/v1/chat/completions"), &body.to_string());
    assert_eq!(g.status, 200, "{}", g.body);
    assert!(
        g.content_type.starts_with("text/event-stream"),
        "{}",
        g.content_type
    );
    let events: Vec<&str> = g
        .body
        .split("\n\n")
        .filter(|e| !e.is_empty())
        .map(|e| e.strip_prefix("data: ").unwrap())
        .collect();
    assert_eq!(events.len(), 3, "{}", g.body);
    assert_eq!(events[2], "[DONE]");
    let first: Value = serde_json::from_str(events[0]).unwrap();
    let last: Value = serde_json::from_str(events[1]).unwrap();
    assert_eq!(first["object"], "chat.completion.chunk");
    assert_eq!(first["id"], last["id"]);
    assert_eq!(
        first["choices"][0]["delta"],
        json!({"role": "assistant", "content": "system=None prompt=\"hi\" images=[]"})
    );
    assert_eq!(first["choices"][0]["finish_reason"], Value::Null);
    assert_eq!(last["choices"][0]["delta"], json!({}));
    assert_eq!(last["choices"][0]["finish_reason"], "stop");
    h.shutdown().unwrap();
}

#[test]
fn errors_have_openais_shape_and_status() {
    let h = start(Arc::new(Echo::default()), |c| c.max_body = 1024);
    let chat_url = url(&h, "/v1/chat/completions");

    let e = error_of(&post(&chat_url, "{\"messages\": [oops"), 400);
    assert_eq!(e["type"], "invalid_request_error");

    let e = error_of(
        &post(
            &chat_url,
            r#"{"messages": [{"role": "system", "content": "s"}]}"#,
        ),
        400,
    );
    assert_eq!(e["param"], "messages");

    let http_image = json!({"messages": [{"role": "system", "content": "s"}, {"role": "user", "content": [
        {"type": "image_url", "image_url": {"url": "https://example.invalid/a.png"}},
        {"type": "text", "text": "q"}]}]});
    let e = error_of(&post(&chat_url, &http_image.to_string()), 400);
    assert_eq!(e["param"], "messages[1].content[0].image_url.url");
    assert!(
        e["message"]
            .as_str()
            .unwrap()
            .contains("only data: URLs are accepted"),
        "{e}"
    );

    let e = error_of(&get(&url(&h, "/v1/embeddings")), 404);
    assert_eq!(e["code"], "unknown_url");

    let g = get(&chat_url);
    let e = error_of(&g, 405);
    assert_eq!(e["code"], "method_not_allowed");
    assert_eq!(g.allow.as_deref(), Some("POST"));

    let e = error_of(&post(&chat_url, &chat(&"x".repeat(4096))), 413);
    assert_eq!(e["code"], "request_too_large");

    let g = post(&chat_url, &chat("transient"));
    let e = error_of(&g, 503);
    assert_eq!(g.retry_after.as_deref(), Some("1"));
    assert!(
        e["message"].as_str().unwrap().contains("busy, try later"),
        "{e}"
    );

    let g = post(&chat_url, &chat("permanent"));
    let e = error_of(&g, 500);
    assert!(
        e["message"]
            .as_str()
            .unwrap()
            .contains("cannot answer this"),
        "{e}"
    );
    assert_eq!(g.retry_after, None);

    // The server still answers after all of that.
    assert_eq!(post(&chat_url, &chat("ok")).status, 200);
    h.shutdown().unwrap();
}

#[test]
fn a_full_queue_is_refused_at_once() {
    let echo = Echo::gated();
    let h = start(echo.clone(), |c| {
        c.workers = 1;
        c.queue = 1;
    });
    let chat_url = url(&h, "/v1/chat/completions");
    let (tx, rx) = std::sync::mpsc::channel();
    let send = |prompt: &'static str| {
        let (tx, chat_url) = (tx.clone(), chat_url.clone());
        std::thread::spawn(move || tx.send((prompt, post(&chat_url, &chat(prompt)))).unwrap())
    };
    let a = send("a");
    echo.wait_started(1);
    // One of b and c waits in the queue; the other finds it full.
    let (b, c) = (send("b"), send("c"));
    let (_, refused) = rx.recv_timeout(GATE_LIMIT).unwrap();
    let e = error_of(&refused, 429);
    assert_eq!(e["type"], "rate_limit_exceeded");
    assert_eq!(refused.retry_after.as_deref(), Some("1"));
    echo.open.store(true, Ordering::SeqCst);
    for _ in 0..2 {
        let (prompt, g) = rx.recv_timeout(GATE_LIMIT).unwrap();
        assert_eq!(g.status, 200, "{prompt}: {}", g.body);
    }
    for t in [a, b, c] {
        t.join().unwrap();
    }
    h.shutdown().unwrap();
}

#[test]
fn shutdown_finishes_the_request_in_flight() {
    let echo = Echo::gated();
    let h = start(echo.clone(), |c| c.workers = 1);
    let chat_url = url(&h, "/v1/chat/completions");
    let in_flight = {
        let chat_url = chat_url.clone();
        std::thread::spawn(move || post(&chat_url, &chat("slow")))
    };
    echo.wait_started(1);
    h.stopper().stop();
    // While the shutdown waits for the worker, new requests are turned away.
    let g = post(&chat_url, &chat("late"));
    let e = error_of(&g, 503);
    assert_eq!(e["code"], "shutting_down");
    assert_eq!(g.retry_after.as_deref(), Some("1"));
    let opener = {
        let echo = echo.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(200));
            echo.open.store(true, Ordering::SeqCst);
        })
    };
    let t = Instant::now();
    h.wait().unwrap();
    assert!(
        t.elapsed() >= Duration::from_millis(150),
        "wait() returned before the request was done"
    );
    let g = in_flight.join().unwrap();
    assert_eq!(g.status, 200, "{}", g.body);
    assert!(g.json()["choices"][0]["message"]["content"]
        .as_str()
        .unwrap()
        .contains("\"slow\""));
    opener.join().unwrap();
    assert_eq!(
        echo.started.load(Ordering::SeqCst),
        1,
        "the late request never reached the backend"
    );
}

/// How long a client of the burst below may wait for each answer; the server answers each
/// in a millisecond or so.
const BURST_LIMIT: Duration = Duration::from_secs(5);

/// Bursts in a row: with tiny_http, the server's crate until 2026-12-25, this test failed
/// in 4 runs of 4 (a connection of some burst unserved until its client gave up; 2 runs of 3
/// with 10 bursts, none with one), a race a single burst seldom lost.
const BURSTS: usize = 30;

#[test]
fn bursts_of_keep_alive_connections_are_served_at_once() {
    let h = start(Arc::new(Echo::default()), |_| {});
    let chat_url = url(&h, "/v1/chat/completions");
    for _ in 0..BURSTS {
        burst(&chat_url);
    }
    h.shutdown().unwrap();
}

/// Four times the server's workers, each client on a connection of its own that it keeps
/// open until every client has its answers: no connection may wait for another to close.
fn burst(chat_url: &str) {
    const CLIENTS: usize = 16;
    const QUESTIONS: usize = 3;
    let start_line = Arc::new(std::sync::Barrier::new(CLIENTS));
    let release = Arc::new(AtomicBool::new(false));
    let (tx, rx) = std::sync::mpsc::channel();
    let clients: Vec<_> = (0..CLIENTS)
        .map(|i| {
            let (chat_url, start_line, release, tx) = (
                chat_url.to_string(),
                start_line.clone(),
                release.clone(),
                tx.clone(),
            );
            std::thread::spawn(move || {
                let agent: ureq::Agent = ureq::Agent::config_builder()
                    .http_status_as_error(false)
                    .timeout_global(Some(BURST_LIMIT))
                    .build()
                    .into();
                start_line.wait();
                let answers: Result<Vec<u16>, String> = (0..QUESTIONS)
                    .map(|k| {
                        let mut r = agent
                            .post(&chat_url)
                            .header("Content-Type", "application/json")
                            .send(&chat(&format!("client {i}, question {k}")))
                            .map_err(|e| e.to_string())?;
                        // Read to the end, so that the connection is reused.
                        r.body_mut().read_to_string().map_err(|e| e.to_string())?;
                        Ok(r.status().as_u16())
                    })
                    .collect();
                tx.send((i, answers)).unwrap();
                let t = Instant::now();
                while !release.load(Ordering::SeqCst) && t.elapsed() < 4 * BURST_LIMIT {
                    std::thread::sleep(Duration::from_millis(5));
                }
                drop(agent);
            })
        })
        .collect();
    drop(tx);
    for _ in 0..CLIENTS {
        let (i, answers) = rx
            .recv_timeout(2 * BURST_LIMIT)
            .expect("a client of the burst got no answers");
        assert_eq!(answers, Ok(vec![200; QUESTIONS]), "client {i}");
    }
    release.store(true, Ordering::SeqCst);
    for c in clients {
        c.join().unwrap();
    }
}

#[test]
fn a_body_that_stops_arriving_gets_408() {
    use std::io::{Read, Write};
    let h = start(Arc::new(Echo::default()), |c| {
        c.body_timeout = Duration::from_millis(200);
    });
    let mut s = std::net::TcpStream::connect(h.addr()).unwrap();
    s.set_read_timeout(Some(BURST_LIMIT)).unwrap();
    // Headers announce 100 bytes; 4 of them come, then nothing.
    s.write_all(
        b"POST /v1/chat/completions HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 100\r\n\r\n{\"mo",
    )
    .unwrap();
    let t = Instant::now();
    let mut reply = Vec::new();
    let _ = s.read_to_end(&mut reply);
    let reply = String::from_utf8_lossy(&reply);
    assert!(reply.starts_with("HTTP/1.1 408"), "{reply}");
    assert!(reply.contains("request_timeout"), "{reply}");
    assert!(t.elapsed() < BURST_LIMIT, "the reply waited for the client");
    // Other clients were served all along.
    assert_eq!(
        post(&url(&h, "/v1/chat/completions"), &chat("ok")).status,
        200
    );
    h.shutdown().unwrap();
}

#[test]
fn bad_settings_are_refused_by_name() {
    for (tune, field) in [
        (
            Box::new(|c: &mut ServeConfig| c.workers = 0) as Box<dyn Fn(&mut ServeConfig)>,
            "workers",
        ),
        (Box::new(|c: &mut ServeConfig| c.queue = 0), "queue"),
        (
            Box::new(|c: &mut ServeConfig| c.addr = "999.0.0.1:0".into()),
            "999.0.0.1:0",
        ),
    ] {
        let mut c = ServeConfig::new("m");
        c.addr = "127.0.0.1:0".into();
        tune(&mut c);
        let e = serve::start(Arc::new(Echo::default()), c)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains(field), "{e}");
    }
}
