//! The agent on generated data: the graph reproduces every generated link, the oracle
//! scores 100 % and drives exactly like the ground-truth behaviour (the B* row of
//! `eval-motion`), and the CLI runs the prior end to end and resumes.

use drivelm::agent::frame::AgentFrame;
use drivelm::agent::graph::{EdgeKind, QaGraph};
use drivelm::agent::select::{self, Selection};
use drivelm::dataset::{read_dataset, Stage};
use drivelm::gvqa_gen::generate::generate;
use drivelm::gvqa_gen::splits::Split;
use drivelm::motion::data::read_split;
use drivelm::motion::evaluate::{container_plans, score};
use drivelm::motion::sample::BehaviorContext;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, OnceLock};

struct Fixture {
    _dir: tempfile::TempDir,
    out: PathBuf,
}

/// One val and one train scene, generated once for every test of this file.
fn data() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().to_path_buf();
        generate(Split::Val, 1, 21, &out, |_| {}).unwrap();
        generate(Split::Train, 1, 21, &out, |_| {}).unwrap();
        Fixture { _dir: dir, out }
    })
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn drivelm(args: &[&str], dir: &Path) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_drivelm"))
        .args(args)
        .current_dir(repo())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "drivelm {args:?} in {}: {}",
        dir.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn frames(sel: &Selection) -> Vec<AgentFrame> {
    let d = read_dataset(&data().out.join("val.json")).unwrap();
    select::frames(&d, sel).unwrap()
}

#[test]
fn the_graph_reproduces_every_generated_link_and_orders_parents_first() {
    let frames = frames(&Selection::All);
    let mut links = 0;
    for f in &frames {
        let g = QaGraph::build(f);
        assert!(g.issues.is_empty(), "{:?}", g.issues);
        assert!(g.is_acyclic());
        for c in 0..f.qas.len() {
            let down: BTreeSet<(u8, u8)> = g
                .edges
                .iter()
                .filter(|e| e.child == c && e.kind == EdgeKind::Link)
                .map(|e| f.qas[e.parent].node.unwrap())
                .collect();
            let up: BTreeSet<(u8, u8)> = g
                .edges
                .iter()
                .filter(|e| e.parent == c && e.kind == EdgeKind::Link)
                .map(|e| f.qas[e.child].node.unwrap())
                .collect();
            assert_eq!(
                down,
                f.con_down(c).iter().copied().collect(),
                "{} con_down",
                f.qa_id(c)
            );
            assert_eq!(
                up,
                f.con_up(c).iter().copied().collect(),
                "{} con_up",
                f.qa_id(c)
            );
            links += down.len();
        }
        let pos: Vec<usize> = {
            let mut p = vec![0; f.qas.len()];
            for (i, &q) in g.order.iter().enumerate() {
                p[q] = i;
            }
            p
        };
        for e in &g.edges {
            assert!(pos[e.parent] < pos[e.child], "{}: {e:?}", f.id());
        }
        let stages: Vec<Stage> = g.order.iter().map(|&q| f.qas[q].stage).collect();
        assert!(stages.windows(2).all(|w| w[0] <= w[1]), "stage order");
    }
    assert!(links > 10 * frames.len(), "{links} links");
}

/// The agent's lean request (no metric boxes) is the evaluation's request, bit for bit,
/// with and without a behaviour.
#[test]
fn the_agents_motion_requests_are_the_evaluations() {
    use drivelm::motion::data::{request_of, sample_of};
    let frames = frames(&Selection::All);
    let mut planned = 0;
    for f in &frames {
        let Some(m) = &f.motion else { continue };
        let sample = sample_of(f.id(), m).unwrap();
        for b in [None, Some(m.ego.behavior)] {
            assert_eq!(request_of(m, b).unwrap(), sample.request_with(b).unwrap());
        }
        planned += 1;
    }
    assert!(planned > 10, "{planned} frames with a motion record");
}

