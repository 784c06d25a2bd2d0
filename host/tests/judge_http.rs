//! The judge client against an OpenAI-compatible server started inside the test (tiny_http
//! on 127.0.0.1): the request it sends, retries on errors, timeouts on slow replies,
//! malformed replies, unparsable scores, the cache, bounded concurrency, deduplication.

use drivelm::eval::judge::{
    user_message, ChatClient, Judge, JudgeCache, JudgeConfig, Verdict, SYSTEM,
};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

mod common;
use common::test_server::TestServer;

fn ok(content: &str) -> String {
    serde_json::json!({
        "id": "x", "object": "chat.completion",
        "choices": [{"index": 0, "message": {"role": "assistant", "content": content}, "finish_reason": "stop"}],
        "usage": {"total_tokens": 1}
    })
    .to_string()
}

fn config(url: &str) -> JudgeConfig {
    let mut c = JudgeConfig::official(url, "judge-model");
    c.backoff = Duration::from_millis(20);
    c.timeout = Duration::from_secs(5);
    c.retries = 2;
    c
}

fn judge(cfg: JudgeConfig, cache: Option<JudgeCache>) -> Judge {
    Judge {
        model: cfg.model.clone(),
        cache,
        client: Some(ChatClient::new(cfg)),
    }
}

#[test]
fn sends_the_official_request_and_reads_the_score() {
    let srv = TestServer::start(|_, _| (200, ok(" 73\n"), Duration::ZERO));
    let mut cfg = config(&srv.url);
    cfg.api_key = Some("sk-test".into());
    let v = judge(cfg, None).judge_all(&[("my answer", "the truth")]);
    assert_eq!(v, [Verdict::Score(73.0, " 73\n".into())]);
    let r = &srv.requests()[0];
    assert_eq!(r.path, "/v1/chat/completions");
    assert_eq!(r.authorization.as_deref(), Some("Bearer sk-test"));
    assert_eq!(r.body["model"], "judge-model");
    assert_eq!(r.body["temperature"], 0.6);
    assert_eq!(r.body["max_tokens"], 3000);
    assert_eq!(r.body["messages"][0]["role"], "system");
    assert_eq!(r.body["messages"][0]["content"], SYSTEM);
    assert_eq!(r.body["messages"][1]["role"], "user");
    assert_eq!(
        r.body["messages"][1]["content"],
        user_message("my answer", "the truth")
    );
}

#[test]
fn server_errors_and_rate_limits_are_retried() {
    let srv = TestServer::start(|n, _| match n {
        0 => (500, "oops".into(), Duration::ZERO),
        1 => (429, "slow down".into(), Duration::ZERO),
        _ => (200, ok("Score: 41"), Duration::ZERO),
    });
    let v = judge(config(&srv.url), None).judge_all(&[("a", "b")]);
    assert_eq!(v[0].score(), Some(41.0));
    assert_eq!(srv.requests().len(), 3);
}

#[test]
fn client_errors_fail_at_once_and_are_reported_not_zero() {
    let srv = TestServer::start(|_, _| (401, "{\"error\":\"bad key\"}".into(), Duration::ZERO));
    let v = judge(config(&srv.url), None).judge_all(&[("a", "b")]);
    match &v[0] {
        Verdict::Failed(reason) => assert!(reason.contains("HTTP 401"), "{reason}"),
        other => panic!("{other:?}"),
    }
    assert_eq!(srv.requests().len(), 1, "no retry on a client error");
}

#[test]
fn slow_replies_time_out_within_the_bound() {
    let srv = TestServer::start(|_, _| (200, ok("50"), Duration::from_millis(1500)));
    let mut cfg = config(&srv.url);
    cfg.timeout = Duration::from_millis(200);
    cfg.retries = 1;
    let start = Instant::now();
    let v = judge(cfg, None).judge_all(&[("a", "b")]);
    let took = start.elapsed();
    match &v[0] {
        Verdict::Failed(reason) => assert!(reason.contains("gave up after 2 attempts"), "{reason}"),
        other => panic!("{other:?}"),
    }
    assert!(took < Duration::from_millis(1400), "took {took:?}");
    assert_eq!(srv.requests().len(), 2);
}

