//! `drivelm serve` under load on loopback, with the `prior` backend: the acceptance item
//! "answers at least 2,000 requests per second". The server runs in-process on
//! `127.0.0.1:0`; N client threads each keep one connection alive (one ureq agent per
//! thread) and send the agent's own requests: the prompts `drivelm agent` builds for the
//! generated val split (every stage P1..B, bare and after a `Context: ...` prefix, open and
//! multiple choice), in the exact bytes of the `openai` backend, a fraction of them with the
//! frame's camera image as a base64 PNG `data:` URL. Every reply must be HTTP 200 and give
//! the answer the prior gives in-process for the same prompt; any other reply fails the
//! bench (exit status 1), as does a rate below the target.
//!
//! Prints the requests, seconds, requests/second, p50 / p99 latency and, beside them, the
//! rate of the same queries answered by calling the backend directly (1 thread, and the
//! clients' number of threads), so the HTTP overhead shows as a ratio.
//!
//! `cargo bench -p drivelm --bench serve_speed`; env `CLIENTS` (client threads, default 8),
//! `REQUESTS` (timed requests per client, default 1250), `WORKERS` (server workers, default
//! the server's), `IMAGE_EVERY` (one request in this many carries an image, default 4; 0
//! for none), `MIN_RPS` (the target, default 2000; 0 to only report).
//!
//! The data (train and val splits) is generated afresh into `target/bench-agent`, like the
//! `agent_speed` bench's.

mod agent_data;

use agent_data::{data_dir, SEED};
use drivelm::agent::backend::openai::{OpenAiBackend, OpenAiConfig};
use drivelm::agent::backend::prior::{fit, Prior};
use drivelm::agent::backend::{Backend, BackendError, Image, Query, Reply};
use drivelm::agent::frame::AgentFrame;
use drivelm::agent::prompt::{self, ContextMode, Prompt, CONTEXT_PREFIX};
use drivelm::agent::run::{ImageResolver, RunOptions, Runner};
use drivelm::agent::select::{self, Selection};
use drivelm::serve::{self, ServeConfig};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use serde::Deserialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Barrier, Mutex};
use std::time::{Duration, Instant};

/// Frames per chunk, as `drivelm agent` answers them.
const CHUNK: usize = drivelm::commands::agent::DEFAULT_CHUNK;
/// The acceptance item's rate, requests per second: "`drivelm serve` answers at least 2,000
/// requests per second on loopback with the `prior` backend".
const TARGET_RPS: f64 = 2000.0;
/// Default client threads: the requests the `openai` backend keeps in flight by default
/// (`openai::DEFAULT_CONCURRENCY`), each on a keep-alive connection of its own.
const DEFAULT_CLIENTS: usize = drivelm::agent::backend::openai::DEFAULT_CONCURRENCY;
/// Default timed requests per client: 10,000 in all with 8 clients, about 5 s at the
/// target rate, long enough for the rate to settle.
const DEFAULT_REQUESTS: usize = 1250;
/// Untimed requests per client first, so that the timed ones find the connections open and
/// the server's threads, the prior's template cache and the allocator warm (a few
/// milliseconds of load in all).
const WARMUP: usize = 100;
/// Default share of requests with an image, one in 4: image decoding weighs in the server's
/// work without making every request a vision request (the prior's runs send none).
const DEFAULT_IMAGE_EVERY: usize = 4;
/// The model name served and asked.
const MODEL: &str = drivelm::serve::config::DEFAULT_MODEL_NAME;
/// The base URL the request bodies are encoded for; never contacted (the `openai` backend
/// only lends its request encoding).
const ENCODER_URL: &str = "http://127.0.0.1:1/v1";
/// A client's whole-request timeout: far beyond a healthy reply (milliseconds), so a stuck
/// server fails the bench instead of hanging it.
const CLIENT_TIMEOUT: Duration = Duration::from_secs(10);
/// Mismatches printed in full when the bench fails.
const SHOWN: usize = 5;

/// The number in the environment variable `name`, else `default`.
fn env_or(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// One query as the agent asked it.
struct Asked {
    id: String,
    stage: &'static str,
    prompt: String,
    images: Vec<Image>,
}

/// The prior, recording every query the runner sends it (with the frame's images).
struct Recorder<'a> {
    prior: &'a Prior,
    seen: Mutex<Vec<Asked>>,
}

