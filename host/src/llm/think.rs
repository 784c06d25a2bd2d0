//! Removing the reasoning blocks (`<think>...</think>`) that reasoning models put before
//! their answer, exactly as the official DriveLM `challenge/gpt_eval.py` does:
//!
//! ```python
//! if "<think>" in text:
//!     text = re.sub(r"<think>[\s\S]*?</think>\s*", "", text).strip()
//! ```
//!
//! A text without `<think>` is returned unchanged (not even stripped), and an unclosed
//! block is kept, as the regex does not match it.

use crate::eval::ptb::is_py_space;
use std::borrow::Cow;

const OPEN: &str = "<think>";
const CLOSE: &str = "</think>";

/// `text` without its reasoning blocks, as the official script computes it.
pub fn strip_think(text: &str) -> Cow<'_, str> {
    if !text.contains(OPEN) {
        return Cow::Borrowed(text);
    }
    // The scan below is the regex's leftmost-first search written out: a match starts at
    // the first `<think>` that has a `</think>` after it (if the first one has none, no
    // later one has), ends at the first such `</think>` (the lazy `[\s\S]*?`), then takes
    // every whitespace character after it (the greedy `\s*`; Python's `\s` on `str` is
    // `str.isspace()`, which `is_py_space` implements), and the search resumes there.
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(open) = rest.find(OPEN) {
        let after_open = &rest[open + OPEN.len()..];
        let Some(close) = after_open.find(CLOSE) else {
            break;
        };
        out.push_str(&rest[..open]);
        rest = after_open[close + CLOSE.len()..].trim_start_matches(is_py_space);
    }
    out.push_str(rest);
    Cow::Owned(out.trim_matches(is_py_space).to_string())
}

#[cfg(test)]
mod tests {
    use super::strip_think;

    /// Expected values computed with CPython 3 running the official two lines.
    #[test]
    fn matches_the_official_script() {
        for (input, want) in [
            ("62", "62"),
            ("  62\n", "  62\n"),
            ("<think>Between 60 and 70.</think>\n\n62", "62"),
            ("<think>a</think>62<think>b</think>", "62"),
            ("x <think>a</think> y", "x y"),
            ("x<think>a</think>\u{a0}\u{1f} y ", "xy"),
            ("<think>a<think>b</think>c</think>d", "c</think>d"),
            ("<think>unclosed 5 and 7", "<think>unclosed 5 and 7"),
            (" <think>unclosed\n", "<think>unclosed"),
            ("</think><think>a</think>", "</think>"),
            ("<think></think>", ""),
            ("<THINK>a</THINK>1", "<THINK>a</THINK>1"),
            ("é<think>\u{3000}</think>\u{2029}ü", "éü"),
        ] {
            assert_eq!(strip_think(input), want, "{input:?}");
        }
    }
}
