//! The exact prompt bytes of every context mode (golden), the answering order, resuming a
//! run whose backend failed, and frames with bad input. A hand-made frame keeps the golden
//! strings short; the generated-data checks are in `agent_run.rs`.

use drivelm::agent::backend::{answer_in_parallel, Backend, BackendError, Query, Reply};
use drivelm::agent::frame::AgentFrame;
use drivelm::agent::job::Job;
use drivelm::agent::prompt::ContextMode;
use drivelm::agent::run::{ImageResolver, RunOptions, Runner};
use drivelm::agent::select::{self, Selection};
use drivelm::dataset::DriveLmData;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

const FRAME: &str = r#"{"scene": {"key_frames": {"frame": {
  "key_object_infos": {"<c1,CAM_FRONT,10.0,20.0>": {"Category": "Vehicle", "Status": "Moving",
      "Visual_description": "Blue car.", "2d_bbox": [8.0, 18.0, 12.0, 22.0]}},
  "QA": {
    "perception": [
      {"Q": "What is the moving status of object <c1,CAM_FRONT,10.0,20.0>?", "A": "Going ahead.",
       "C": null, "con_up": [[4, 6]], "con_down": -1, "cluster": 4, "layer": 4,
       "object_tags": ["<c1,CAM_FRONT,10.0,20.0>"]},
      {"Q": "Is the ego vehicle at a junction?", "A": "No.", "C": null, "con_up": [[6, 0]],
       "con_down": -1, "cluster": 3, "layer": 0, "object_tags": []}],
    "prediction": [
      {"Q": "Would <c1,CAM_FRONT,10.0,20.0> be in the moving\ndirection of the ego vehicle?",
       "A": "Yes.", "C": null, "con_up": -1, "con_down": [[4, 4]], "cluster": 4, "layer": 6,
       "object_tags": ["<c1,CAM_FRONT,10.0,20.0>"]}],
    "planning": [
      {"Q": "Does the ego vehicle need to brake? Why?", "A": "Yes, to keep a safe distance.",
       "C": null, "con_up": [[7, 0]], "con_down": [[3, 0]], "cluster": 6, "layer": 0,
       "object_tags": []}],
    "behavior": [
      {"Q": "Predict the behavior of the ego vehicle.",
       "A": "The ego vehicle is going straight. The ego vehicle is driving slowly.", "C": null,
       "con_up": -1, "con_down": [[6, 0]], "cluster": 7, "layer": 0, "object_tags": []}]
  },
  "image_paths": {"CAM_FRONT": "missing.png"}
}}}}"#;

/// Answers `answer <index>` (the index of the QA id) and records every query it gets with
/// the number of the call that brought it.
#[derive(Default)]
struct Recorder {
    calls: AtomicUsize,
    seen: Mutex<Vec<(usize, String, String)>>,
    /// Fail this many queries first (transiently), then answer.
    fail_first: AtomicUsize,
    images: bool,
}

impl Backend for Recorder {
    fn name(&self) -> String {
        "recorder".into()
    }
    fn needs_images(&self) -> bool {
        self.images
    }
    fn answer(&self, queries: &[Query<'_>]) -> Vec<Result<Reply, BackendError>> {
        let call = self.calls.fetch_add(1, Ordering::SeqCst);
        answer_in_parallel(queries, |q| {
            self.seen
                .lock()
                .unwrap()
                .push((call, q.id.to_string(), q.prompt.render()));
            let failing = self
                .fail_first
                .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |n| n.checked_sub(1))
                .is_ok();
            if failing {
                return Err(BackendError::Transient("injected outage".into()));
            }
            Ok(format!("answer {}", q.id.rsplit('_').next().unwrap()))
        })
    }
}

fn frames() -> Vec<AgentFrame> {
    let data: DriveLmData = serde_json::from_str(FRAME).unwrap();
    select::frames(&data, &Selection::All).unwrap()
}

fn options(mode: ContextMode) -> RunOptions {
    RunOptions::new(
        mode,
        ImageResolver {
            root: std::env::temp_dir(),
            prefixes: Vec::new(),
        },
    )
}

