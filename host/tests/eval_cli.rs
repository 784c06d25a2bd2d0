//! `drivelm eval` end to end on small files written by the tests: the figures of a tiny
//! challenge, and clear errors (file and JSON path) with no partial output for every kind
//! of malformed input.

use std::path::{Path, PathBuf};
use std::process::Command;

fn drivelm() -> Command {
    Command::new(env!("CARGO_BIN_EXE_drivelm"))
}

const GT: &str = r#"{
    "s1": {
        "key_frames": {
            "f1": {
                "QA": {
                    "perception": [
                        {"Q": "What are the important objects?", "A": "There is a car <c1,CAM_FRONT,100.0,200.0>.", "C": null, "con_up": null, "con_down": null, "cluster": null, "layer": null, "tag": [2]},
                        {"Q": "What is the moving status of object <c1,CAM_FRONT,100.0,200.0>? Please select the correct answer from the following options: A. Going ahead. B. Turn left. C. Stopped. D. Back up.", "A": "A", "C": null, "con_up": null, "con_down": null, "cluster": null, "layer": null, "tag": [0]}
                    ],
                    "prediction": [],
                    "planning": [
                        {"Q": "What are safe actions?", "A": "Keep going.", "C": null, "con_up": null, "con_down": null, "cluster": null, "layer": null, "tag": [1]}
                    ],
                    "behavior": []
                }
            }
        }
    }
}"#;

fn pred(answers: [&str; 3]) -> String {
    let p: Vec<serde_json::Value> = answers
        .iter()
        .enumerate()
        .map(|(i, a)| serde_json::json!({"id": format!("s1_f1_{i}"), "question": "q", "gt_answer": "g", "answer": a}))
        .collect();
    serde_json::to_string_pretty(&p).unwrap()
}

struct Files {
    dir: tempfile::TempDir,
}

impl Files {
    fn new(gt: &str, pred: &str) -> Self {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("gt.json"), gt).unwrap();
        std::fs::write(dir.path().join("pred.json"), pred).unwrap();
        Files { dir }
    }
    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }
    fn eval(&self, extra: &[&str]) -> (bool, String, String) {
        let out = drivelm()
            .arg("eval")
            .arg("--pred")
            .arg(self.path("pred.json"))
            .arg("--gt")
            .arg(self.path("gt.json"))
            .arg("--out")
            .arg(self.path("report.json"))
            .args(extra)
            .output()
            .unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    }
}