impl Backend for Recorder<'_> {
    fn name(&self) -> String {
        "recorder".into()
    }

    fn needs_images(&self) -> bool {
        true
    }

    fn answer(&self, queries: &[Query<'_>]) -> Vec<Result<Reply, BackendError>> {
        let mut seen = self.seen.lock().expect("recorder lock");
        seen.extend(queries.iter().map(|q| Asked {
            id: q.id.to_string(),
            stage: "?",
            prompt: q.prompt.render(),
            images: q.images.to_vec(),
        }));
        drop(seen);
        self.prior.answer(queries)
    }
}

/// Every query `drivelm agent` sends for `frames` in `mode`.
fn agent_queries(
    prior: &Prior,
    frames: &[AgentFrame],
    mode: ContextMode,
    dir: &Path,
) -> Vec<Asked> {
    let recorder = Recorder {
        prior,
        seen: Mutex::new(Vec::new()),
    };
    let runner = Runner::new(
        &recorder,
        None,
        RunOptions::new(
            mode,
            ImageResolver {
                root: dir.to_path_buf(),
                prefixes: Vec::new(),
            },
        ),
    );
    let refs: Vec<&AgentFrame> = frames.iter().collect();
    for chunk in refs.chunks(CHUNK) {
        std::hint::black_box(runner.run_chunk(chunk));
    }
    let stage_of: HashMap<String, &'static str> = frames
        .iter()
        .flat_map(|f| {
            f.qas
                .iter()
                .map(|q| (f.qa_id(q.index), stage_name(q.stage)))
        })
        .collect();
    let mut asked = recorder.seen.into_inner().expect("recorder lock");
    for a in &mut asked {
        a.stage = stage_of.get(&a.id).copied().unwrap_or("?");
    }
    asked
}

/// One request of the load: its body and the answer the prior gives in-process.
struct Request {
    body: String,
    prompt: String,
    expected: String,
}

/// The part of a `chat.completion` the bench reads.
#[derive(Deserialize)]
struct Completion {
    choices: Vec<CompletionChoice>,
}

/// One choice of a `chat.completion`.
#[derive(Deserialize)]
struct CompletionChoice {
    message: CompletionMessage,
}

/// The message of a choice.
#[derive(Deserialize)]
struct CompletionMessage {
    content: String,
}

/// What one client saw.
#[derive(Default)]
struct ClientResult {
    latencies: Vec<Duration>,
    /// Requests that got another status, failed in transport, or gave another answer:
    /// (request index, what happened).
    failures: Vec<(usize, String)>,
}

/// A client's HTTP agent: one per thread, so each thread keeps its own connection alive.
fn client_agent() -> ureq::Agent {
    ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(CLIENT_TIMEOUT))
        .build()
        .into()
}

/// Sends `r` and checks its reply; the error says what was wrong.
fn exchange(agent: &ureq::Agent, url: &str, r: &Request) -> Result<(), String> {
    let mut reply = agent
        .post(url)
        .header("Content-Type", "application/json")
        .send(r.body.as_str())
        .map_err(|e| format!("transport: {e}"))?;
    let status = reply.status().as_u16();
    let body = reply
        .body_mut()
        .read_to_vec()
        .map_err(|e| format!("reading the reply: {e}"))?;
    if status != 200 {
        return Err(format!("HTTP {status}: {}", String::from_utf8_lossy(&body)));
    }
    let c: Completion =
        serde_json::from_slice(&body).map_err(|e| format!("not a chat.completion: {e}"))?;
    let got = c.choices.first().map(|c| c.message.content.as_str());
    if got != Some(r.expected.as_str()) {
        return Err(format!(
            "answer {got:?}, in-process {:?}, prompt {:?}",
            r.expected, r.prompt
        ));
    }
    Ok(())
}

/// The index into the request pool of client `c`'s `i`-th request.
fn pick(c: usize, i: usize, clients: usize, pool: usize) -> usize {
    (c + i * clients) % pool
}

/// The `p` quantile (nearest rank) of sorted latencies.
fn percentile(sorted: &[Duration], p: f64) -> Duration {
    if sorted.is_empty() {
        return Duration::ZERO;
    }
    let at = ((sorted.len() as f64 * p).ceil() as usize).clamp(1, sorted.len()) - 1;
    sorted[at]
}

