//! Our PTB tokenizer against lines recorded from the real Stanford jar (no Java needed
//! here; the conformance script compares with the live jar on many more strings).

use drivelm::eval::ptb::tokenize_lines;

#[test]
fn crafted_cases_match_the_recorded_jar_output() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/ptb_jar_cases.json");
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    let captions: Vec<String> = v["captions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap().replace('\n', " "))
        .collect();
    let want: Vec<&str> = v["jar_lines"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_str().unwrap())
        .collect();
    let got = tokenize_lines(&captions.join("\n"));
    assert_eq!(got.len(), want.len(), "line count");
    let bad: Vec<String> = got
        .iter()
        .zip(&want)
        .enumerate()
        .filter(|(_, (g, w))| g != w)
        .map(|(i, (g, w))| format!("line {i}: ours {g:?}, jar {w:?}"))
        .collect();
    assert!(
        bad.is_empty(),
        "{} lines differ:\n{}",
        bad.len(),
        bad.join("\n")
    );
    assert!(want.len() > 250);
}