#[test]
fn malformed_replies_are_retried_then_reported() {
    let srv = TestServer::start(|n, _| match n {
        0 => (200, "not json at all".into(), Duration::ZERO),
        1 => (200, "{\"choices\": []}".into(), Duration::ZERO),
        _ => (
            200,
            "{\"choices\": [{\"message\": {}}]}".into(),
            Duration::ZERO,
        ),
    });
    let v = judge(config(&srv.url), None).judge_all(&[("a", "b")]);
    match &v[0] {
        Verdict::Failed(reason) => {
            assert!(reason.contains("no choices[0].message.content"), "{reason}")
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(srv.requests().len(), 3);
}

#[test]
fn unreadable_scores_fail_and_are_not_cached() {
    let dir = tempfile::tempdir().unwrap();
    let srv = TestServer::start(|_, _| (200, ok("I would not rate this."), Duration::ZERO));
    let j = judge(config(&srv.url), Some(JudgeCache::new(dir.path())));
    let v = j.judge_all(&[("a", "b")]);
    assert!(
        matches!(&v[0], Verdict::Failed(r) if r.contains("no score")),
        "{v:?}"
    );
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn a_rerun_is_served_by_the_cache() {
    let dir = tempfile::tempdir().unwrap();
    let pairs = [("a", "b"), ("c", "d")];
    {
        let srv = TestServer::start(|n, _| (200, ok(&format!("{}", 10 + n)), Duration::ZERO));
        let v = judge(config(&srv.url), Some(JudgeCache::new(dir.path()))).judge_all(&pairs);
        assert!(v.iter().all(|v| v.score().is_some()));
        assert_eq!(srv.requests().len(), 2);
    }
    // The server is gone: every score comes from the cache, and the same ones.
    let first: Vec<Option<f64>> = {
        let srv = TestServer::start(|_, _| (500, "down".into(), Duration::ZERO));
        let v = judge(config(&srv.url), Some(JudgeCache::new(dir.path()))).judge_all(&pairs);
        assert_eq!(srv.requests().len(), 0, "nothing asked");
        v.iter().map(Verdict::score).collect()
    };
    assert!(first.iter().all(Option::is_some));
    // Without a client at all, the cache still answers.
    let offline = Judge {
        model: "judge-model".into(),
        cache: Some(JudgeCache::new(dir.path())),
        client: None,
    };
    let v: Vec<Option<f64>> = offline
        .judge_all(&pairs)
        .iter()
        .map(Verdict::score)
        .collect();
    assert_eq!(v, first);
}

#[test]
fn reasoning_blocks_are_removed_before_the_score_is_read() {
    // Without the removal the numbers of the block would make "several numbers".
    const REPLY: &str = "<think>It names 2 of the 3 objects: 60 or 70.</think>\n\n65";
    let dir = tempfile::tempdir().unwrap();
    let srv = TestServer::start(|_, _| (200, ok(REPLY), Duration::ZERO));
    let v = judge(config(&srv.url), Some(JudgeCache::new(dir.path()))).judge_all(&[("a", "b")]);
    assert_eq!(v, [Verdict::Score(65.0, REPLY.into())]);
    // The cache keeps the reply as received, and a cached reply is read the same way.
    let cache = JudgeCache::new(dir.path());
    let entry = cache.get("judge-model", SYSTEM, &user_message("a", "b"));
    assert_eq!(entry.unwrap().as_deref(), Some(REPLY));
    let offline = Judge {
        model: "judge-model".into(),
        cache: Some(cache),
        client: None,
    };
    assert_eq!(offline.judge_all(&[("a", "b")])[0].score(), Some(65.0));
}

#[test]
fn concurrency_is_bounded_and_identical_prompts_are_asked_once() {
    let srv = TestServer::start(|_, _| (200, ok("60"), Duration::from_millis(150)));
    let mut cfg = config(&srv.url);
    cfg.concurrency = 3;
    let answers: Vec<String> = (0..9).map(|i| format!("answer {i}")).collect();
    let mut pairs: Vec<(&str, &str)> = answers.iter().map(|a| (a.as_str(), "truth")).collect();
    pairs.push(("answer 0", "truth"));
    let v = judge(cfg, None).judge_all(&pairs);
    assert_eq!(v.len(), 10);
    assert!(v.iter().all(|v| v.score() == Some(60.0)));
    assert_eq!(srv.requests().len(), 9, "the repeated prompt is sent once");
    let max = srv.max_in_flight.load(Ordering::SeqCst);
    assert!((2..=3).contains(&max), "max in flight {max}");
}

const GT: &str = r#"{"s1": {"key_frames": {"f1": {"QA": {
  "perception": [
    {"Q": "What are the important objects?", "A": "A car <c1,CAM_FRONT,100.0,200.0>.", "tag": [2]},
    {"Q": "Is it moving? Please select the correct answer from the following options: A. Yes. B. No. C. Maybe. D. Stopped.", "A": "B", "tag": [0]}
  ],
  "prediction": [
    {"Q": "What object should the ego vehicle notice first?", "A": "Firstly, notice <c1,CAM_FRONT,100.0,200.0>.", "tag": [3]}
  ],
  "planning": [{"Q": "What are safe actions?", "A": "Keep going.", "tag": [1]}],
  "behavior": []
}}}}}"#;

