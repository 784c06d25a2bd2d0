//! Cases checked against the real `stanford-corenlp-3.4.1.jar` (the conformance script
//! runs the jar on these and many more strings).

use super::*;

fn line(s: &str) -> String {
    let lines = tokenize_lines(s);
    assert_eq!(lines.len(), 1, "{s:?}");
    lines[0].clone()
}

#[test]
fn c_tags_numbers_and_contractions() {
    assert_eq!(
        line("What is the observed status of object <c2,CAM_FRONT,684.2,500.0>?"),
        "what is the observed status of object < c2 , cam_front ,684.2,500.0 > ?"
    );
    assert_eq!(line("don't"), "do n't");
    assert_eq!(line("cannot"), "can not");
    assert_eq!(line("what's the probability"), "what 's the probability");
    assert_eq!(line("<image> What"), "<image> what");
}

#[test]
fn abbreviations_and_periods() {
    assert_eq!(line("No."), "no .");
    assert_eq!(line("B."), "b.");
    assert_eq!(line("the U.S. The end"), "the u.s. . the end");
    // At the end of the text the acronym rule lacks its trailing space.
    assert_eq!(line("the U.S. The"), "the u.s. the");
    assert_eq!(line("etc. and"), "etc. and");
    assert_eq!(line("etc. The"), "etc. . the");
}

#[test]
fn dashes_brackets_quotes() {
    assert_eq!(line("a \u{2013} b \u{2026}"), "a -- b ...");
    assert_eq!(
        line("(left) [x] {y}"),
        "-lrb- left -rrb- -lsb- x -rsb- -lcb- y -rcb-"
    );
    assert_eq!(line("\"go\" 'now'"), "`` go '' ` now '");
}

#[test]
fn line_breaks_and_filter() {
    assert_eq!(
        tokenize_lines("a\rb\u{2028}c\n\nd"),
        ["a", "b", "c", "", "d"]
    );
    assert_eq!(filter_line("no . , -lrb- x ''"), "no -lrb- x");
    let (caps, lines) = coco_tokenize(&["A car.", "", "Turn left, then stop!"]).unwrap();
    assert_eq!(caps, ["a car", "", "turn left then stop"]);
    assert_eq!(lines, 3);
}

#[test]
fn supplementary_characters_are_deleted_like_lone_surrogates() {
    assert_eq!(line("car \u{1F697} ahead"), "car ahead");
    assert_eq!(line("ab\u{1F697}cd"), "ab cd");
}

#[test]
fn sigma_is_final_as_java_decides() {
    // Checked with the jar: a cased letter later in the same word keeps the medial form.
    assert_eq!(
        java_lowercase("TRADE\u{3A3}\u{39F}\u{3A6}\u{39F}\u{3A3}5x5ROCK"),
        "trade\u{3C3}\u{3BF}\u{3C6}\u{3BF}\u{3C3}5x5rock"
    );
    assert_eq!(
        java_lowercase("\u{3A3}\u{39F}\u{3A6}\u{39F}\u{3A3}"),
        "\u{3C3}\u{3BF}\u{3C6}\u{3BF}\u{3C2}"
    );
}