/// The prompt of each QA (by index) under `mode`.
fn prompts(mode: ContextMode) -> Vec<String> {
    prompts_with(options(mode))
}

/// The prompt of each QA (by index) under `options`.
fn prompts_with(options: RunOptions) -> Vec<String> {
    let f = frames();
    let backend = Recorder::default();
    let runner = Runner::new(&backend, None, options);
    let (records, _) = runner.run_chunk(&[&f[0]]);
    assert!(records[0].complete);
    let mut seen = backend.seen.into_inner().unwrap();
    seen.sort_by_key(|(_, id, _)| id.rsplit('_').next().unwrap().parse::<usize>().unwrap());
    seen.into_iter().map(|(_, _, p)| p).collect()
}

const Q0: &str = "What is the moving status of object <c1,CAM_FRONT,10.0,20.0>?";
const Q1: &str = "Is the ego vehicle at a junction?";
const Q2: &str = "Would <c1,CAM_FRONT,10.0,20.0> be in the moving\ndirection of the ego vehicle?";
const Q2_FLAT: &str =
    "Would <c1,CAM_FRONT,10.0,20.0> be in the moving direction of the ego vehicle?";
const Q3: &str = "Does the ego vehicle need to brake? Why?";
const Q4: &str = "Predict the behavior of the ego vehicle.";

#[test]
fn golden_prompts_none() {
    assert_eq!(prompts(ContextMode::None), vec![Q0, Q1, Q2, Q3, Q4]);
}

#[test]
fn golden_prompts_chain() {
    assert_eq!(
        prompts(ContextMode::Chain),
        vec![
            Q0.to_string(),
            Q1.to_string(),
            format!("Context: Q: {Q0} A: answer 0\nQ: {Q1} A: answer 1\nQuestion: {Q2}"),
            format!("Context: Q: {Q2_FLAT} A: answer 2\nQuestion: {Q3}"),
            format!("Context: Q: {Q3} A: answer 3\nQuestion: {Q4}"),
        ]
    );
}

#[test]
fn golden_prompts_graph() {
    assert_eq!(
        prompts(ContextMode::Graph),
        vec![
            Q0.to_string(),
            Q1.to_string(),
            format!("Context: Q: {Q0} A: answer 0\nQuestion: {Q2}"),
            format!("Context: Q: {Q1} A: answer 1\nQuestion: {Q3}"),
            format!(
                "Context: Q: {Q0} A: answer 0\nQ: {Q1} A: answer 1\nQ: {Q2_FLAT} A: answer 2\n\
                 Q: {Q3} A: answer 3\nQuestion: {Q4}"
            ),
        ]
    );
}

#[test]
fn golden_prompts_gt() {
    assert_eq!(
        prompts(ContextMode::Gt),
        vec![
            Q0.to_string(),
            Q1.to_string(),
            format!("Context: Q: {Q0} A: Going ahead.\nQuestion: {Q2}"),
            format!("Context: Q: {Q1} A: No.\nQuestion: {Q3}"),
            format!(
                "Context: Q: {Q0} A: Going ahead.\nQ: {Q1} A: No.\nQ: {Q2_FLAT} A: Yes.\n\
                 Q: {Q3} A: Yes, to keep a safe distance.\nQuestion: {Q4}"
            ),
        ]
    );
}

#[test]
fn golden_prompts_with_the_behaviour_context_limited_by_stage() {
    use drivelm::agent::prompt::QuestionWise;
    let limited = |limit| {
        prompts_with(RunOptions {
            behavior_context: Some(limit),
            ..options(ContextMode::Gt)
        })
    };
    let b = |lines: &str| format!("Context: {lines}Question: {Q4}");
    // Q0 and Q1 are perception, Q2 prediction, Q3 planning; only B's context changes.
    let p1 = limited(QuestionWise::P1);
    assert_eq!(p1[..4], prompts(ContextMode::Gt)[..4]);
    assert_eq!(
        p1[4],
        b(&format!("Q: {Q0} A: Going ahead.\nQ: {Q1} A: No.\n"))
    );
    assert_eq!(
        limited(QuestionWise::P2)[4],
        b(&format!(
            "Q: {Q0} A: Going ahead.\nQ: {Q1} A: No.\nQ: {Q2_FLAT} A: Yes.\n"
        ))
    );
    assert_eq!(limited(QuestionWise::P3), prompts(ContextMode::Gt));
}

