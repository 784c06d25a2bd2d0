//! The tokenisation of the COCO caption evaluator: Stanford's PTBTokenizer 3.4.1 run as
//! `java edu.stanford.nlp.process.PTBTokenizer -preserveLines -lowerCase` over all captions
//! of one side (one caption per line), then the evaluator's punctuation filter.
//!
//! Reimplemented here so that no Java is needed; `tests` and the conformance script check
//! it against the real jar, token for token.

mod automata;
mod lexer;
mod patterns;
mod rules;

pub use automata::Alphabet;
pub use lexer::{prepare, scan, scan_in, scan_with, Piece, Text};
use rayon::prelude::*;

/// Tokens the caption evaluator drops after tokenising (compared with the lower-cased
/// tokens, so the upper-case bracket names never match: `-lrb-` stays).
/// Source: pycocoevalcap 1.2 `tokenizer/ptbtokenizer.py`.
pub const PUNCTUATIONS: [&str; 17] = [
    "''", "'", "``", "`", "-LRB-", "-RRB-", "-LCB-", "-RCB-", ".", "?", "!", ",", ":", "-", "--",
    "...", ";",
];

/// Texts are scanned in spans of about this many bytes in parallel.
const SPAN: usize = 16 << 10;

/// Lines printed by the tokenizer for `text`: tokens lower-cased (Java
/// `toLowerCase(Locale.ENGLISH)`) and joined by single spaces, one line per line break.
///
/// Long texts are cut after line feeds into spans scanned in parallel, each seeing the
/// whole text (rules look ahead past line feeds). A span's scan equals the whole scan's
/// when a token of the whole scan starts where the span starts; that holds for the first
/// span, and for the next whenever a span's last token ends exactly at its end, which is
/// checked: when it fails (a token runs across the cut) the text is scanned in one piece.
pub fn tokenize_lines(text: &str) -> Vec<String> {
    let t = lexer::Text::new(text);
    let mut bounds = vec![0];
    let bytes = t.bytes();
    while let Some(&last) = bounds.last() {
        let from = last + SPAN;
        match bytes
            .get(from..)
            .and_then(|b| b.iter().position(|&c| c == b'\n'))
        {
            Some(k) if from + k + 1 < bytes.len() => bounds.push(from + k + 1),
            _ => break,
        }
    }
    bounds.push(t.len());
    if bounds.len() > 2 {
        let spans: Vec<(Vec<String>, usize)> = bounds
            .par_windows(2)
            .map(|w| {
                let mut lines = vec![String::new()];
                let end = t.scan_span(w[0], w[1], |p| push_piece(&mut lines, p));
                (lines, end)
            })
            .collect();
        if spans
            .iter()
            .zip(bounds.windows(2))
            .all(|((_, end), w)| *end == w[1])
        {
            let mut spans = spans.into_iter().map(|(lines, _)| lines);
            let mut lines = spans.next().unwrap_or_default();
            for span in spans {
                let mut span = span.into_iter();
                match (lines.last_mut(), span.next()) {
                    (Some(last), Some(first)) => join_line(last, &first),
                    (None, Some(first)) => lines.push(first),
                    (_, None) => {}
                }
                lines.extend(span);
            }
            return lines;
        }
    }
    in_one_piece(&t)
}

/// The lines of a whole scan of `t`.
fn in_one_piece(t: &lexer::Text<'_>) -> Vec<String> {
    let mut lines = vec![String::new()];
    t.scan_span(0, t.len(), |p| push_piece(&mut lines, p));
    lines
}

/// Appends the words of `more` to `line`, as if they had been scanned onto it.
fn join_line(line: &mut String, more: &str) {
    if !line.is_empty() && !more.is_empty() {
        line.push(' ');
    }
    line.push_str(more);
}

/// Adds one scanned piece to the output lines.
fn push_piece(lines: &mut Vec<String>, piece: Piece<'_>) {
    match piece {
        Piece::Newline => lines.push(String::new()),
        Piece::Word(w) => {
            if let Some(line) = lines.last_mut() {
                if !line.is_empty() {
                    line.push(' ');
                }
                if w.is_ascii() {
                    let at = line.len();
                    line.push_str(&w);
                    line[at..].make_ascii_lowercase();
                } else {
                    line.push_str(&java_lowercase(&w));
                }
            }
        }
    }
}