/// Answers/second of the backend called directly, one query per call as the server calls
/// it, over the requests the clients send, on `threads` threads.
fn in_process_rate(
    prior: &Prior,
    pool: &[Request],
    clients: usize,
    per_client: usize,
    threads: usize,
) -> f64 {
    let ask = |c: usize| {
        let mut mismatches = 0usize;
        for i in 0..per_client {
            let r = &pool[pick(c, i, clients, pool.len())];
            let (context, question) = prompt::parse(&r.prompt);
            let q = Query {
                id: "bench",
                system: None,
                prompt: Prompt {
                    context: &context,
                    question,
                },
                images: &[],
                truth: None,
            };
            let a = prior.answer(&[q]);
            let ok = matches!(a.first(), Some(Ok(reply)) if reply.text == r.expected);
            mismatches += usize::from(!ok);
        }
        mismatches
    };
    let started = Instant::now();
    let mismatches: usize = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                let ask = &ask;
                s.spawn(move || (t..clients).step_by(threads).map(ask).sum::<usize>())
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("in-process thread"))
            .sum()
    });
    let seconds = started.elapsed().as_secs_f64();
    assert_eq!(mismatches, 0, "the prior is not deterministic");
    (clients * per_client) as f64 / seconds
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let clients = env_or("CLIENTS", DEFAULT_CLIENTS).max(1);
    let per_client = env_or("REQUESTS", DEFAULT_REQUESTS).max(1);
    let workers = env_or("WORKERS", drivelm::serve::config::DEFAULT_WORKERS).max(1);
    let image_every = env_or("IMAGE_EVERY", DEFAULT_IMAGE_EVERY);
    let min_rps = std::env::var("MIN_RPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(TARGET_RPS);

    let dir = data_dir(&root);
    let train = drivelm::dataset::read_dataset(&dir.join("train.json")).expect("train");
    let prior = Arc::new(Prior::new(fit(&train, "train.json").expect("fit")).expect("prior"));
    let val = drivelm::dataset::read_dataset(&dir.join("val.json")).expect("val");

    // The agent's queries: every QA bare and in graph mode, and the challenge subset (with
    // its multiple-choice questions) in graph mode, shuffled together.
    let all = select::frames(&val, &Selection::All).expect("frames");
    let challenge = select::frames(&val, &Selection::Challenge { seed: SEED }).expect("frames");
    let mut asked = agent_queries(&prior, &all, ContextMode::None, &dir);
    asked.extend(agent_queries(&prior, &all, ContextMode::Graph, &dir));
    asked.extend(agent_queries(&prior, &challenge, ContextMode::Graph, &dir));
    asked.shuffle(&mut rand_pcg::Pcg64::seed_from_u64(SEED));
    let total = clients * per_client;
    asked.truncate(total.max(clients * WARMUP));

    // Their request bodies, in the bytes the `openai` backend sends.
    let encoder = OpenAiBackend::new(OpenAiConfig::new(ENCODER_URL, MODEL)).expect("encoder");
    let mut with_image = 0usize;
    let mut with_context = 0usize;
    let mut stages: HashMap<&'static str, usize> = HashMap::new();
    let pool: Vec<Request> = asked
        .iter()
        .enumerate()
        .map(|(n, a)| {
            let image = image_every > 0 && n % image_every == 0 && !a.images.is_empty();
            let images = if image { &a.images[..1] } else { &[][..] };
            with_image += usize::from(image);
            with_context += usize::from(a.prompt.starts_with(CONTEXT_PREFIX));
            *stages.entry(a.stage).or_default() += 1;
            let (context, question) = prompt::parse(&a.prompt);
            let q = Query {
                id: &a.id,
                system: None,
                prompt: Prompt {
                    context: &context,
                    question,
                },
                images,
                truth: None,
            };
            let expected = match prior.answer(&[q]).into_iter().next() {
                Some(Ok(r)) => r.text,
                other => panic!("{}: the prior gave no answer: {other:?}", a.id),
            };
            Request {
                body: encoder.request(&q).to_body().expect("request body"),
                prompt: a.prompt.clone(),
                expected,
            }
        })
        .collect();
    let body_bytes: usize = pool.iter().map(|r| r.body.len()).sum();
    let stage_mix: Vec<String> = ["P1", "P2", "P3", "B", "?"]
        .iter()
        .filter_map(|s| stages.get(s).map(|n| format!("{s} {n}")))
        .collect();
    println!(
        "{} distinct requests ({}), {with_context} with context, {with_image} with a PNG \
         image; mean body {} bytes",
        pool.len(),
        stage_mix.join(", "),
        body_bytes / pool.len().max(1)
    );

    let mut config = ServeConfig::new(MODEL);
    config.addr = "127.0.0.1:0".into();
    config.workers = workers;
    let handle = serve::start(prior.clone(), config.clone()).expect("server");
    let url = format!("http://{}/v1/chat/completions", handle.addr());
    println!(
        "server on {} ({} workers, queue {}); {clients} clients x {per_client} requests, \
         one keep-alive connection each, {} cores",
        handle.addr(),
        config.workers,
        config.queue,
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );

    let barrier = Barrier::new(clients + 1);
    let (results, seconds) = std::thread::scope(|s| {
        let threads: Vec<_> = (0..clients)
            .map(|c| {
                let (barrier, pool, url) = (&barrier, &pool, &url);
                s.spawn(move || {
                    let agent = client_agent();
                    let mut out = ClientResult::default();
                    for i in 0..WARMUP {
                        let n = pick(c, i, clients, pool.len());
                        if let Err(e) = exchange(&agent, url, &pool[n]) {
                            out.failures.push((n, format!("warm-up: {e}")));
                        }
                    }
                    barrier.wait();
                    out.latencies.reserve(per_client);
                    for i in 0..per_client {
                        let n = pick(c, i, clients, pool.len());
                        let t = Instant::now();
                        let r = exchange(&agent, url, &pool[n]);
                        out.latencies.push(t.elapsed());
                        if let Err(e) = r {
                            out.failures.push((n, e));
                        }
                    }
                    out
                })
            })
            .collect();
        barrier.wait();
        let started = Instant::now();
        let results: Vec<ClientResult> = threads
            .into_iter()
            .map(|t| t.join().expect("client thread"))
            .collect();
        (results, started.elapsed().as_secs_f64())
    });
    handle.shutdown().expect("shutdown");

    let mut latencies: Vec<Duration> = results.iter().flat_map(|r| r.latencies.clone()).collect();
    latencies.sort();
    let failures: Vec<&(usize, String)> = results.iter().flat_map(|r| &r.failures).collect();
    let rps = total as f64 / seconds;
    let one = in_process_rate(&prior, &pool, clients, per_client, 1);
    let many = in_process_rate(&prior, &pool, clients, per_client, clients);
    let us = |d: Duration| d.as_secs_f64() * 1e6;
    println!(
        "HTTP        {total} requests in {seconds:.3} s: {rps:.0} requests/s, latency p50 \
         {:.0} us, p99 {:.0} us",
        us(percentile(&latencies, 0.50)),
        us(percentile(&latencies, 0.99)),
    );
    println!(
        "in-process  {one:.0} answers/s on 1 thread, {many:.0} on {clients} threads; HTTP \
         / in-process ({clients} threads) = {:.3}",
        rps / many
    );

    let mut failed = false;
    if !failures.is_empty() {
        failed = true;
        eprintln!(
            "FAILED: {} of {} replies were not HTTP 200 with the in-process answer:",
            failures.len(),
            total + clients * WARMUP
        );
        for (n, e) in failures.iter().take(SHOWN) {
            eprintln!("  request {n}: {e}");
        }
    }
    if rps < min_rps {
        failed = true;
        eprintln!("FAILED: {rps:.0} requests/s is below the target of {min_rps:.0}");
    }
    if failed {
        std::process::exit(1);
    }
    println!("every reply HTTP 200 with the in-process answer; target {min_rps:.0} requests/s met");
}

/// The stage's short name, as the challenge tables write it.
fn stage_name(s: drivelm::dataset::Stage) -> &'static str {
    use drivelm::dataset::Stage;
    match s {
        Stage::Perception => "P1",
        Stage::Prediction => "P2",
        Stage::Planning => "P3",
        Stage::Behavior => "B",
    }
}
