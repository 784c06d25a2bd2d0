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

mod ascii_scanner {
    use super::super::{scan_in, Alphabet, Piece};
    use proptest::prelude::*;

    fn pieces(alphabet: Alphabet, text: &str) -> Vec<Piece<'static>> {
        let mut out = Vec::new();
        scan_in(alphabet, text, |p| {
            out.push(match p {
                Piece::Word(w) => Piece::Word(w.into_owned().into()),
                Piece::Newline => Piece::Newline,
            })
        });
        out
    }

    /// Fragments that reach most rules (contractions, abbreviations before sentence
    /// starts, URLs, numbers, fractions, dates, entities, smileys, quotes, dashes).
    const FRAGMENTS: &[&str] = &[
        "cannot",
        "gonna",
        "'twas",
        "don't",
        "can't",
        "'s",
        "y'all",
        "O'Neil",
        "U.S.",
        "U.S.",
        "The",
        "etc.",
        "Inc.",
        "Mr.",
        "No.",
        "a.k.a.",
        "c++",
        "C#",
        "http://a.b/c-d",
        "www.x.org",
        "x.com/a",
        "me@x.org",
        "@user",
        "#tag",
        "12/3/2024",
        "3.5",
        "-4,000.25",
        "1/2",
        "1 1/2",
        "2\\/3",
        "(555) 123-4567",
        "555-1234",
        "&amp;",
        "&quot;",
        "&lt;",
        "&gt;",
        "&nbsp;",
        "&mdash;",
        "<b>",
        "</i>",
        "<br/>",
        "<c1,CAM_FRONT,1.0,2.0>",
        ":-)",
        ";)",
        "^_^",
        "(^-^)",
        "--",
        "---",
        "...",
        ". . .",
        "''",
        "``",
        "\"",
        "'",
        "`",
        "(",
        ")",
        "[",
        "]",
        "{",
        "}",
        "$",
        "US$",
        "#",
        "%",
        "*",
        "\\*",
        "@@",
        "__",
        "=",
        "/",
        "?!",
        "a-b",
        "e-mail",
        "AT&T",
        "S&P-500",
        "'90s",
        "Calif.",
        "Jan.",
        "pt.",
        "co. ltd",
        "file.txt",
        "x.py",
        " ",
        " ",
        " ",
        "  ",
        "\t",
        "\n",
        "\r",
        "\r\n",
        "\x0B",
        "\x0C",
        "\x7F",
        "\0",
        "b",
        "car",
        "Ego",
        "2",
        "0.5",
    ];

    fn text() -> impl Strategy<Value = String> {
        let piece = prop_oneof![
            4 => proptest::sample::select(FRAGMENTS).prop_map(str::to_string),
            2 => proptest::char::range('\0', '\x7F').prop_map(|c| c.to_string()),
            1 => "[A-Za-z0-9]{1,3}",
        ];
        proptest::collection::vec(piece, 0..24).prop_map(|v| v.concat())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        #[test]
        fn ascii_scanner_agrees_with_the_unicode_one(s in text()) {
            prop_assert_eq!(pieces(Alphabet::Ascii, &s), pieces(Alphabet::Unicode, &s));
        }
    }

    #[test]
    fn every_fragment_then_every_character_scans_alike() {
        // Exhaustive over what follows a token, where trailing contexts decide the rule
        // (an abbreviation before a capital letter, an apostrophe before a letter, ...).
        for a in FRAGMENTS {
            for c in '\0'..='\x7F' {
                for s in [format!("{a}{c}"), format!("{a} {c}x"), format!("{c}{a}")] {
                    assert_eq!(
                        pieces(Alphabet::Ascii, &s),
                        pieces(Alphabet::Unicode, &s),
                        "{s:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_sample_answers_scan_alike() {
        // Typical DriveLM answers, where the fast paths are bypassed by punctuation.
        for s in [
            "In this scene, the important objects are <c1,CAM_BACK,1088.3,497.5>, a car.",
            "Yes. The ego vehicle should notice <c3,CAM_FRONT,1043.2,82.2>; it's turning.",
            "Going ahead. The probability is high (about 0.8), e.g. U.S. Route 1.",
        ] {
            assert_eq!(
                pieces(Alphabet::Ascii, s),
                pieces(Alphabet::Unicode, s),
                "{s:?}"
            );
        }
    }
}

#[test]
fn spans_scanned_in_parallel_equal_one_whole_scan() {
    // Long texts of varied lines, cut into spans at different places by each seed; the
    // fragments include rules that look ahead across a line feed ("etc.\nThe").
    let fragments = [
        "The ego vehicle is going straight.",
        "etc.",
        "U.S.",
        "The",
        "cannot",
        "don't",
        "<c1,CAM_FRONT,1088.3,497.5>",
        "(left)",
        "\"go\"",
        "a \u{2013} b",
        "ΣΟΦΟΣ",
        "naïve",
        "car \u{1F697} ahead",
        "1/2",
        "e.g.",
        "Mr.",
        "it's",
        "...",
        " ",
        " ",
        "\n",
        "\n",
        "\r\n",
    ];
    for seed in 1..=12u64 {
        let mut state = seed;
        let mut text = String::new();
        while text.len() < 3 * SPAN + 5000 {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            text.push_str(fragments[(state >> 33) as usize % fragments.len()]);
            text.push(' ');
        }
        for t in [text.clone(), text.replace(|c: char| !c.is_ascii(), "x")] {
            let whole = in_one_piece(&lexer::Text::new(&t));
            assert_eq!(tokenize_lines(&t), whole, "seed {seed}");
        }
    }
}
