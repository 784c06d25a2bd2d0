//! The `drivelm analyze` and `drivelm check-data` commands end to end.

use std::path::PathBuf;
use std::process::Command;

fn drivelm() -> Command {
    Command::new(env!("CARGO_BIN_EXE_drivelm"))
}

fn example() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/trajectories.json")
}

#[test]
fn analyzes_the_example_file() {
    let out = drivelm().arg("analyze").arg(example()).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    for want in [
        "The ego vehicle is going straight. The ego vehicle is driving fast. (fast_1, straight)",
        "The ego vehicle is steering to the right. The ego vehicle is driving slowly.",
        "The ego vehicle is going straight. The ego vehicle is not moving.",
        "collision  step 3 (2.0 s) with pedestrian",
        "clamped    2 coordinate(s) outside the tokenizer range",
        "6 trajectories, 1 colliding, 1 clamped",
    ] {
        assert!(text.contains(want), "missing `{want}` in:\n{text}");
    }
}

#[test]
fn json_output_round_trips_tokens() {
    let out = drivelm()
        .args(["analyze", "--json"])
        .arg(example())
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let first = &v["trajectories"][0];
    assert_eq!(first["behavior"]["speed"], "fast_1");
    let tokens = first["tokens"].as_array().unwrap();
    assert_eq!(tokens.len(), 14);
    assert_eq!(tokens[0], 0, "SOT");
    assert_eq!(tokens[13], 1, "EOT");
    assert_eq!(v["summary"]["planning"]["frames"], 4);
}

/// Issue 17's case: a car 0.1 rad off the y axis just ahead of the ego box. UniAD's
/// `cv2.fillPoly` draws the outline cells the box's corner reaches, so UniAD's
/// `obj_box_col` is 1 at every step; a pedestrian there would not count (vehicles only).
#[test]
fn uniad_grid_sees_a_slightly_rotated_car_and_ignores_pedestrians() {
    let case = |class: &str| {
        let step = "[0.0, 10.0, 1.670796275138855]";
        format!(
            r#"{{"trajectories": [{{"id": "rot",
             "plan": [[-1.5, 8.0], [-1.5, 8.0], [-1.5, 8.0], [-1.5, 8.0], [-1.5, 8.0], [-1.5, 8.0]],
             "truth": [[40.0, 0.0], [40.0, 0.0], [40.0, 0.0], [40.0, 0.0], [40.0, 0.0], [40.0, 0.0]],
             "agents": [{{"id": "car", {class} "length": 4.6, "width": 1.9,
               "forecast": [{step}, {step}, {step}, {step}, {step}, {step}]}}]}}]}}"#
        )
    };
    let run = |json: String| -> serde_json::Value {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rot.json");
        std::fs::write(&path, json).unwrap();
        let out = drivelm()
            .args(["analyze", "--json"])
            .arg(&path)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let car = run(case(""));
    assert_eq!(
        car["trajectories"][0]["uniad"]["boxed"],
        serde_json::json!([true, true, true, true, true, true])
    );
    assert_eq!(
        car["summary"]["planning"]["uniad_box"],
        serde_json::json!([1.0, 1.0, 1.0])
    );
    let walker = run(case(r#""class": "pedestrian","#));
    assert_eq!(
        walker["trajectories"][0]["uniad"]["boxed"],
        serde_json::json!([false, false, false, false, false, false])
    );
    // The oriented-box check counts every agent.
    assert_eq!(
        walker["summary"]["planning"]["collision"],
        serde_json::json!([1.0, 1.0, 1.0])
    );
}

fn analyze_text(json: &str) -> (bool, String) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.json");
    std::fs::write(&path, json).unwrap();
    let out = drivelm().arg("analyze").arg(&path).output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_input_names_file_and_field() {
    let (ok, err) = analyze_text(r#"{"trajectories": [{"id": "a", "plan": [[0, 1], [0, 2]]}]}"#);
    assert!(!ok);
    assert!(
        err.contains("bad.json") && err.contains("trajectories[0].plan"),
        "{err}"
    );

    let (ok, err) = analyze_text(
        r#"{"trajectories": [{"id": "a", "plan": [[0,1],[0,2],[0,3],[0,4],[0,5],[0,"x"]]}]}"#,
    );
    assert!(!ok);
    assert!(err.contains("trajectories[0].plan[5]"), "{err}");

    let (ok, err) = analyze_text(
        r#"{"trajectories": [{"id": "a", "plan": [[0,1],[0,2],[0,3],[0,4],[0,5],[0,6]],
            "agents": [{"id": "ghost", "length": 4, "width": 2}]}]}"#,
    );
    assert!(!ok);
    assert!(
        err.contains("agents[0] (ghost)") && err.contains("forecast"),
        "{err}"
    );

    let (ok, err) = analyze_text(
        r#"{"trajectories": [{"id": "a", "plan": [[0,1],[0,2],[0,3],[0,4],[0,5],[0,6]]}], "extra": 1}"#,
    );
    assert!(!ok);
    assert!(err.contains("extra"), "{err}");

    let (ok, err) = analyze_text("{\"trajectories\": [");
    assert!(!ok);
    assert!(err.contains("bad.json") && err.contains("EOF"), "{err}");

    let out = drivelm()
        .args(["analyze", "/nonexistent/t.json"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/t.json"));
}

/// A one-frame file whose (4,0) and (4,2) answers about `<c1,...>` are `position` and
/// `moving`.
fn check_data_file(dir: &std::path::Path, position: &str, moving: &str) -> PathBuf {
    let tag = "<c1,CAM_FRONT,100.0,120.0>";
    let qa = |layer: u8, a: &str| serde_json::json!({"Q": "q?", "A": a, "cluster": 4, "layer": layer, "object_tags": [tag]});
    let data = serde_json::json!({"s": {"key_frames": {"f": {"QA": {
        "perception": [qa(0, position)],
        "prediction": [qa(2, moving)],
    }}}}});
    let path = dir.join("frames.json");
    std::fs::write(&path, data.to_string()).unwrap();
    path
}

#[test]
fn check_data_fails_on_a_contradiction_and_passes_consistent_answers() {
    let dir = tempfile::tempdir().unwrap();
    let driving = "The van is on the same road driving in the same direction.";
    let bad = check_data_file(dir.path(), driving, "The van is not moving.");
    let out = drivelm().arg("check-data").arg(&bad).output().unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(!out.status.success());
    assert!(
        stdout.contains("position-vs-moving") && stdout.contains("s_f: <c1,CAM_FRONT,100.0,120.0>"),
        "{stdout}"
    );
    assert!(stderr.contains("frames.json: 1 contradictions"), "{stderr}");
    let good = check_data_file(dir.path(), driving, "The van is driving.");
    let out = drivelm()
        .args(["check-data", "--json"])
        .arg(&good)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["rules"][0]["checked"], 1);
    std::fs::write(&good, "{\"s\": {\"key_frames\": 3}}").unwrap();
    let out = drivelm().arg("check-data").arg(&good).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("frames.json") && stderr.contains("key_frames"),
        "{stderr}"
    );
}