#[test]
fn the_oracle_scores_everything_and_drives_like_the_true_behaviour() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("oracle");
    let data_dir = data().out.to_str().unwrap();
    drivelm(
        &[
            "agent",
            "--data",
            data_dir,
            "--backend",
            "oracle",
            "--questions",
            "challenge",
            "--quiet",
            "--out",
            run.to_str().unwrap(),
        ],
        dir.path(),
    );
    let scores: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("scores.json")).unwrap()).unwrap();
    let c = &scores["challenge"]["challenge"];
    assert_eq!(c["accuracy"], 1.0, "{c}");
    // F1 with the reference's 1e-8 epsilons: just below 100 for perfect matches.
    assert!(c["match_f1"].as_f64().unwrap() > 99.9999, "{c}");
    let b = &scores["summary"]["behavior"]["accuracy"];
    assert_eq!(
        (
            b["overall"].as_f64(),
            b["speed"].as_f64(),
            b["steer"].as_f64()
        ),
        (Some(1.0), Some(1.0), Some(1.0))
    );
    let paper = &scores["challenge"]["paper"]["behavior"]["report"];
    assert_eq!(paper["overall"], 1.0);
    // The motion figures are those of the container with the ground-truth behaviour.
    let samples = read_split(&data().out, "val").unwrap();
    let bytes = std::fs::read(repo().join("models/motion-q4_0.dlmc")).unwrap();
    let (_, guarded, flags) =
        container_plans(&bytes, &samples, BehaviorContext::GroundTruth, false).unwrap();
    let (planning, consistency, interventions) = score(
        &samples,
        &guarded,
        Some(&flags),
        drivelm_core::metrics::Averaging::Uniad,
    );
    let m = &scores["summary"]["motion"];
    assert_eq!(m["planning"], serde_json::to_value(planning).unwrap());
    assert_eq!(m["behavior_consistency"], consistency);
    assert_eq!(m["guard_interventions"], interventions.unwrap());
    assert_eq!(m["without_behavior"], 0);
    // output.json holds every question of questions.json, in the official format.
    let out: Vec<serde_json::Value> =
        serde_json::from_slice(&std::fs::read(run.join("output.json")).unwrap()).unwrap();
    let n: usize = frames(&Selection::Challenge { seed: 0 })
        .iter()
        .map(|f| f.qas.len())
        .sum();
    assert_eq!(out.len(), n);
    assert!(out.iter().all(|p| p["answer"] == p["gt_answer"]));
}

#[test]
fn the_prior_runs_from_the_command_line_and_a_rerun_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let prior = dir.path().join("prior.json");
    let data_dir = data().out.to_str().unwrap();
    let fitted = drivelm(
        &[
            "fit-prior",
            "--data",
            data_dir,
            "--out",
            prior.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(fitted.contains("question templates"), "{fitted}");
    let run = dir.path().join("run");
    let args = [
        "agent",
        "--data",
        data_dir,
        "--backend",
        "prior",
        "--prior",
        prior.to_str().unwrap(),
        "--context",
        "graph",
        "--limit",
        "20",
        "--quiet",
        "--out",
        run.to_str().unwrap(),
    ];
    let text = drivelm(&args, dir.path());
    assert!(text.contains("behaviour accuracy over 20 frames"), "{text}");
    assert!(text.contains("answered 20 frames"), "{text}");
    // Nothing left to answer the second time; the scores are the same.
    let before = std::fs::read(run.join("scores.json")).unwrap();
    let again = drivelm(&args, dir.path());
    assert!(!again.contains("frames in"), "{again}");
    assert_eq!(std::fs::read(run.join("scores.json")).unwrap(), before);
    // Other settings in the same folder are refused.
    let out = Command::new(env!("CARGO_BIN_EXE_drivelm"))
        .args([
            "agent",
            "--data",
            data_dir,
            "--backend",
            "oracle",
            "--limit",
            "20",
            "--quiet",
            "--out",
        ])
        .arg(&run)
        .current_dir(repo())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("other settings") && err.contains("backend"),
        "{err}"
    );
}

