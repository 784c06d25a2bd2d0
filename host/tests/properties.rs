//! Invariants of the evaluation's building blocks on generated inputs.

use drivelm::eval::coords::match_result;
use drivelm::eval::judge::{parse_score, python_float};
use drivelm::eval::npmean::{np_mean, pairwise_sum};
use drivelm::eval::ptb::{coco_tokenize, tokenize_lines};
use drivelm::eval::rouge::{lcs, lcs_bits, rouge_l};
use proptest::prelude::*;

/// Text mixing the characters the tokenizer treats specially.
fn tricky_text() -> impl Strategy<Value = String> {
    let pieces = prop::sample::select(vec![
        "the",
        "U.S.",
        "etc.",
        "Mr.",
        "'s",
        "n't",
        "cannot",
        "(",
        ")",
        "[",
        "{",
        "<b>",
        "<",
        ">",
        "&amp;",
        "$",
        "5",
        "3.5",
        "1/2",
        "-",
        "--",
        "...",
        ". .",
        ".",
        "?",
        "!",
        ",",
        ";",
        ":",
        "'",
        "\"",
        "`",
        "\u{2019}",
        "\u{201C}",
        "\u{2013}",
        "\u{2026}",
        "\u{A0}",
        " ",
        "  ",
        "\t",
        "caf\u{E9}",
        "\u{1F697}",
        "\u{AD}",
        "\u{200B}",
        "\u{7F}",
        "\u{0}",
        "x@y.com",
        "http://a.b/c",
        "C++",
        ":)",
        "<c1,CAM_BACK,1088.3,497.5>",
        "_UNK",
        "\u{3A3}",
    ]);
    prop::collection::vec(pieces, 0..24).prop_map(|v| v.concat())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn tokenizer_never_panics_and_tokens_hold_no_separators(s in tricky_text(), any in "\\PC{0,40}") {
        for text in [s.as_str(), any.as_str()] {
            let lines = tokenize_lines(text);
            prop_assert!(!lines.is_empty());
            for line in &lines {
                prop_assert!(!line.contains('\n'));
                prop_assert!(!line.starts_with(' ') && !line.ends_with(' ') && !line.contains("  "), "{line:?}");
            }
        }
    }

    #[test]
    fn one_caption_per_line_without_extra_line_breaks(caps in prop::collection::vec(tricky_text(), 1..8)) {
        let caps: Vec<String> = caps.into_iter().map(|c| c.replace(['\r', '\u{B}', '\u{C}', '\u{2028}', '\u{2029}', '\u{85}'], " ")).collect();
        let (out, lines) = coco_tokenize(&caps).unwrap();
        prop_assert_eq!(out.len(), caps.len());
        prop_assert_eq!(lines, caps.len());
    }

    #[test]
    fn match_f1_is_bounded_and_self_match_is_perfect(
        pts in prop::collection::vec((0u32..2000, 0u32..1000), 0..6),
        noise in prop::collection::vec((0u32..2000, 0u32..1000), 0..6),
    ) {
        let text = |p: &[(u32, u32)]| p.iter().map(|(x, y)| format!("<c,CAM,{x}.5,{y}.0>")).collect::<Vec<_>>().join(" ");
        let gt = text(&pts);
        let r = match_result(&text(&noise), &gt).unwrap();
        prop_assert!((0.0..1.0).contains(&r.f1));
        prop_assert!(r.matched.len() <= pts.len().min(noise.len()));
        let me = match_result(&gt, &gt).unwrap();
        prop_assert_eq!(me.matched.len(), pts.len());
        if !pts.is_empty() {
            prop_assert!(me.f1 > 0.999_999);
        }
    }

    #[test]
    fn pairwise_sum_stays_close_to_the_plain_sum(v in prop::collection::vec(0.0f64..1e6, 0..600)) {
        let plain: f64 = v.iter().sum();
        let pw = pairwise_sum(&v);
        prop_assert!((pw - plain).abs() <= 1e-9 * plain.max(1.0));
        if v.len() < 8 {
            prop_assert_eq!(pw.to_bits(), v.iter().fold(0.0, |a, b| a + b).to_bits());
        }
        if !v.is_empty() {
            prop_assert_eq!(np_mean(&v), pw / v.len() as f64);
        }
    }

    #[test]
    fn rouge_is_a_bounded_f_measure(a in prop::collection::vec(0u32..6, 0..40), b in prop::collection::vec(0u32..6, 0..40)) {
        prop_assert_eq!(lcs_bits(&a, &b), lcs(&a, &b));
        let words = |v: &[u32]| v.iter().map(|x| format!("w{x}")).collect::<Vec<_>>().join(" ");
        let f = rouge_l(&words(&a), &[words(&b).as_str()]);
        prop_assert!((0.0..=1.0 + 1e-12).contains(&f), "{f}");
        prop_assert!((rouge_l(&words(&a), &[words(&a).as_str()]) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn scores_read_back_exactly(x in 0.0f64..100.0) {
        let text = format!("{x:?}");
        prop_assert_eq!(python_float(&text), Some(x));
        prop_assert_eq!(parse_score(&format!("  {text}\n")), Ok(x));
    }
}
