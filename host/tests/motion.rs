//! The motion stage's host commands end to end on a tiny generated data set: training writes
//! a checkpoint that quantizes into containers, and the evaluation runs every method.

use std::path::Path;
use std::process::Command;

fn drivelm(args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_drivelm"))
        .args(args)
        .output()
        .unwrap()
}

fn ok(out: std::process::Output) -> String {
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn generate(dir: &Path, split: &str, scenes: &str) {
    ok(drivelm(&[
        "generate".as_ref(),
        "--split".as_ref(),
        split.as_ref(),
        "--scenes".as_ref(),
        scenes.as_ref(),
        "--seed".as_ref(),
        "5".as_ref(),
        "--out".as_ref(),
        dir.as_os_str(),
        "--quiet".as_ref(),
    ]));
}

#[test]
fn train_quantize_and_evaluate() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    generate(&data, "train", "2");
    generate(&data, "val", "1");
    let model = dir.path().join("motion.safetensors");
    let train = |out: &Path| {
        ok(drivelm(&[
            "train-motion".as_ref(),
            "--data".as_ref(),
            data.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
            "--steps".as_ref(),
            "40".as_ref(),
            "--batch".as_ref(),
            "16".as_ref(),
            "--eval-every".as_ref(),
            "20".as_ref(),
            "--quiet".as_ref(),
        ]))
    };
    let text = train(&model);
    // Training is seeded and its checkpoint's header ordered: a second run gives the
    // same bytes.
    let again = dir.path().join("again.safetensors");
    train(&again);
    assert!(
        std::fs::read(&model).unwrap() == std::fs::read(&again).unwrap(),
        "two runs of the same training wrote different checkpoints"
    );
    assert!(
        text.contains("step 20: loss") && text.contains("step 40: loss"),
        "{text}"
    );
    // The first validation point is logged and the loss is finite.
    let loss: f64 = text
        .split("step 40: loss ")
        .nth(1)
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(loss.is_finite() && loss > 0.0);

    // The checkpoint carries what drivelm-quantize needs for a container.
    let bytes = std::fs::read(&model).unwrap();
    let (_, meta) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let md = meta.metadata().clone().unwrap();
    for key in [
        "drivelm.tokenizer",
        "drivelm.params",
        "drivelm.motion_config",
        "drivelm.training",
    ] {
        assert!(md.contains_key(key), "{key}");
    }

    // Evaluation of the float model beside the baselines (no containers next to it).
    let out = dir.path().join("report.json");
    let table = ok(drivelm(&[
        "eval-motion".as_ref(),
        "--data".as_ref(),
        data.as_os_str(),
        "--model".as_ref(),
        model.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]));
    for method in [
        "expert (ground truth)",
        "Command Mean",
        "constant velocity",
        "float model (candle)",
    ] {
        assert!(table.contains(method), "{method} missing:\n{table}");
    }
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let rows = report[0]["rows"].as_array().unwrap();
    assert_eq!(report[0]["split"], "val");
    let expert = &rows[0]["planning"];
    assert_eq!(
        expert["ade"], 0.0,
        "the expert's own trajectory has no error"
    );
    assert!(
        rows[1]["planning"]["ade"].as_f64().unwrap() > 0.5,
        "Command Mean is a coarse baseline"
    );
}

#[test]
fn shipped_containers_run_in_the_evaluation() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = tempfile::tempdir().unwrap();
    generate(dir.path(), "val", "1");
    let table = ok(drivelm(&[
        "eval-motion".as_ref(),
        "--data".as_ref(),
        dir.path().as_os_str(),
        "--model".as_ref(),
        root.join("models/motion.safetensors").as_os_str(),
    ]));
    for method in [
        "motion-q8_0 (core runtime)",
        "motion-q4_0 (core runtime) + guard",
    ] {
        assert!(table.contains(method), "{method} missing:\n{table}");
    }
}

#[test]
fn bad_inputs_are_reported_with_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = drivelm(&[
        "train-motion".as_ref(),
        "--data".as_ref(),
        dir.path().as_os_str(),
        "--out".as_ref(),
        dir.path().join("m.safetensors").as_os_str(),
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("train.json"));
    let junk = dir.path().join("junk.safetensors");
    std::fs::write(&junk, b"not a checkpoint").unwrap();
    let out = drivelm(&[
        "eval-motion".as_ref(),
        "--data".as_ref(),
        dir.path().as_os_str(),
        "--model".as_ref(),
        junk.as_os_str(),
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("junk.safetensors"));
    assert!(
        !dir.path().join("m.safetensors").exists(),
        "no partial checkpoint"
    );
}

/// The README's main job: `drivelm demo` generates val and ped splits and evaluates the
/// shipped models; on them the float model beats Command Mean by the paper's margin and the
/// guard lowers the Q4_0 container's box collisions.
#[test]
fn demo_runs_the_shipped_models_beside_the_baselines() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = tempfile::tempdir().unwrap();
    let text = ok(drivelm(&[
        "demo".as_ref(),
        "--out".as_ref(),
        dir.path().as_os_str(),
        "--models".as_ref(),
        root.join("models").as_os_str(),
        "--val-scenes".as_ref(),
        "2".as_ref(),
        "--ped-scenes".as_ref(),
        "3".as_ref(),
    ]));
    assert!(text.contains("val (") && text.contains("ped ("), "{text}");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("eval-motion.json")).unwrap())
            .unwrap();
    let val = &report[0];
    assert_eq!(val["split"], "val");
    let row = |method: &str, context: &str| {
        val["rows"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["method"] == method && r["context"] == context)
            .unwrap_or_else(|| panic!("{method} / {context} missing"))
            .clone()
    };
    let ade = |r: &serde_json::Value| r["planning"]["ade"].as_f64().unwrap();
    let command_mean = ade(&row("Command Mean", "-"));
    let float = ade(&row("float model (candle)", "B*"));
    assert!(float <= 0.3 * command_mean, "{float} vs {command_mean}");
    let q4 = row("motion-q4_0 (core runtime)", "B*");
    let guarded = row("motion-q4_0 (core runtime) + guard", "B*");
    let col = |r: &serde_json::Value| r["planning"]["collision_mean"].as_f64().unwrap();
    assert!(col(&guarded) <= col(&q4), "{guarded} vs {q4}");
    assert!(guarded["guard_interventions"].as_f64().unwrap() < 0.2);
    assert!(q4["behavior_consistency"].as_f64().unwrap() >= 0.9);
    // Locked to the commanded behaviour, every plan has it.
    let locked = row("motion-q4_0 (core runtime, locked)", "B*");
    assert_eq!(
        locked["behavior_consistency"].as_f64(),
        Some(1.0),
        "{locked}"
    );
}