fn only_inputs(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn graph_rule_and_parts_on_a_tiny_challenge() {
    // The first answer matches c1 (distance 3 < 16), so the moving-status question about c1
    // counts; it is answered right.
    let f = Files::new(
        GT,
        &pred(["A car at 101.0,198.0 ahead.", "A", "Keep going."]),
    );
    let (ok, stdout, stderr) = f.eval(&["--json"]);
    assert!(ok, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let c = &v["challenge"];
    assert_eq!(c["counts"][0]["scored"], 1);
    assert_eq!(c["accuracy"], 1.0);
    assert!(c["chatgpt"].is_null(), "no judge");
    assert!(c["final_score"].is_null());
    assert!(c["language"]["Bleu"][0].as_f64().unwrap() > 0.0);
    assert!(c["missing"].to_string().contains("chatgpt"));
    // The report file is the same JSON.
    let file: serde_json::Value =
        serde_json::from_slice(&std::fs::read(f.path("report.json")).unwrap()).unwrap();
    assert_eq!(file["challenge"]["accuracy"], 1.0);

    // A first answer far from c1: the graph is empty and the question about c1 is skipped.
    let f = Files::new(GT, &pred(["A car at 500.0,500.0.", "A", "Keep going."]));
    let (ok, stdout, _) = f.eval(&["--json"]);
    assert!(ok);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["challenge"]["counts"][0]["scored"], 0);
    assert!(v["challenge"]["accuracy"].is_null());
}

#[test]
fn judge_scores_from_the_cache_complete_the_final_score() {
    let f = Files::new(
        GT,
        &pred(["A car at 101.0,198.0 ahead.", "A", "Keep going."]),
    );
    let cache = drivelm::eval::judge::JudgeCache::new(f.path("cache"));
    let user = drivelm::eval::judge::user_message("Keep going.", "Keep going.");
    cache
        .put("m", drivelm::eval::judge::SYSTEM, &user, " 80\n")
        .unwrap();
    let cache_dir = f.path("cache");
    let (ok, stdout, stderr) = f.eval(&[
        "--json",
        "--judge-cache",
        cache_dir.to_str().unwrap(),
        "--judge-model",
        "m",
    ]);
    assert!(ok, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["challenge"]["chatgpt"], 80.0);
    // No tag-3 question here, so match (and the final score) stay missing, and say why.
    assert!(v["challenge"]["match"].is_null());
    assert!(v["challenge"]["missing"]
        .to_string()
        .contains("match: no scored answers"));
}

fn assert_rejected(gt: &str, pred: &str, wants: &[&str]) {
    let f = Files::new(gt, pred);
    let (ok, _, stderr) = f.eval(&[]);
    assert!(!ok, "accepted; expected an error with {wants:?}");
    for w in wants {
        assert!(stderr.contains(w), "missing `{w}` in: {stderr}");
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(
        only_inputs(f.dir.path()),
        ["gt.json", "pred.json"],
        "no report or temporary file is left"
    );
}

#[test]
fn malformed_inputs_give_clear_errors_and_no_output() {
    let good = pred(["a", "A", "b"]);
    // Truncated JSON.
    assert_rejected(
        GT,
        &good[..good.len() / 2],
        &["pred.json", "EOF while parsing"],
    );
    assert_rejected(
        &GT[..GT.len() - 40],
        &good,
        &["gt.json", "EOF while parsing"],
    );
    // Empty files.
    assert_rejected(GT, "", &["pred.json", "the file is empty"]);
    assert_rejected("  \n", &good, &["gt.json", "the file is empty"]);
    // A prediction without an id, or with a non-string answer.
    let no_id = good.replacen("\"id\": \"s1_f1_1\",", "", 1);
    assert_rejected(GT, &no_id, &["pred.json", "[1]", "missing field `id`"]);
    let number = good.replacen("\"answer\": \"A\"", "\"answer\": 3", 1);
    assert_rejected(
        GT,
        &number,
        &["pred.json", "[1].answer", "invalid type: integer"],
    );
    // Duplicate ids.
    let dup = good.replacen("s1_f1_2", "s1_f1_1", 1);
    assert_rejected(
        GT,
        &dup,
        &["pred.json", "[2].id", "duplicate id \"s1_f1_1\"", "[1].id"],
    );
    // An id the ground truth lacks (and a question left unanswered).
    let stray = good.replacen("s1_f1_2", "s1_f1_9", 1);
    assert_rejected(
        GT,
        &stray,
        &["pred.json", "no prediction for 1 of the 3", "s1_f1_2"],
    );
    let extra = {
        let mut v: Vec<serde_json::Value> = serde_json::from_str(&good).unwrap();
        v.push(serde_json::json!({"id": "s9_f9_0", "answer": "x"}));
        serde_json::to_string(&v).unwrap()
    };
    assert_rejected(
        GT,
        &extra,
        &["pred.json", "[3].id", "\"s9_f9_0\" is not a question of"],
    );
    // Ground truth without tags, or with a non-string answer.
    let untagged = GT.replacen(", \"tag\": [2]", "", 1);
    assert_rejected(
        &untagged,
        &good,
        &["gt.json", "s1.key_frames.f1.QA.perception[0]", "no `tag`"],
    );
    let bad_gt = GT.replacen("\"A\": \"A\"", "\"A\": 1", 1);
    assert_rejected(
        &bad_gt,
        &good,
        &[
            "gt.json",
            "s1.key_frames.f1.QA.perception[1].A",
            "invalid type",
        ],
    );
    // Not a list at all.
    assert_rejected(GT, "{}", &["pred.json", "invalid type: map"]);
}

#[test]
fn per_question_breakdowns() {
    let f = Files::new(
        GT,
        &pred(["A car at 101.0,198.0 ahead.", "A", "Keep going."]),
    );
    let (ok, stdout, stderr) = f.eval(&["--json", "--per-question"]);
    assert!(ok, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let pq = &v["per_question"];
    assert_eq!(pq["by_stage"]["perception"]["questions"], 2);
    assert_eq!(pq["by_stage"]["perception"]["accuracy"], 1.0);
    assert_eq!(pq["by_stage"]["planning"]["scored"], 1);
    let types = pq["by_type"].as_object().unwrap();
    assert!(
        types.contains_key("perception: What is the moving status of object <c>?"),
        "{types:?}"
    );
    assert_eq!(pq["questions"].as_array().unwrap().len(), 3);
    assert_eq!(pq["questions"][1]["scores"]["exact"], true);
    // The table shows the same breakdown.
    let (_, table, _) = f.eval(&["--per-question"]);
    assert!(table.contains("By stage"), "{table}");
    assert!(
        table.contains("What is the moving status of object <c>?"),
        "{table}"
    );
}

const TRAIN: &str = r#"{
    "s1": {
        "scene_description": "A street.",
        "key_frames": {
            "f1": {
                "key_object_infos": {
                    "<c1,CAM_FRONT,100.0,200.0>": {"Category": "Vehicle", "Status": "Moving", "Visual_description": "Red car.", "2d_bbox": [0.0, 0.0, 1.0, 1.0]}
                },
                "QA": {
                    "perception": [
                        {"Q": "What are the important objects?", "A": "There is a red car.", "C": null, "con_up": null, "con_down": null, "cluster": null, "layer": null},
                        {"Q": "What is the moving status of object <c1,CAM_FRONT,100.0,200.0>?", "A": "Going ahead.", "C": null, "con_up": null, "con_down": null, "cluster": null, "layer": null}
                    ],
                    "prediction": [
                        {"Q": "Is <c1,CAM_FRONT,100.0,200.0> a sign?", "A": "No.", "C": null, "con_up": null, "con_down": null, "cluster": null, "layer": null}
                    ],
                    "planning": [
                        {"Q": "What are the safe actions?", "A": "Keep going.", "C": null, "con_up": null, "con_down": null, "cluster": null, "layer": null}
                    ],
                    "behavior": [
                        {"Q": "Predict the behavior of the ego vehicle.", "A": "The ego vehicle is going straight. The ego vehicle is driving fast.", "C": null, "con_up": null, "con_down": null, "cluster": null, "layer": null}
                    ]
                },
                "image_paths": {"CAM_FRONT": "a.jpg"}
            }
        }
    }
}"#;

fn run(args: &[&std::ffi::OsStr]) -> (bool, String) {
    let out = drivelm().args(args).output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn extract_then_convert_then_eval() {
    let dir = tempfile::tempdir().unwrap();
    let train = dir.path().join("train.json");
    std::fs::write(&train, TRAIN).unwrap();
    let test = dir.path().join("test.json");
    let eval = dir.path().join("test_eval.json");
    let (ok, err) = run(&[
        "extract".as_ref(),
        "--input".as_ref(),
        train.as_os_str(),
        "--out".as_ref(),
        test.as_os_str(),
    ]);
    assert!(ok, "{err}");
    let t: serde_json::Value = serde_json::from_slice(&std::fs::read(&test).unwrap()).unwrap();
    let qa = &t["s1"]["key_frames"]["f1"]["QA"];
    assert_eq!(qa["perception"][0]["tag"], serde_json::json!([2]));
    assert_eq!(qa["perception"][1]["tag"], serde_json::json!([0]));
    assert_eq!(
        qa["prediction"][0]["tag"],
        serde_json::json!([0]),
        "\"No.\" contains \"no\""
    );
    assert_eq!(qa["planning"][0]["tag"], serde_json::json!([1]));
    assert!(t["s1"].get("scene_description").is_none());
    let (ok, err) = run(&[
        "convert".as_ref(),
        "--input".as_ref(),
        test.as_os_str(),
        "--out".as_ref(),
        eval.as_os_str(),
        "--seed".as_ref(),
        "9".as_ref(),
    ]);
    assert!(ok, "{err}");
    let e: serde_json::Value = serde_json::from_slice(&std::fs::read(&eval).unwrap()).unwrap();
    let q = e["s1"]["key_frames"]["f1"]["QA"]["behavior"][0]["Q"]
        .as_str()
        .unwrap();
    assert!(q.starts_with("Predict the behavior of the ego vehicle. Please select the correct answer from the following options: A. "), "{q}");
    let letter = e["s1"]["key_frames"]["f1"]["QA"]["behavior"][0]["A"]
        .as_str()
        .unwrap();
    assert!(["A", "B", "C", "D"].contains(&letter));
    // The converted file evaluates: the oracle answers score accuracy 1 on what counts.
    let qas: Vec<&serde_json::Value> = ["perception", "prediction", "planning", "behavior"]
        .iter()
        .flat_map(|s| e["s1"]["key_frames"]["f1"]["QA"][s].as_array().unwrap())
        .collect();
    let preds: Vec<serde_json::Value> = qas
        .iter()
        .enumerate()
        .map(|(i, q)| serde_json::json!({"id": format!("s1_f1_{i}"), "answer": q["A"]}))
        .collect();
    let pred_path = dir.path().join("pred.json");
    std::fs::write(&pred_path, serde_json::to_string(&preds).unwrap()).unwrap();
    let out = drivelm()
        .args(["eval", "--json", "--pred"])
        .arg(&pred_path)
        .arg("--gt")
        .arg(&eval)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["challenge"]["accuracy"], 1.0);
    assert_eq!(v["paper"]["behavior"]["report"]["overall"], 1.0);
}

#[test]
fn extract_and_convert_reject_bad_input_without_output() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.json");
    let out = dir.path().join("out.json");
    std::fs::write(&bad, &TRAIN[..TRAIN.len() / 2]).unwrap();
    for cmd in ["extract", "convert"] {
        let (ok, err) = run(&[
            cmd.as_ref(),
            "--input".as_ref(),
            bad.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ]);
        assert!(!ok);
        assert!(
            err.contains("bad.json") && err.contains("EOF while parsing"),
            "{err}"
        );
        assert!(!out.exists());
    }
    // An answer outside the official option list names the question.
    let test = dir.path().join("test.json");
    let odd = TRAIN.replace("\"A\": \"Going ahead.\"", "\"A\": \"Flying.\"");
    std::fs::write(&bad, odd).unwrap();
    let (ok, err) = run(&[
        "extract".as_ref(),
        "--input".as_ref(),
        bad.as_os_str(),
        "--out".as_ref(),
        test.as_os_str(),
    ]);
    assert!(ok, "{err}");
    let (ok, err) = run(&[
        "convert".as_ref(),
        "--input".as_ref(),
        test.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert!(!ok);
    assert!(
        err.contains("s1.key_frames.f1.QA.perception[1]")
            && err.contains("\"Flying.\" is not one of the options"),
        "{err}"
    );
    assert!(!out.exists());
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        names.iter().all(|n| !n.starts_with(".drivelm-")),
        "{names:?}"
    );
}

#[test]
fn paper_metrics_motion_and_completeness() {
    let f = Files::new(
        GT,
        &pred(["A car at 101.0,198.0 ahead.", "A", "Keep going."]),
    );
    let motion = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/trajectories.json");
    let (ok, stdout, stderr) = f.eval(&[
        "--json",
        "--motion",
        motion.to_str().unwrap(),
        "--completeness-threshold",
        "50",
    ]);
    assert!(ok, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let p = &v["paper"];
    // The example file's four plans with ground truth (as `drivelm analyze` reports them).
    assert_eq!(p["motion"]["planning"]["frames"], 4);
    assert!(p["motion"]["planning"]["ade"].as_f64().unwrap() > 0.0);
    // One frame; its scored QAs: the exact answer passes, the caption (ROUGE_L x 100 below
    // 50) does not, the judged one has no score (no judge): 1 of 2 scored pass.
    let rouge = v["challenge"]["language"]["ROUGE_L"].as_f64().unwrap();
    assert!(rouge < 0.5, "{rouge}");
    let c = &p["completeness"];
    assert_eq!(c["frames"], 1);
    assert_eq!(c["unscored"], 1);
    assert_eq!(c["mean"], 0.5);
    assert_eq!(c["complete_frames"], 0.0);
    // With a threshold the caption reaches, the frame is complete.
    let low = format!("{}", rouge * 100.0);
    let (ok, stdout, _) = f.eval(&["--json", "--completeness-threshold", &low]);
    assert!(ok);
    let v2: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v2["paper"]["completeness"]["complete_frames"], 1.0);
    assert!(p["not_computed"].to_string().contains("SPICE"));
    assert!(p["not_computed"]
        .to_string()
        .contains("METEOR: no --meteor-jar given"));
    // A missing METEOR jar is an error, not a silent skip.
    let (ok, _, stderr) = f.eval(&["--meteor-jar", "/nonexistent/meteor-1.5.jar"]);
    assert!(!ok);
    assert!(stderr.contains("METEOR jar not found"), "{stderr}");
}