#[test]
fn parents_are_answered_in_earlier_calls() {
    let f = frames();
    for mode in [ContextMode::Chain, ContextMode::Graph] {
        let backend = Recorder::default();
        let runner = Runner::new(&backend, None, options(mode));
        let (records, _) = runner.run_chunk(&[&f[0]]);
        let seen = backend.seen.into_inner().unwrap();
        let call = |i: usize| {
            seen.iter()
                .find(|(_, id, _)| id.ends_with(&format!("_{i}")))
                .unwrap()
                .0
        };
        for q in &records[0].qas {
            let me: usize = q.id.rsplit('_').next().unwrap().parse().unwrap();
            for &p in &q.context {
                assert!(call(p) < call(me), "{mode:?}: {p} not before {me}");
            }
        }
        // Four waves: P1, then P2 and P3 (each waits for one P1 QA in graph mode), then B.
        let waves = seen.iter().map(|s| s.0).max().unwrap() + 1;
        assert_eq!(waves, if mode == ContextMode::Graph { 3 } else { 4 });
    }
}

#[test]
fn a_failed_backend_leaves_error_items_and_a_resumed_run_completes() {
    let dir = tempfile::tempdir().unwrap();
    let f = frames();
    let run = |backend: &Recorder| {
        Job {
            data: "frame.json".into(),
            frames: &f,
            questions: "all".into(),
            backend,
            container: None,
            options: options(ContextMode::Graph),
            out: dir.path().join("run"),
            chunk: 8,
            progress: false,
        }
        .run()
        .unwrap()
    };
    // The first two queries (the two P1 QAs) fail: every later QA waits for them.
    let flaky = Recorder::default();
    flaky.fail_first.store(2, Ordering::SeqCst);
    let first = run(&flaky);
    let r = &first.records[0];
    assert!(!r.complete);
    assert_eq!(r.qas[0].error.as_ref().unwrap().message, "injected outage");
    let e = r.qas[4].error.as_ref().unwrap();
    assert!(e.transient && e.message.contains("has no answer"), "{e:?}");
    let out: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("run/output.json")).unwrap())
            .unwrap();
    assert_eq!(
        out[4]["answer"], "",
        "no answer is written as empty, never invented"
    );
    // The same backend, now healthy: the frame is asked again and completes.
    let healthy = Recorder::default();
    let second = run(&healthy);
    assert_eq!(second.answered_now, 1);
    assert!(second.records[0].complete);
    assert_eq!(second.records[0].qas[4].answer.as_deref(), Some("answer 4"));
    // A third run has nothing left to do; the records file holds one line per frame.
    let third = run(&Recorder::default());
    assert_eq!(third.answered_now, 0);
    let lines = std::fs::read_to_string(dir.path().join("run/frames.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 1);
}

#[test]
fn missing_images_and_malformed_c_tags_are_reported() {
    // A backend that looks at images cannot ask a frame whose image is missing: every QA
    // is an error item, retried on resume.
    let f = frames();
    let seeing = Recorder {
        images: true,
        ..Recorder::default()
    };
    let (records, _) = Runner::new(&seeing, None, options(ContextMode::Graph)).run_chunk(&[&f[0]]);
    let r = &records[0];
    assert!(!r.complete);
    assert!(r.qas.iter().all(|q| q.answer.is_none()));
    assert!(
        r.issues[0].contains("missing.png") && r.issues[0].contains("cannot read"),
        "{:?}",
        r.issues
    );
    // A blind backend answers anyway and notes the missing file.
    let (records, _) =
        Runner::new(&Recorder::default(), None, options(ContextMode::Graph)).run_chunk(&[&f[0]]);
    assert!(records[0].complete);
    assert!(records[0].issues.iter().any(|i| i.contains("not found")));
    // No image paths at all.
    let mut bare = f[0].clone();
    bare.images.clear();
    let (records, _) = Runner::new(&seeing, None, options(ContextMode::None)).run_chunk(&[&bare]);
    assert!(records[0].issues.iter().any(|i| i.contains("has no image")));
    // A malformed c-tag: the QA is still asked, without its object edges, and reported.
    let mut odd = f[0].clone();
    odd.set_question(2, "Would <c1,CAM_FRONT,10.0> be in the moving direction?");
    let (records, _) =
        Runner::new(&Recorder::default(), None, options(ContextMode::Graph)).run_chunk(&[&odd]);
    let r = &records[0];
    assert!(r.qas[2].answer.is_some());
    assert!(
        r.issues
            .iter()
            .any(|i| i.contains("malformed c-tag at byte 6") && i.contains("<c1,CAM_FRONT,10.0>")),
        "{:?}",
        r.issues
    );
    // Only the explicit link remains as its parent.
    assert!(r
        .edges
        .iter()
        .filter(|e| e.child == 2)
        .all(|e| e.kind == drivelm::agent::graph::EdgeKind::Link));
}

#[test]
fn a_frame_without_a_motion_record_is_asked_without_the_ego_state() {
    let f = frames();
    let backend = Recorder::default();
    let options = RunOptions {
        ego_state: true,
        ..options(ContextMode::None)
    };
    let (records, _) = Runner::new(&backend, None, options).run_chunk(&[&f[0]]);
    assert!(
        records[0]
            .issues
            .iter()
            .any(|i| i.contains("no motion record")),
        "{:?}",
        records[0].issues
    );
    let mut seen: Vec<String> = backend
        .seen
        .into_inner()
        .unwrap()
        .into_iter()
        .map(|(_, _, p)| p)
        .collect();
    seen.sort();
    let mut want = vec![Q0, Q1, Q2, Q3, Q4];
    want.sort();
    assert_eq!(seen, want);
}

/// The frame with a second prediction QA, so that two QAs of one wave share their parents
/// in `chain` mode (both see the two P1 QAs).
fn frames_with_two_predictions() -> Vec<AgentFrame> {
    let mut data: serde_json::Value = serde_json::from_str(FRAME).unwrap();
    let qa = &mut data["scene"]["key_frames"]["frame"]["QA"];
    let mut second = qa["prediction"][0].clone();
    second["Q"] = "Is <c1,CAM_FRONT,10.0,20.0> going to stop?".into();
    second["layer"] = 7.into();
    qa["prediction"].as_array_mut().unwrap().push(second);
    let data: DriveLmData = serde_json::from_value(data).unwrap();
    select::frames(&data, &Selection::All).unwrap()
}

#[test]
fn qas_with_the_same_parents_get_the_same_context_and_the_same_refusal() {
    let f = frames_with_two_predictions();
    // Positions 2 and 3 are the prediction QAs; both have the two P1 QAs as chain context.
    let backend = Recorder::default();
    let (records, _) = Runner::new(&backend, None, options(ContextMode::Chain)).run_chunk(&[&f[0]]);
    assert!(records[0].complete);
    let seen = backend.seen.into_inner().unwrap();
    let prompt = |i: usize| {
        let (_, _, p) = seen
            .iter()
            .find(|(_, id, _)| id.ends_with(&format!("_{i}")))
            .unwrap();
        p.clone()
    };
    let context = format!("Context: Q: {Q0} A: answer 0\nQ: {Q1} A: answer 1\n");
    assert_eq!(prompt(2), format!("{context}Question: {Q2}"));
    assert_eq!(
        prompt(3),
        format!("{context}Question: Is <c1,CAM_FRONT,10.0,20.0> going to stop?")
    );
    // When the first P1 QA fails, neither prediction QA is asked, each naming it.
    let flaky = Recorder::default();
    flaky.fail_first.store(1, Ordering::SeqCst);
    let (records, _) = Runner::new(&flaky, None, options(ContextMode::Chain)).run_chunk(&[&f[0]]);
    for i in [2, 3] {
        let e = records[0].qas[i].error.as_ref().unwrap();
        assert_eq!(
            e.message, "context parent scene_frame_0 has no answer",
            "{e:?}"
        );
    }
}
