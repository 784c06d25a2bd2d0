//! Conformance with the public DriveLM release (files in `../shared/drivelm`, or the folder
//! named by `DRIVELM_SHARED`). Run by `scripts/conformance.sh`; fails loudly when the files
//! are missing.

use drivelm_core::behavior::{parse_choice_letter, Behavior, BehaviorChoices};
use serde_json::Value;
use std::path::PathBuf;

fn shared() -> PathBuf {
    let dir = std::env::var_os("DRIVELM_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| drivelm_tests::workspace_root().join("../shared/drivelm"));
    assert!(
        dir.join("train_sample.json").is_file(),
        "conformance data not found in {} (set DRIVELM_SHARED to the folder holding \
         train_sample.json and test_eval.json)",
        dir.display()
    );
    dir
}

fn load(name: &str) -> Value {
    let path = shared().join(name);
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_slice(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// (scene, frame) -> the behaviour QA's answer, from the v1.1 training sample.
fn behaviour_answers() -> Vec<(String, String, String)> {
    let data = load("train_sample.json");
    let mut out = Vec::new();
    for (scene, s) in data.as_object().unwrap() {
        for (frame, f) in s["key_frames"].as_object().unwrap() {
            for qa in f["QA"]["behavior"].as_array().unwrap() {
                out.push((
                    scene.clone(),
                    frame.clone(),
                    qa["A"].as_str().unwrap().to_string(),
                ));
            }
        }
    }
    out
}

#[test]
fn nine_training_behaviour_answers_parse_and_reformat_exactly() {
    let answers = behaviour_answers();
    assert_eq!(answers.len(), 9);
    for (_, _, a) in &answers {
        let b = Behavior::parse_sentence(a).unwrap_or_else(|e| panic!("{a:?}: {e}"));
        assert_eq!(b.sentence().as_str(), a, "formatting is exact");
    }
}

#[test]
fn challenge_multiple_choice_behaviour_questions_resolve_to_the_training_answer() {
    let eval = load("test_eval.json");
    let truth: std::collections::HashMap<(String, String), Behavior> = behaviour_answers()
        .into_iter()
        .map(|(s, f, a)| ((s, f), Behavior::parse_sentence(&a).unwrap()))
        .collect();
    let mut seen = 0;
    for (scene, s) in eval.as_object().unwrap() {
        for (frame, f) in s["key_frames"].as_object().unwrap() {
            for qa in f["QA"]["behavior"].as_array().unwrap() {
                let q = qa["Q"].as_str().unwrap();
                let a = qa["A"].as_str().unwrap();
                let choices = BehaviorChoices::parse(q).unwrap_or_else(|e| panic!("{q:?}: {e}"));
                // Every option is a behaviour sentence written exactly as we write it.
                for (i, opt) in choices.options.iter().enumerate() {
                    let letter = char::from(b'A' + i as u8);
                    assert!(q.contains(&format!("{letter}. {}", opt.sentence())), "{q}");
                }
                let picked = choices.get(parse_choice_letter(a).unwrap()).unwrap();
                assert_eq!(
                    picked,
                    truth[&(scene.clone(), frame.clone())],
                    "{scene}/{frame}: answer {a} of {q}"
                );
                seen += 1;
            }
        }
    }
    assert_eq!(seen, 9);
}

/// Behaviour accuracy of the official LLaMA-Adapter baseline's free-text behaviour answers
/// (`output.json`) against the challenge's ground-truth letters. Expected counts were
/// computed independently with a Python phrase search over the same files: of 9 answers,
/// none has both bins right, 1 has the speed right and 1 the steering.
#[test]
fn baseline_behaviour_accuracy() {
    use drivelm_core::behavior::BehaviorAccuracy;
    let out = load("output.json");
    let mut acc = BehaviorAccuracy::new();
    for e in out.as_array().unwrap() {
        let q = e["question"].as_str().unwrap();
        if !q.contains("Predict the behavior of the ego vehicle") {
            continue;
        }
        let truth = BehaviorChoices::parse(q)
            .unwrap()
            .get(parse_choice_letter(e["gt_answer"].as_str().unwrap()).unwrap())
            .unwrap();
        acc.record(
            Behavior::spot_in_text(e["answer"].as_str().unwrap()).ok(),
            truth,
        );
    }
    assert_eq!(acc.total, 9);
    assert_eq!(acc.unreadable, 0);
    assert_eq!(
        (acc.both_correct, acc.speed_correct, acc.steer_correct),
        (0, 1, 1)
    );
    let r = acc.report().unwrap();
    println!(
        "baseline behaviour accuracy: overall {} speed {} steer {}",
        r.overall, r.speed, r.steer
    );
}

/// The DriveLM reader and writer lose nothing: reading each release file and writing it back
/// reproduces the file byte for byte (they are `json.dumps(indent=4)` output).
#[test]
fn dataset_files_round_trip_byte_for_byte() {
    for name in ["train_sample.json", "test.json", "test_eval.json"] {
        let path = shared().join(name);
        let data = drivelm::dataset::read_dataset(&path).unwrap_or_else(|e| panic!("{e}"));
        let dir = std::env::temp_dir().join(format!("drivelm-conformance-{}", std::process::id()));
        let out = dir.join(name);
        drivelm::dataset::write_dataset(&out, &data).unwrap();
        let original = std::fs::read(&path).unwrap();
        let written = std::fs::read(&out).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        assert!(
            written == original,
            "{name}: rewrite differs from the release file"
        );
    }
    let preds = drivelm::dataset::read_predictions(&shared().join("output.json")).unwrap();
    assert_eq!(preds.len(), 66);
}

/// Acceptance (conversion): the project's `extract` on the training sample selects exactly
/// the questions and tags of the official `test.json`, and writes it byte for byte.
#[test]
fn extract_reproduces_the_official_test_file() {
    let train = drivelm::dataset::read_dataset(&shared().join("train_sample.json")).unwrap();
    let official = drivelm::dataset::read_dataset(&shared().join("test.json")).unwrap();
    let ours = drivelm::eval::convert::extract(&train);
    assert_eq!(ours, official, "selection or tags differ");
    let dir = std::env::temp_dir().join(format!("drivelm-extract-{}", std::process::id()));
    let out = dir.join("test.json");
    drivelm::dataset::write_dataset(&out, &ours).unwrap();
    let written = std::fs::read(&out).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        written == std::fs::read(shared().join("test.json")).unwrap(),
        "bytes differ"
    );
    let tags: Vec<Vec<u8>> = ours
        .values()
        .flat_map(|s| s.key_frames.values())
        .flat_map(|f| f.qa.in_order().map(|(_, _, q)| q.tag.clone().unwrap()))
        .collect();
    assert_eq!(tags.len(), 66);
    println!("extract: 66 questions, tags {:?}", {
        let mut n = [0; 4];
        for t in &tags {
            n[t[0] as usize] += 1;
        }
        n
    });
}

/// Replays the option orders of the official `test_eval.json` (its draw was unseeded).
struct Replay(Vec<[String; 4]>);

impl drivelm::eval::convert::OptionPicker for Replay {
    fn pick(&mut self, _answer: &str, _others: &[&str]) -> anyhow::Result<[String; 4]> {
        Ok(self.0.remove(0))
    }
}

/// Acceptance (conversion): `convert` gives the official multiple-choice structure: the
/// same QAs and tags as `test_eval.json`, the moving-status and behaviour questions with four
/// distinct options from the official lists, the answer's letter; and with the official
/// option orders replayed, the file byte for byte.
#[test]
fn convert_builds_the_official_multiple_choice_questions() {
    use drivelm::eval::convert::{
        convert, parse_options, SeededPicker, BEHAVIOR_OPTIONS, MOVING_STATUS_OPTIONS_2024_03_05,
    };
    let test = drivelm::dataset::read_dataset(&shared().join("test.json")).unwrap();
    let official = drivelm::dataset::read_dataset(&shared().join("test_eval.json")).unwrap();
    let ours = convert(
        &test,
        &MOVING_STATUS_OPTIONS_2024_03_05,
        &mut SeededPicker::new(2024),
    )
    .unwrap();
    let mut mc = 0;
    let mut replay = Vec::new();
    for ((scene, s), (_, o)) in ours.iter().zip(&official) {
        for ((frame, f), (_, of)) in s.key_frames.iter().zip(&o.key_frames) {
            let before = &test[scene].key_frames[frame].qa;
            let qas: Vec<_> = f.qa.in_order().collect();
            let theirs: Vec<_> = of.qa.in_order().collect();
            let orig: Vec<_> = before.in_order().collect();
            assert_eq!(qas.len(), theirs.len());
            for (((_, stage, q), (_, _, t)), (_, _, b)) in qas.iter().zip(&theirs).zip(&orig) {
                assert_eq!(q.tag, t.tag);
                match parse_options(&q.q) {
                    None => assert_eq!((q, stage), (t, stage), "kept unchanged"),
                    Some((base, opts)) => {
                        mc += 1;
                        let (tbase, topts) = parse_options(&t.q).expect("official is MC too");
                        assert_eq!(base, tbase);
                        assert_eq!(base, b.q);
                        let letter = usize::from(q.a.as_bytes()[0] - b'A');
                        assert_eq!(q.a.len(), 1);
                        assert_eq!(opts[letter], b.a, "the letter names the answer");
                        let mut d = opts.to_vec();
                        d.sort();
                        d.dedup();
                        assert_eq!(d.len(), 4, "distinct options");
                        let list: &[&str] = if q.q.starts_with("Predict the behavior") {
                            &BEHAVIOR_OPTIONS
                        } else {
                            &MOVING_STATUS_OPTIONS_2024_03_05
                        };
                        assert!(opts.iter().all(|o| list.contains(o)), "{opts:?}");
                        replay.push(topts.map(str::to_string));
                    }
                }
            }
        }
    }
    assert_eq!(mc, 17, "8 moving-status and 9 behaviour questions");
    let replayed = convert(
        &test,
        &MOVING_STATUS_OPTIONS_2024_03_05,
        &mut Replay(replay),
    )
    .unwrap();
    assert_eq!(replayed, official);
    let dir = std::env::temp_dir().join(format!("drivelm-convert-{}", std::process::id()));
    let out = dir.join("test_eval.json");
    drivelm::dataset::write_dataset(&out, &replayed).unwrap();
    let written = std::fs::read(&out).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        written == std::fs::read(shared().join("test_eval.json")).unwrap(),
        "bytes differ"
    );
}

/// Generated data has the structure of the official sample: the same keys in the same order
/// at every level (scene, frame, object, QA, cameras), read with the project's reader.
#[test]
fn generated_split_has_the_structure_of_the_official_sample() {
    let sample = load("train_sample.json");
    let dir = std::env::temp_dir().join(format!("drivelm-generated-{}", std::process::id()));
    drivelm::gvqa_gen::generate::generate(
        drivelm::gvqa_gen::splits::Split::Train,
        1,
        9,
        &dir,
        |_| {},
    )
    .unwrap();
    let path = dir.join("train.json");
    let data = drivelm::dataset::read_dataset(&path).unwrap_or_else(|e| panic!("{e}"));
    let generated: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(!data.is_empty());
    let keys = |v: &Value| v.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
    let first = |v: &Value| v.as_object().unwrap().values().next().unwrap().clone();
    let (s_scene, g_scene) = (first(&sample), first(&generated));
    assert!(keys(&g_scene).starts_with(&keys(&s_scene)));
    let (s_frame, g_frame) = (first(&s_scene["key_frames"]), first(&g_scene["key_frames"]));
    assert_eq!(keys(&g_frame)[..3], keys(&s_frame)[..]);
    assert_eq!(keys(&g_frame["QA"]), keys(&s_frame["QA"]));
    assert_eq!(keys(&g_frame["image_paths"]), keys(&s_frame["image_paths"]));
    let (s_obj, g_obj) = (
        first(&s_frame["key_object_infos"]),
        first(&g_frame["key_object_infos"]),
    );
    assert_eq!(keys(&g_obj), keys(&s_obj));
    let s_qa = &s_frame["QA"]["perception"][0];
    let g_qa = &g_frame["QA"]["perception"][0];
    assert!(keys(g_qa).starts_with(&keys(s_qa)));
    assert_eq!(
        g_frame["QA"]["behavior"][0]["Q"],
        s_frame["QA"]["behavior"][0]["Q"]
    );
}

/// The agent's graph on the official v1.1 sample: its links are null, so the edges are the
/// object-level ones (a later-stage question naming a c-tag an earlier-stage question
/// names) and the behaviour QA's edges to every P1-P3 QA. The object edges are recomputed
/// here from the raw questions, independently of the graph builder, and must be exactly
/// the graph's; the answering order must put every parent first.
#[test]
fn graph_finds_the_object_edges_of_the_official_sample() {
    use drivelm::agent::graph::{EdgeKind, QaGraph};
    use drivelm::agent::select::{self, Selection};
    use drivelm::dataset::Stage;
    use std::collections::BTreeSet;
    let path = shared().join("train_sample.json");
    let data = drivelm::dataset::read_dataset(&path).unwrap_or_else(|e| panic!("{e}"));
    let frames = select::frames(&data, &Selection::All).unwrap();
    let tag = regex::Regex::new(r"<c[0-9]+,[A-Za-z0-9_]+,-?[0-9.]+,-?[0-9.]+>").unwrap();
    let (mut object_edges, mut stage_edges) = (0, 0);
    for frame in &frames {
        let graph = QaGraph::build(frame);
        assert!(graph.is_acyclic(), "{}: cycle", frame.id());
        assert!(
            graph.issues.is_empty(),
            "{}: {:?}",
            frame.id(),
            graph.issues
        );
        let tags: Vec<BTreeSet<&str>> = frame
            .qas
            .iter()
            .map(|q| tag.find_iter(&q.question).map(|m| m.as_str()).collect())
            .collect();
        let mut expected = BTreeSet::new();
        for (c, child) in frame.qas.iter().enumerate() {
            for (p, parent) in frame.qas.iter().enumerate() {
                if parent.stage < child.stage && !tags[p].is_disjoint(&tags[c]) {
                    expected.insert((p, c));
                }
            }
        }
        let found: BTreeSet<(usize, usize)> = graph
            .edges
            .iter()
            .filter(|e| e.kind == EdgeKind::Object)
            .map(|e| (e.parent, e.child))
            .collect();
        assert_eq!(found, expected, "{}: object edges", frame.id());
        assert!(graph.edges.iter().all(|e| e.kind != EdgeKind::Link));
        for (c, q) in frame.qas.iter().enumerate() {
            if q.stage == Stage::Behavior {
                let earlier = frame.qas.iter().filter(|p| p.stage < Stage::Behavior);
                assert_eq!(graph.parents[c].len(), earlier.count(), "{}", frame.id());
            }
        }
        let position: Vec<usize> = {
            let mut pos = vec![0; frame.qas.len()];
            for (i, &q) in graph.order.iter().enumerate() {
                pos[q] = i;
            }
            pos
        };
        assert!(graph
            .edges
            .iter()
            .all(|e| position[e.parent] < position[e.child]));
        object_edges += found.len();
        stage_edges += graph
            .edges
            .iter()
            .filter(|e| e.kind == EdgeKind::Stage)
            .count();
    }
    println!(
        "{} key frames: {object_edges} object edges, {stage_edges} behaviour edges",
        frames.len()
    );
    assert!(object_edges > 0 && stage_edges > 0);
}
