//! Reading the judge's score out of its reply.
//!
//! A reply that Python's `float()` accepts is taken as the official script takes it (no
//! clamping). Otherwise the score is looked for in the text ("Score: 62", "62/100",
//! "I would rate it 62 out of 100."): exactly one number must remain once a "/100" or
//! "out of 100" scale is set aside, and it must lie in 0..=100. Anything else is a failure,
//! reported and never counted as 0. Non-finite values (`nan`, `inf`) are failures.

use regex::Regex;
use std::sync::OnceLock;

/// Python's `float(text)` for finite values: surrounding whitespace, a sign, digits with
/// single underscores between them, a fraction, an exponent.
pub fn python_float(text: &str) -> Option<f64> {
    static RE: OnceLock<Regex> = OnceLock::new();
    let re = RE.get_or_init(|| {
        let digits = r"[0-9](?:_?[0-9])*";
        Regex::new(&format!(
            r"^[+-]?(?:{digits}(?:\.(?:{digits})?)?|\.{digits})(?:[eE][+-]?{digits})?$"
        ))
        .expect("valid regex")
    });
    let t = text.trim_matches(crate::eval::ptb::is_py_space);
    if !re.is_match(t) {
        return None;
    }
    t.replace('_', "")
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
}

/// The score in a judge reply.
pub fn parse_score(reply: &str) -> Result<f64, String> {
    if let Some(v) = python_float(reply) {
        return Ok(v);
    }
    static NUM: OnceLock<Regex> = OnceLock::new();
    let num = NUM.get_or_init(|| {
        Regex::new(r"(?i)(/\s*|out\s+of\s+)?([0-9]+(?:\.[0-9]+)?)").expect("valid regex")
    });
    let found: Vec<f64> = num
        .captures_iter(reply)
        .filter(|c| !(c.get(1).is_some() && &c[2] == "100"))
        .filter_map(|c| c[2].parse::<f64>().ok())
        .collect();
    let short: String = reply.chars().take(80).collect();
    match found.as_slice() {
        [v] if (0.0..=100.0).contains(v) => Ok(*v),
        [v] => Err(format!("score {v} outside 0..100 in reply {short:?}")),
        [] => Err(format!("no score in reply {short:?}")),
        _ => Err(format!(
            "several numbers, no single score, in reply {short:?}"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn python_float_forms() {
        for (s, v) in [
            ("62", 62.0),
            (" 78\n", 78.0),
            ("+4.5", 4.5),
            ("1_0", 10.0),
            ("1e1", 10.0),
            (".5", 0.5),
            ("5.", 5.0),
        ] {
            assert_eq!(python_float(s), Some(v), "{s:?}");
        }
        for s in ["", "nan", "inf", "1__0", "_1", "62%", "Score: 3"] {
            assert_eq!(python_float(s), None, "{s:?}");
        }
    }

    #[test]
    fn scores_in_text() {
        assert_eq!(parse_score("Score: 30"), Ok(30.0));
        assert_eq!(parse_score("I would rate your answer as 10."), Ok(10.0));
        assert_eq!(parse_score("62/100"), Ok(62.0));
        assert_eq!(parse_score("62 out of 100"), Ok(62.0));
        assert_eq!(
            parse_score("105"),
            Ok(105.0),
            "a bare number is taken as the script takes it"
        );
        assert!(parse_score("rated 150 points").is_err());
        assert!(parse_score("between 60 and 70").is_err());
        assert!(parse_score("I cannot rate this.").is_err());
    }
}
