//! Coordinates in answers and the match score of the challenge: numbers are the regex
//! `\d+\.\d+` (Unicode digits, no sign) read as floats and taken in pairs; each predicted
//! pair is matched greedily to the nearest remaining ground-truth pair by L1 distance, and
//! a match needs a distance below 16 pixels.

use regex::Regex;
use std::sync::OnceLock;

/// Strict upper bound of the L1 distance of a match, pixels.
pub const MATCH_THRESHOLD: f64 = 16.0;

/// A coordinate pair.
pub type Pair = [f64; 2];

fn number_regex() -> &'static Regex {
    static RE: OnceLock<Regex> = OnceLock::new();
    RE.get_or_init(|| Regex::new(r"\d+\.\d+").expect("valid regex"))
}

/// Value of a Unicode decimal digit: digits come in runs of ten consecutive code points,
/// zero first, so the value is the distance from the run's zero.
fn digit_value(c: char) -> u32 {
    if c.is_ascii_digit() {
        return c as u32 - '0' as u32;
    }
    static ONE: OnceLock<Regex> = OnceLock::new();
    let one = ONE.get_or_init(|| Regex::new(r"^\d$").expect("valid regex"));
    let mut buf = [0u8; 4];
    let mut start = c as u32;
    while let Some(p) = start.checked_sub(1).and_then(char::from_u32) {
        if !one.is_match(p.encode_utf8(&mut buf)) {
            break;
        }
        start -= 1;
    }
    (c as u32 - start) % 10
}

/// The numbers of `text` as Python's `float` reads each `\d+\.\d+` match.
pub fn numbers(text: &str) -> Vec<f64> {
    if text.is_ascii() {
        return ascii_numbers(text);
    }
    number_regex()
        .find_iter(text)
        .map(|m| {
            let s = m.as_str();
            let ascii: String = if s.is_ascii() {
                s.to_string()
            } else {
                s.chars()
                    .map(|c| {
                        if c == '.' {
                            '.'
                        } else {
                            char::from_digit(digit_value(c), 10).unwrap_or('0')
                        }
                    })
                    .collect()
            };
            // `\d+\.\d+` is always a valid float literal.
            ascii.parse::<f64>().unwrap_or(f64::NAN)
        })
        .collect()
}

/// `\d+\.\d+` over ASCII text, without the regex engine. Every match holds a period with
/// digits on both sides, and the leftmost match is the one around the first such period:
/// so the search jumps from period to period, the digits before one reaching back no
/// further than the end of the previous match (the regex resumes its search there).
fn ascii_numbers(text: &str) -> Vec<f64> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut from = 0;
    let mut search = 0;
    while let Some(k) = memchr::memchr(b'.', &b[search..]) {
        let dot = search + k;
        let start = dot
            - b[from..dot]
                .iter()
                .rev()
                .take_while(|c| c.is_ascii_digit())
                .count();
        let after = b[dot + 1..]
            .iter()
            .take_while(|c| c.is_ascii_digit())
            .count();
        if start < dot && after > 0 {
            let end = dot + 1 + after;
            out.push(text[start..end].parse::<f64>().unwrap_or(f64::NAN));
            from = end;
            search = end;
        } else {
            search = dot + 1;
        }
    }
    out
}

/// An odd count of numbers where pairs are required.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{count} coordinate numbers, an odd count (they are read in x, y pairs)")]
pub struct OddCoordinates {
    /// How many numbers there were.
    pub count: usize,
}

/// The pairs of `text`; an odd count is an error (the reference's reshape fails).
pub fn pairs(text: &str) -> Result<Vec<Pair>, OddCoordinates> {
    let n = numbers(text);
    if !n.len().is_multiple_of(2) {
        return Err(OddCoordinates { count: n.len() });
    }
    Ok(n.chunks_exact(2).map(|p| [p[0], p[1]]).collect())
}

/// The pairs of a prediction: an odd count drops the last number.
pub fn predicted_pairs(text: &str) -> Vec<Pair> {
    numbers(text)
        .chunks_exact(2)
        .map(|p| [p[0], p[1]])
        .collect()
}