/// Answers every request with HTTP 200 and a body that is not JSON, until stopped.
fn garbage_server() -> (Arc<tiny_http::Server>, u16, std::thread::JoinHandle<()>) {
    let server = Arc::new(tiny_http::Server::http("127.0.0.1:0").unwrap());
    let port = server.server_addr().to_ip().unwrap().port();
    let s = server.clone();
    let thread = std::thread::spawn(move || {
        for req in s.incoming_requests() {
            let _ = req.respond(tiny_http::Response::from_string("<html>oops</html>"));
        }
    });
    (server, port, thread)
}

/// Starts `drivelm serve` with `args` on `port` and waits until it answers; the port may
/// take a moment to be free again after the previous server.
fn start_serve(args: &[&str], port: u16) -> std::process::Child {
    let url = format!("http://127.0.0.1:{port}/v1/models");
    let agent: ureq::Agent = ureq::Agent::config_builder()
        .timeout_global(Some(std::time::Duration::from_secs(2)))
        .build()
        .into();
    for _ in 0..100 {
        let mut child = Command::new(env!("CARGO_BIN_EXE_drivelm"))
            .args(args)
            .arg("--addr")
            .arg(format!("127.0.0.1:{port}"))
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        for _ in 0..100 {
            if let Ok(Some(_)) = child.try_wait() {
                break; // could not bind yet: start it again
            }
            if agent.get(&url).call().is_ok() {
                return child;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let _ = child.kill();
        let _ = child.wait();
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    panic!("drivelm serve did not come up on port {port}");
}

#[test]
fn the_openai_backend_through_drivelm_serve_gives_the_priors_answers_and_resumes_after_garbage() {
    let dir = tempfile::tempdir().unwrap();
    let prior = dir.path().join("prior.json");
    let data_dir = data().out.to_str().unwrap();
    drivelm(
        &[
            "fit-prior",
            "--data",
            data_dir,
            "--out",
            prior.to_str().unwrap(),
        ],
        dir.path(),
    );
    let common = [
        "agent",
        "--data",
        data_dir,
        "--context",
        "graph",
        "--limit",
        "6",
        "--quiet",
    ];
    let direct = dir.path().join("direct");
    let mut args: Vec<&str> = common.to_vec();
    args.extend([
        "--backend",
        "prior",
        "--prior",
        prior.to_str().unwrap(),
        "--out",
        direct.to_str().unwrap(),
    ]);
    drivelm(&args, dir.path());

    // A server that answers garbage: every QA is an error item, nothing is invented.
    let (server, port, thread) = garbage_server();
    let url = format!("http://127.0.0.1:{port}/v1");
    let remote = dir.path().join("remote");
    let mut args: Vec<&str> = common.to_vec();
    args.extend([
        "--backend",
        "openai",
        "--openai-url",
        &url,
        "--openai-retries",
        "0",
        "--out",
        remote.to_str().unwrap(),
    ]);
    drivelm(&args, dir.path());
    let records = drivelm::agent::rundir::read_records(&remote.join("frames.jsonl")).unwrap();
    assert_eq!(records.len(), 6);
    for r in records.values() {
        assert!(!r.complete);
        let e = r.qas[0].error.as_ref().unwrap();
        assert!(e.transient && e.message.contains("not JSON"), "{e:?}");
    }
    server.unblock();
    thread.join().unwrap();
    drop(server);

    // `drivelm serve --backend prior` on the same address: the resumed run completes with
    // exactly the prior's own answers.
    let mut child = start_serve(
        &[
            "serve",
            "--backend",
            "prior",
            "--prior",
            prior.to_str().unwrap(),
        ],
        port,
    );
    let text = drivelm(&args, dir.path());
    let _ = child.kill();
    let _ = child.wait();
    assert!(text.contains("answered 6 frames"), "{text}");
    let answers = |run: &Path| -> Vec<(String, String)> {
        let v: Vec<serde_json::Value> =
            serde_json::from_slice(&std::fs::read(run.join("output.json")).unwrap()).unwrap();
        v.iter()
            .map(|p| {
                (
                    p["id"].as_str().unwrap().into(),
                    p["answer"].as_str().unwrap().into(),
                )
            })
            .collect()
    };
    let (a, b) = (answers(&direct), answers(&remote));
    assert!(a.len() > 100);
    assert_eq!(a, b);
}

/// A blind test backend that answers each query with what its function says.
struct Answering<F>(F);

impl<F> drivelm::agent::backend::Backend for Answering<F>
where
    F: Fn(&drivelm::agent::backend::Query<'_>) -> String + Send + Sync,
{
    fn name(&self) -> String {
        "answering".into()
    }

    fn needs_images(&self) -> bool {
        false
    }

    fn answer(
        &self,
        queries: &[drivelm::agent::backend::Query<'_>],
    ) -> Vec<Result<drivelm::agent::backend::Reply, drivelm::agent::backend::BackendError>> {
        queries
            .iter()
            .map(|q| {
                Ok(drivelm::agent::backend::Reply {
                    text: (self.0)(q),
                    prompt_tokens: 0,
                    completion_tokens: 0,
                    seconds: 0.0,
                    cached: false,
                })
            })
            .collect()
    }
}

/// A digest of the QA's id and prompt (so a child's prompt holds its parents' answers,
/// and any mix-up of frames or order shows in the answers), except that about a third of
/// the behaviour QAs get their true sentence (so some are read).
fn digest(q: &drivelm::agent::backend::Query<'_>) -> String {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    (q.id, q.prompt.render()).hash(&mut h);
    let truth = q.truth.unwrap_or_default();
    if h.finish().is_multiple_of(3) && truth.contains("The ego vehicle") {
        truth.to_string()
    } else {
        format!("{:x}", h.finish())
    }
}

#[test]
fn both_pipelines_give_the_same_records() {
    use drivelm::agent::motion::MotionStage;
    use drivelm::agent::prompt::ContextMode;
    use drivelm::agent::run::{ImageResolver, Pipeline, RunOptions, Runner};
    let frames = frames(&Selection::All);
    let refs: Vec<&AgentFrame> = frames.iter().collect();
    let container = std::fs::read(repo().join("models/motion-q4_0.dlmc")).unwrap();
    let mut pack = Vec::new();
    let stage = MotionStage::new(&container, &mut pack).unwrap();
    // Times differ from run to run; everything else must not.
    let untimed = |mut records: Vec<drivelm::agent::record::FrameRecord>| {
        for r in &mut records {
            r.seconds = Default::default();
            r.qas.iter_mut().for_each(|q| q.seconds = 0.0);
        }
        records
    };
    for mode in ContextMode::ALL {
        let run = |pipeline| {
            let mut options = RunOptions::new(
                mode,
                ImageResolver {
                    root: data().out.clone(),
                    prefixes: Vec::new(),
                },
            );
            options.pipeline = pipeline;
            let (records, timing) =
                Runner::new(&Answering(digest), Some(&stage), options).run_chunk(&refs);
            assert!(timing.total > 0.0 && timing.wall > 0.0);
            untimed(records)
        };
        let phases = run(Pipeline::Chunk);
        assert_eq!(phases.len(), frames.len());
        assert!(phases.iter().all(|r| r.motion.is_some()), "{mode:?}");
        let read = phases
            .iter()
            .filter(|r| r.behavior.as_ref().is_some_and(|b| b.predicted.is_some()))
            .count();
        assert!(
            read > 0 && read < frames.len(),
            "{mode:?}: {read} behaviours read"
        );
        assert!(phases == run(Pipeline::Frames), "{mode:?}");
    }
}

#[test]
fn the_ego_state_comes_first_in_every_prompt_when_asked_for() {
    use drivelm::agent::prompt::ContextMode;
    use drivelm::agent::run::{ImageResolver, RunOptions, Runner};
    let frames = frames(&Selection::All);
    let f = &frames[3];
    let ego = &f.motion.as_ref().unwrap().ego;
    let pair = format!(
        "Context: Q: What are the speed and acceleration of the ego vehicle? A: The ego vehicle \
         drives at {:.1} m/s with an acceleration of {:.1} m/s^2.\n",
        ego.speed, ego.acceleration
    );
    for (ego_state, mode) in [
        (true, ContextMode::None),
        (true, ContextMode::Graph),
        (false, ContextMode::None),
    ] {
        // Every prompt sent, by QA id.
        let sent = std::sync::Mutex::new(Vec::new());
        let backend = Answering(|q: &drivelm::agent::backend::Query<'_>| {
            sent.lock()
                .unwrap()
                .push((q.id.to_string(), q.prompt.render()));
            "ok".to_string()
        });
        let options = RunOptions {
            context: mode,
            system: None,
            images: ImageResolver {
                root: data().out.clone(),
                prefixes: Vec::new(),
            },
            ego_state,
            behavior_context: None,
            pipeline: drivelm::agent::run::Pipeline::Auto,
        };
        let (records, _) = Runner::new(&backend, None, options).run_chunk(&[f]);
        assert!(records[0].complete && records[0].issues.is_empty());
        let seen = sent.into_inner().unwrap();
        assert_eq!(seen.len(), f.qas.len());
        for (id, prompt) in &seen {
            let qa = f.qas.iter().find(|q| &*q.id == id).unwrap();
            if !ego_state {
                assert_eq!(prompt, &*qa.question);
            } else if mode == ContextMode::None {
                assert_eq!(*prompt, format!("{pair}Question: {}", qa.question));
            } else {
                assert!(prompt.starts_with(&pair), "{prompt}");
                assert!(prompt.ends_with(&format!("Question: {}", qa.question)));
            }
        }
        // Training reads the same bytes (with ground truth as the parents' answers).
        let teacher = drivelm::agent::export::teacher_prompts(f, mode, ego_state);
        if mode == ContextMode::None {
            let by_id: std::collections::HashMap<&str, &str> =
                seen.iter().map(|(i, p)| (i.as_str(), p.as_str())).collect();
            assert!(teacher.issues.is_empty());
            for (qa, prompt) in teacher.prompts {
                assert_eq!(by_id[&*f.qas[qa].id], prompt);
            }
        }
    }
}

#[test]
fn export_pairs_puts_the_ego_state_first_when_asked_for() {
    let dir = tempfile::tempdir().unwrap();
    let data_dir = data().out.display().to_string();
    let lines = |ego: bool| {
        let out = dir.path().join(format!("pairs-{ego}.jsonl"));
        let mut args = vec![
            "export-pairs",
            "--data",
            &data_dir,
            "--split",
            "val",
            "--context",
            "none",
            "--out",
        ];
        let out_arg = out.display().to_string();
        args.push(&out_arg);
        if ego {
            args.push("--ego-state");
        }
        drivelm(&args, dir.path());
        let text = std::fs::read_to_string(&out).unwrap();
        text.lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
            .map(|v| v["prompt"].as_str().unwrap().to_string())
            .collect::<Vec<_>>()
    };
    let (plain, with_ego) = (lines(false), lines(true));
    assert!(!plain.is_empty());
    assert_eq!(plain.len(), with_ego.len());
    let ego_question = "Context: Q: What are the speed and acceleration of the ego vehicle?";
    for (p, e) in plain.iter().zip(&with_ego) {
        assert!(!p.starts_with("Context: "), "{p}");
        assert!(e.starts_with(ego_question), "{e}");
        assert!(e.ends_with(&format!("Question: {p}")), "{e}");
    }
}
