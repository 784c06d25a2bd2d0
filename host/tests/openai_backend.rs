//! The OpenAI-compatible backend against a fault-injecting server started inside the test
//! (tiny_http on 127.0.0.1): the exact request, retries, timeouts, malformed replies, client
//! errors, reasoning blocks, the response cache and bounded concurrency.

use drivelm::agent::backend::openai::{OpenAiBackend, OpenAiConfig};
use drivelm::agent::backend::{Backend, BackendError, Image, Query, Reply};
use drivelm::agent::prompt::Prompt;
use serde_json::{json, Value};
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};

mod common;
use common::test_server::{canned, Canned, TestServer};

/// A reply whose content is `content`, with usage counts when given.
fn ok(content: &str, usage: Option<(u64, u64)>) -> Canned {
    let mut v = json!({
        "id": "x", "object": "chat.completion",
        "choices": [{"index": 0, "message": {"role": "assistant", "content": content}, "finish_reason": "stop"}],
    });
    if let Some((p, c)) = usage {
        v["usage"] = json!({"prompt_tokens": p, "completion_tokens": c, "total_tokens": p + c});
    }
    canned(200, v.to_string())
}

/// The prompt of a request: the user message's string content or its last text part.
fn prompt_of(body: &Value) -> String {
    let content = &body["messages"].as_array().and_then(|m| m.last()).unwrap()["content"];
    match content {
        Value::String(s) => s.clone(),
        Value::Array(parts) => parts.last().unwrap()["text"].as_str().unwrap().to_string(),
        other => panic!("content {other}"),
    }
}

fn config(url: &str) -> OpenAiConfig {
    let mut c = OpenAiConfig::new(url, "vlm");
    c.backoff = Duration::from_millis(20);
    c.timeout = Duration::from_secs(5);
    c.retries = 2;
    c
}

fn backend(c: OpenAiConfig) -> OpenAiBackend {
    OpenAiBackend::new(c).unwrap()
}

fn image(camera: &str, bytes: &[u8]) -> Image {
    Image::sniff(camera, Arc::from(bytes)).unwrap()
}

/// A PNG signature and a payload: the backend only encodes the bytes.
const PNG: &[u8] = &[0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A, 1, 2, 3];
/// A JPEG start-of-image marker and a payload.
const JPG: &[u8] = &[0xFF, 0xD8, 0xFF, 0xE0, 9];

fn query<'a>(prompt: &'a str, images: &'a [Image]) -> Query<'a> {
    Query {
        id: "s_f_0",
        system: None,
        prompt: Prompt::bare(prompt),
        images,
        truth: None,
    }
}

fn one(b: &OpenAiBackend, q: Query<'_>) -> Result<Reply, BackendError> {
    b.answer(&[q]).pop().unwrap()
}

#[test]
fn sends_the_exact_request() {
    let srv = TestServer::start(|_, s| {
        let usage = (prompt_of(&s.body) == "two").then_some((321, 4));
        ok(&format!("re: {}", prompt_of(&s.body)), usage)
    });
    let mut c = config(&srv.url);
    c.api_key = Some("sk-test".into());
    c.system = Some("You drive.".into());
    c.temperature = 0.25;
    c.top_p = Some(0.9);
    c.max_tokens = 64;
    let b = backend(c);
    assert_eq!(b.name(), format!("openai:vlm@{}", srv.url));
    assert!(b.needs_images());
    let two = [image("CAM_FRONT", PNG), image("CAM_BACK", JPG)];
    let single = [image("CAM_FRONT", PNG)];
    let own_system = Query {
        system: Some("Be brief."),
        ..query("none", &[])
    };
    let replies = b.answer(&[query("two", &two), query("one", &single), own_system]);
    let texts: Vec<String> = replies
        .iter()
        .map(|r| r.as_ref().unwrap().text.clone())
        .collect();
    assert_eq!(texts, ["re: two", "re: one", "re: none"]);
    let r0 = replies[0].as_ref().unwrap();
    assert_eq!(
        (r0.prompt_tokens, r0.completion_tokens, r0.cached),
        (321, 4, false)
    );
    let r1 = replies[1].as_ref().unwrap();
    assert_eq!(
        (r1.prompt_tokens, r1.completion_tokens),
        (1, 3),
        "estimated without usage"
    );

    let mut seen = srv.requests();
    seen.sort_by_key(|s| prompt_of(&s.body));
    let [none, one, two] = &seen[..] else {
        panic!("{seen:?}")
    };
    for s in &seen {
        assert_eq!(s.path, "/v1/chat/completions");
        assert_eq!(s.authorization.as_deref(), Some("Bearer sk-test"));
    }
    let png = "data:image/png;base64,iVBORw0KGgoBAgM=";
    let jpg = "data:image/jpeg;base64,/9j/4Ak=";
    assert_eq!(
        two.body,
        json!({
            "model": "vlm",
            "messages": [
                {"role": "system", "content": "You drive."},
                {"role": "user", "content": [
                    {"type": "text", "text": "CAM_FRONT:"},
                    {"type": "image_url", "image_url": {"url": png}},
                    {"type": "text", "text": "CAM_BACK:"},
                    {"type": "image_url", "image_url": {"url": jpg}},
                    {"type": "text", "text": "two"},
                ]},
            ],
            "temperature": 0.25,
            "top_p": 0.9,
            "max_tokens": 64,
        })
    );
    assert_eq!(
        one.body["messages"][1]["content"],
        json!([{"type": "image_url", "image_url": {"url": png}}, {"type": "text", "text": "one"}]),
        "no camera label for a single image"
    );
    assert_eq!(
        none.body["messages"],
        json!([{"role": "system", "content": "Be brief."}, {"role": "user", "content": "none"}]),
        "the query's system message wins, and no images means a plain string"
    );
}