#[test]
fn drivelm_eval_with_a_live_judge_and_then_from_its_cache() {
    let dir = tempfile::tempdir().unwrap();
    let gt = dir.path().join("gt.json");
    let pred = dir.path().join("pred.json");
    std::fs::write(&gt, GT).unwrap();
    let answers = [
        "A car at 101.0,199.0.",
        "B",
        "Notice 100.0,200.0 first.",
        "Keep going.",
    ];
    let preds: Vec<serde_json::Value> = answers
        .iter()
        .enumerate()
        .map(|(i, a)| serde_json::json!({"id": format!("s1_f1_{i}"), "answer": a}))
        .collect();
    std::fs::write(&pred, serde_json::to_string(&preds).unwrap()).unwrap();
    let cache = dir.path().join("cache");
    let run = |url: &str| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_drivelm"))
            .args(["eval", "--json", "--judge", "openai", "--judge-url", url])
            .args([
                "--judge-model",
                "m",
                "--judge-key-env",
                "DRIVELM_TEST_NO_SUCH_KEY",
            ])
            .args(["--judge-retries", "0", "--judge-timeout", "5"])
            .arg("--judge-cache")
            .arg(&cache)
            .arg("--pred")
            .arg(&pred)
            .arg("--gt")
            .arg(&gt)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    let live = {
        let srv = TestServer::start(|_, s| {
            let user = s.body["messages"][1]["content"].as_str().unwrap_or("");
            let score = if user.ends_with("Keep going.") {
                "90"
            } else {
                "70"
            };
            (200, ok(score), Duration::ZERO)
        });
        let r = run(&srv.url);
        assert_eq!(srv.requests().len(), 2);
        r
    };
    let c = &live["challenge"];
    assert_eq!(c["chatgpt"], 90.0);
    assert_eq!(c["match_chatgpt"], 70.0);
    assert_eq!(c["accuracy"], 1.0);
    let f1 = c["match_f1"].as_f64().unwrap();
    assert!(f1 > 99.0, "{f1}");
    assert_eq!(c["match"].as_f64().unwrap(), (f1 + 70.0) / 2.0);
    let final_score = c["final_score"].as_f64().unwrap();
    let lang = c["language_score"].as_f64().unwrap();
    let want = 0.4 * 0.9 + 0.2 * lang + 0.2 * ((f1 + 70.0) / 2.0 / 100.0) + 0.2 * 1.0;
    assert!(
        (final_score - want).abs() < 1e-12,
        "{final_score} vs {want}"
    );
    // Rerun against a server that only fails: the cache answers, the report is identical.
    let srv = TestServer::start(|_, _| (503, "down".into(), Duration::ZERO));
    let again = run(&srv.url);
    assert_eq!(srv.requests().len(), 0);
    assert_eq!(again["challenge"], live["challenge"]);
}