/// The result of matching a prediction's coordinates to the ground truth's.
#[derive(Debug, Clone, PartialEq)]
pub struct MatchResult {
    /// Ground-truth pairs matched, in the order they were matched.
    pub matched: Vec<Pair>,
    /// F1 of the matching (with the reference's 1e-8 epsilons), in `[0, 1)`.
    pub f1: f64,
}

/// Greedy nearest matching of `answer`'s pairs to `gt`'s (`match_result`).
pub fn match_result(answer: &str, gt: &str) -> Result<MatchResult, OddCoordinates> {
    let predicted = predicted_pairs(answer);
    let mut remaining = pairs(gt)?;
    let length = remaining.len();
    let mut matched = Vec::new();
    let (mut tp, mut fp) = (0usize, 0usize);
    for p in &predicted {
        let mut closest = f64::INFINITY;
        let mut closest_id = None;
        for (i, g) in remaining.iter().enumerate() {
            let d = (p[0] - g[0]).abs() + (p[1] - g[1]).abs();
            if d < closest {
                closest = d;
                closest_id = Some(i);
            }
        }
        match closest_id {
            Some(i) if closest < MATCH_THRESHOLD => {
                tp += 1;
                matched.push(remaining.remove(i));
            }
            _ => fp += 1,
        }
    }
    let fn_ = length - tp;
    let precision = tp as f64 / ((tp + fp) as f64 + 1e-8);
    let recall = tp as f64 / ((tp + fn_) as f64 + 1e-8);
    let f1 = 2.0 * precision * recall / (precision + recall + 1e-8);
    Ok(MatchResult { matched, f1 })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_unsigned_decimals() {
        assert_eq!(
            numbers("<c1,CAM_BACK,1088.3,497.5> and -3.5, 7, 0.25"),
            [1088.3, 497.5, 3.5, 0.25]
        );
        // Arabic-Indic digits are digits to Python's `\d` and `float`.
        assert_eq!(numbers("\u{661}\u{662}.\u{665}"), [12.5]);
        assert_eq!(pairs("1.0 2.0 3.0"), Err(OddCoordinates { count: 3 }));
        assert_eq!(predicted_pairs("1.0 2.0 3.0"), [[1.0, 2.0]]);
    }

    #[test]
    fn the_ascii_scanner_agrees_with_the_regex() {
        let re = number_regex();
        for t in [
            "1.2.3.4",
            "12..5",
            ".5 5. 5.5",
            "a1.0b22.75c",
            "1.2,3.4",
            "<c1,CAM_BACK,1088.3,497.5>",
            "007.10 and 3",
            "9",
            "",
            "1.",
            "x.1",
            "1.2.",
            "123456789012345678901234567890.5",
        ] {
            let via_regex: Vec<f64> = re
                .find_iter(t)
                .map(|m| m.as_str().parse().unwrap())
                .collect();
            assert_eq!(ascii_numbers(t), via_regex, "{t:?}");
        }
    }

    proptest::proptest! {
        #[test]
        fn the_ascii_scanner_agrees_with_the_regex_on_any_text(t in "[0-9.a ,]{0,24}") {
            let via_regex: Vec<f64> = number_regex()
                .find_iter(&t)
                .map(|m| m.as_str().parse().unwrap())
                .collect();
            proptest::prop_assert_eq!(ascii_numbers(&t), via_regex, "{:?}", t);
        }
    }

    #[test]
    fn greedy_nearest_match_with_strict_threshold() {
        let gt = "<c1,CAM_FRONT,100.0,100.0> <c2,CAM_FRONT,110.0,100.0>";
        // The first prediction takes c2 (closer), the second then takes c1.
        let r = match_result("108.0,100.0 then 100.0,101.0", gt).unwrap();
        assert_eq!(r.matched, [[110.0, 100.0], [100.0, 100.0]]);
        let p = 2.0 / (2.0 + 1e-8);
        assert_eq!(r.f1, 2.0 * p * p / (p + p + 1e-8));
        // Distance exactly 16 is not a match.
        let r = match_result("116.0,100.0", "100.0,100.0").unwrap();
        assert!(r.matched.is_empty());
        assert_eq!(r.f1, 0.0);
        assert_eq!(match_result("no numbers", "").unwrap().f1, 0.0);
    }
}