#[test]
fn server_errors_and_rate_limits_are_retried() {
    let srv = TestServer::start(|n, _| match n {
        0 => canned(500, "oops"),
        1 => Canned {
            headers: vec![("Retry-After", "0")],
            ..canned(429, "slow down")
        },
        _ => ok("Going ahead.", None),
    });
    let r = one(&backend(config(&srv.url)), query("q", &[])).unwrap();
    assert_eq!(r.text, "Going ahead.");
    assert_eq!(srv.requests().len(), 3);
}

#[test]
fn retry_after_is_obeyed() {
    let srv = TestServer::start(|n, _| match n {
        0 => Canned {
            headers: vec![("Retry-After", "0")],
            ..canned(429, "slow down")
        },
        _ => ok("fine", None),
    });
    let mut c = config(&srv.url);
    // A backoff far longer than the test: only the server's `Retry-After: 0` keeps it short.
    c.backoff = Duration::from_secs(30);
    let started = Instant::now();
    assert_eq!(one(&backend(c), query("q", &[])).unwrap().text, "fine");
    assert!(
        started.elapsed() < Duration::from_secs(5),
        "{:?}",
        started.elapsed()
    );
}

#[test]
fn a_slow_reply_times_out_and_the_retry_succeeds() {
    let srv = TestServer::start(|n, _| match n {
        0 => Canned {
            delay: Duration::from_millis(1000),
            ..ok("late", None)
        },
        _ => ok("in time", None),
    });
    let mut c = config(&srv.url);
    c.timeout = Duration::from_millis(250);
    let started = Instant::now();
    let r = one(&backend(c), query("q", &[])).unwrap();
    assert_eq!(r.text, "in time");
    assert!(
        started.elapsed() < Duration::from_millis(900),
        "{:?}",
        started.elapsed()
    );
    assert_eq!(srv.requests().len(), 2);
}