/// Java's `String.toLowerCase(Locale.ENGLISH)`: as Rust's `to_lowercase`, except that Java
/// decides the final form of capital sigma within word boundaries (so "ΣΟΦΟΣ5x" keeps σ,
/// since a cased letter follows in the same word), where Rust looks only at the next
/// cased or case-ignorable characters. Words are approximated as runs of alphanumerics.
pub fn java_lowercase(s: &str) -> String {
    if !s.contains('\u{3A3}') {
        return s.to_lowercase();
    }
    let chars: Vec<char> = s.chars().collect();
    let cased = |c: char| c.is_lowercase() || c.is_uppercase();
    let mut out = String::with_capacity(s.len());
    for (i, &c) in chars.iter().enumerate() {
        if c != '\u{3A3}' {
            out.extend(c.to_lowercase());
            continue;
        }
        let before = chars[..i]
            .iter()
            .rev()
            .take_while(|c| c.is_alphanumeric())
            .any(|&c| cased(c));
        let after = chars[i + 1..]
            .iter()
            .take_while(|c| c.is_alphanumeric())
            .any(|&c| cased(c));
        out.push(if before && !after {
            '\u{3C2}'
        } else {
            '\u{3C3}'
        });
    }
    out
}

/// Python's `str.isspace` (what `split()` and `rstrip()` without arguments use).
pub fn is_py_space(c: char) -> bool {
    matches!(
        c,
        '\t' | '\n'
            | '\x0B'
            | '\x0C'
            | '\r'
            | '\x1C'..='\x1F'
            | ' '
            | '\u{85}'
            | '\u{A0}'
            | '\u{1680}'
            | '\u{2000}'..='\u{200A}'
            | '\u{2028}'
            | '\u{2029}'
            | '\u{202F}'
            | '\u{205F}'
            | '\u{3000}'
    )
}

/// Python's `s.split()`: runs of whitespace separate words, no empty words.
pub fn py_split(s: &str) -> impl Iterator<Item = &str> {
    s.split(is_py_space).filter(|w| !w.is_empty())
}

/// Whether the evaluator drops `w` (a member of [`PUNCTUATIONS`]).
pub fn is_dropped(w: &str) -> bool {
    matches!(
        w,
        "''" | "'"
            | "``"
            | "`"
            | "-LRB-"
            | "-RRB-"
            | "-LCB-"
            | "-RCB-"
            | "."
            | "?"
            | "!"
            | ","
            | ":"
            | "-"
            | "--"
            | "..."
            | ";"
    )
}

/// The evaluator's filter on one output line: `' '.join(w for w in line.rstrip().split(' ')
/// if w not in PUNCTUATIONS)`.
pub fn filter_line(line: &str) -> String {
    let mut out = String::with_capacity(line.len());
    let mut first = true;
    for w in line.trim_end_matches(is_py_space).split(' ') {
        if !is_dropped(w) {
            if !first {
                out.push(' ');
            }
            out.push_str(w);
            first = false;
        }
    }
    out
}

/// Tokenises captions as the evaluator does: each caption's own `\n` become spaces, the
/// captions are joined by `\n`, tokenised in one run, and line `i` of the output is caption
/// `i` (so a caption holding another line break, such as `\r` or U+2028, shifts the ones
/// after it, exactly as in the reference). Returns the captions, and how many lines the
/// run produced (more than the captions when such a break occurred).
pub fn coco_tokenize<S: AsRef<str>>(captions: &[S]) -> Result<(Vec<String>, usize), String> {
    let mut joined = String::with_capacity(captions.iter().map(|c| c.as_ref().len() + 1).sum());
    for (i, c) in captions.iter().enumerate() {
        if i > 0 {
            joined.push('\n');
        }
        for (k, part) in c.as_ref().split('\n').enumerate() {
            if k > 0 {
                joined.push(' ');
            }
            joined.push_str(part);
        }
    }
    let lines = tokenize_lines(&joined);
    if lines.len() < captions.len() {
        return Err(format!(
            "tokenising {} captions gave only {} lines (a caption ends with a carriage \
             return, which joins it with the next line break; the reference fails here too)",
            captions.len(),
            lines.len()
        ));
    }
    let n = lines.len();
    Ok((
        lines[..captions.len()]
            .par_iter()
            .map(|l| filter_line(l))
            .collect(),
        n,
    ))
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod filter_tests {
    use super::*;

    #[test]
    fn the_drop_test_is_the_list() {
        for p in PUNCTUATIONS {
            assert!(is_dropped(p));
        }
        for w in ["-lrb-", "a", "", "..", "'s", "n't"] {
            assert!(!is_dropped(w), "{w:?}");
        }
        assert_eq!(filter_line(""), "");
        assert_eq!(filter_line("a , b"), "a b");
    }
}