#[test]
fn malformed_replies_are_retried_then_transient() {
    let srv = TestServer::start(|n, _| match n {
        0 => canned(200, "not json at all"),
        1 => canned(200, r#"{"choices": []}"#),
        _ => canned(200, r#"{"choices": [{"message": {}}]}"#),
    });
    match one(&backend(config(&srv.url)), query("q", &[])) {
        Err(BackendError::Transient(m)) => {
            assert!(m.contains("no choices[0].message.content"), "{m}");
            assert!(m.contains("gave up after 3 attempts"), "{m}");
            assert!(m.contains(&srv.url), "{m}");
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(srv.requests().len(), 3);
    let srv = TestServer::start(|_, _| canned(200, "<html>"));
    let mut c = config(&srv.url);
    c.retries = 0;
    match one(&backend(c), query("q", &[])) {
        Err(BackendError::Transient(m)) => assert!(m.contains("reply is not JSON"), "{m}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn client_errors_are_permanent_and_not_retried() {
    let srv = TestServer::start(|_, _| canned(400, r#"{"error":{"message":"bad image"}}"#));
    match one(&backend(config(&srv.url)), query("q", &[])) {
        Err(BackendError::Permanent(m)) => {
            assert!(m.contains("HTTP 400") && m.contains("bad image"), "{m}")
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(srv.requests().len(), 1, "no retry on a client error");
}

#[test]
fn reasoning_blocks_are_removed() {
    let srv = TestServer::start(|_, _| ok("<think>3 cars, 1 light.</think>\n\nGoing ahead.", None));
    let r = one(&backend(config(&srv.url)), query("q", &[])).unwrap();
    assert_eq!(r.text, "Going ahead.");
    assert_eq!(
        r.completion_tokens, 3,
        "counted on the answer, not the block"
    );
}

#[test]
fn a_rerun_is_served_by_the_cache() {
    let dir = tempfile::tempdir().unwrap();
    let images = [image("CAM_FRONT", PNG), image("CAM_BACK", JPG)];
    let queries = [query("a", &images), query("b", &[])];
    let cfg = |url: &str| {
        let mut c = config(url);
        c.cache_dir = Some(dir.path().to_path_buf());
        c
    };
    let first: Vec<Reply> = {
        let srv = TestServer::start(|_, s| {
            ok(
                &format!("<think>x</think>{}", prompt_of(&s.body)),
                Some((9, 1)),
            )
        });
        let r = backend(cfg(&srv.url)).answer(&queries);
        assert_eq!(srv.requests().len(), 2);
        r.into_iter().map(Result::unwrap).collect()
    };
    assert!(first.iter().all(|r| !r.cached));
    let srv = TestServer::start(|_, _| canned(500, "down"));
    let again: Vec<Reply> = backend(cfg(&srv.url))
        .answer(&queries)
        .into_iter()
        .map(Result::unwrap)
        .collect();
    assert_eq!(srv.requests().len(), 0, "nothing asked");
    for (a, b) in first.iter().zip(&again) {
        assert!(b.cached);
        assert_eq!(
            (&a.text, a.prompt_tokens, a.completion_tokens),
            (&b.text, b.prompt_tokens, b.completion_tokens)
        );
    }
    assert_eq!(again[0].text, "a");

    // One file per request, named by its key, with the texts and the raw reply, no images.
    let files: Vec<std::path::PathBuf> = walk(dir.path());
    assert_eq!(files.len(), 2);
    let with_images = files
        .iter()
        .find(|p| std::fs::read_to_string(p).unwrap().contains("CAM_BACK:"))
        .unwrap();
    let entry: Value =
        serde_json::from_str(&std::fs::read_to_string(with_images).unwrap()).unwrap();
    let key = entry["key"].as_str().unwrap();
    assert_eq!(
        with_images.file_name().unwrap().to_str().unwrap(),
        format!("{key}.json")
    );
    assert_eq!(
        with_images
            .parent()
            .unwrap()
            .file_name()
            .unwrap()
            .to_str()
            .unwrap(),
        &key[..2]
    );
    assert_eq!(entry["model"], "vlm");
    assert_eq!(entry["reply"]["content"], "<think>x</think>a");
    assert!(!entry.to_string().contains("base64"), "{entry}");

    // A damaged entry is an error that names its file.
    std::fs::write(with_images, "{ not json").unwrap();
    match backend(cfg(&srv.url)).answer(&queries).remove(0) {
        Err(BackendError::Permanent(m)) => {
            assert!(m.contains(&with_images.display().to_string()), "{m}")
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(srv.requests().len(), 0);
}

fn walk(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[test]
fn concurrency_is_bounded() {
    let srv = TestServer::start(|_, s| Canned {
        delay: Duration::from_millis(100),
        ..ok(&prompt_of(&s.body), None)
    });
    let mut c = config(&srv.url);
    c.concurrency = 3;
    let prompts: Vec<String> = (0..9).map(|i| format!("q{i}")).collect();
    let queries: Vec<Query<'_>> = prompts.iter().map(|p| query(p, &[])).collect();
    let texts: Vec<String> = backend(c)
        .answer(&queries)
        .into_iter()
        .map(|r| r.unwrap().text)
        .collect();
    assert_eq!(texts, prompts, "results in input order");
    let max = srv.max_in_flight.load(Ordering::SeqCst);
    assert!((2..=3).contains(&max), "max in flight {max}");
}

#[test]
fn bad_settings_are_refused_by_name() {
    for (change, field) in [
        (
            Box::new(|c: &mut OpenAiConfig| c.base_url = "localhost:8000".into())
                as Box<dyn Fn(&mut OpenAiConfig)>,
            "base_url",
        ),
        (
            Box::new(|c: &mut OpenAiConfig| c.top_p = Some(0.0)),
            "top_p",
        ),
        (
            Box::new(|c: &mut OpenAiConfig| c.temperature = f64::NAN),
            "temperature",
        ),
        (
            Box::new(|c: &mut OpenAiConfig| c.concurrency = 0),
            "concurrency",
        ),
        (
            Box::new(|c: &mut OpenAiConfig| c.max_tokens = 0),
            "max_tokens",
        ),
    ] {
        let mut c = OpenAiConfig::new("http://127.0.0.1:1/v1", "m");
        change(&mut c);
        let e = OpenAiBackend::new(c).err().unwrap().to_string();
        assert!(e.starts_with(field), "{e}");
    }
}
