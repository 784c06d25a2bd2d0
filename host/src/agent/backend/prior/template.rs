//! Question templates and answer templates of the `prior` backend.
//!
//! A question's template replaces its object references by numbered slots, so that the
//! same question about different objects counts as one: each distinct c-tag becomes
//! `<C1>`, `<C2>`, ... and each known object description (a training `Visual_description`
//! such as "blue car", matched case-insensitively on word boundaries, longest first)
//! becomes `<D1>`, `<D2>`, ..., both numbered in order of first appearance.
//!
//! An answer's template uses the question's slots: its c-tags and descriptions that the
//! question also names become the same `<Ck>` / `<Dk>` (`<Dk^>` where the answer writes the
//! description capitalised); c-tags the question does not name become free slots `<F1>`,
//! `<F2>`, ... (filled from the context's c-tags when the answer is rendered). Slot markers
//! use `<` and `>`, which neither DriveLM's questions nor its answers contain otherwise.

use aho_corasick::{AhoCorasick, MatchKind};
use std::fmt::Write;

/// Object descriptions known from training, matched in questions and answers.
#[derive(Debug, Clone)]
pub struct Lexicon {
    words: Vec<String>,
    matcher: AhoCorasick,
}

impl Lexicon {
    /// A lexicon of lower-case descriptions (duplicates and empty ones are dropped).
    pub fn new(mut words: Vec<String>) -> anyhow::Result<Lexicon> {
        words.retain(|w| !w.is_empty());
        words.sort();
        words.dedup();
        let matcher = AhoCorasick::builder()
            .ascii_case_insensitive(true)
            .match_kind(MatchKind::LeftmostLongest)
            .build(&words)
            .map_err(|e| anyhow::anyhow!("description lexicon: {e}"))?;
        Ok(Lexicon { words, matcher })
    }

    /// The descriptions, sorted.
    pub fn words(&self) -> &[String] {
        &self.words
    }

    /// Descriptions in `text` on word boundaries: (start, end) byte ranges, in order.
    fn find(&self, text: &str) -> Vec<(usize, usize)> {
        let b = text.as_bytes();
        let word = |i: usize| b.get(i).is_some_and(|c| c.is_ascii_alphanumeric());
        self.matcher
            .find_iter(text)
            .filter(|m| (m.start() == 0 || !word(m.start() - 1)) && !word(m.end()))
            .map(|m| (m.start(), m.end()))
            .collect()
    }
}

/// The description training data gives an object: its `Visual_description` lower-cased,
/// without the final period ("Blue car." -> "blue car").
pub fn description_key(visual: &str) -> String {
    visual.trim().trim_end_matches('.').trim().to_lowercase()
}

/// The slots of a question: its c-tags and descriptions in order of first appearance.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Slots {
    /// c-tags, `<C1>` first.
    pub tags: Vec<String>,
    /// Descriptions as the question writes them, `<D1>` first.
    pub descriptions: Vec<String>,
}

/// One object reference found in a text.
enum Found {
    Tag(usize, usize),
    Description(usize, usize),
}

fn references(text: &str, lexicon: &Lexicon) -> Vec<Found> {
    // Malformed c-tags are left as text here: the graph builder reports them.
    let tags = crate::agent::ctag::find(text).unwrap_or_default();
    let mut out: Vec<Found> = tags
        .iter()
        .map(|t| Found::Tag(t.offset, t.offset + t.text.len()))
        .collect();
    // A description inside a c-tag cannot occur (c-tags hold no spaces or lower case),
    // but keep the two kinds from overlapping regardless.
    for (s, e) in lexicon.find(text) {
        if !tags
            .iter()
            .any(|t| s < t.offset + t.text.len() && t.offset < e)
        {
            out.push(Found::Description(s, e));
        }
    }
    out.sort_by_key(|f| match f {
        Found::Tag(s, _) | Found::Description(s, _) => *s,
    });
    out
}

/// The template of a question and its slots.
pub fn question_template(question: &str, lexicon: &Lexicon) -> (String, Slots) {
    let mut slots = Slots::default();
    let mut out = String::with_capacity(question.len());
    let mut last = 0;
    for f in references(question, lexicon) {
        let (s, e) = match f {
            Found::Tag(s, e) | Found::Description(s, e) => (s, e),
        };
        out.push_str(&question[last..s]);
        let piece = &question[s..e];
        match f {
            Found::Tag(..) => {
                let k = index_of(&mut slots.tags, piece, |a, b| a == b);
                let _ = write!(out, "<C{k}>");
            }
            Found::Description(..) => {
                let k = index_of(&mut slots.descriptions, piece, |a, b| {
                    a.eq_ignore_ascii_case(b)
                });
                let _ = write!(out, "<D{k}>");
            }
        }
        last = e;
    }
    out.push_str(&question[last..]);
    (out, slots)
}

/// 1-based position of `x` in `list`, appended when absent.
fn index_of(list: &mut Vec<String>, x: &str, same: impl Fn(&str, &str) -> bool) -> usize {
    match list.iter().position(|y| same(y, x)) {
        Some(i) => i + 1,
        None => {
            list.push(x.to_string());
            list.len()
        }
    }
}

/// The template of an answer to a question with `slots`.
pub fn answer_template(answer: &str, slots: &Slots, lexicon: &Lexicon) -> String {
    let mut free: Vec<String> = Vec::new();
    let mut out = String::with_capacity(answer.len());
    let mut last = 0;
    for f in references(answer, lexicon) {
        let (s, e) = match f {
            Found::Tag(s, e) | Found::Description(s, e) => (s, e),
        };
        let piece = &answer[s..e];
        let marker = match f {
            Found::Tag(..) => match slots.tags.iter().position(|t| t == piece) {
                Some(i) => format!("<C{}>", i + 1),
                None => format!("<F{}>", index_of(&mut free, piece, |a, b| a == b)),
            },
            Found::Description(..) => match slots
                .descriptions
                .iter()
                .position(|d| d.eq_ignore_ascii_case(piece))
            {
                Some(i) => {
                    let capital = piece.starts_with(|c: char| c.is_ascii_uppercase());
                    format!("<D{}{}>", i + 1, if capital { "^" } else { "" })
                }
                None => continue,
            },
        };
        out.push_str(&answer[last..s]);
        out.push_str(&marker);
        last = e;
    }
    out.push_str(&answer[last..]);
    out
}

/// How many free slots an answer template has (its largest `<Fk>`).
pub fn free_slots(template: &str) -> usize {
    let mut most = 0;
    let mut rest = template;
    while let Some(at) = rest.find("<F") {
        let digits: String = rest[at + 2..]
            .chars()
            .take_while(char::is_ascii_digit)
            .collect();
        if let (Ok(k), true) = (
            digits.parse::<usize>(),
            rest[at + 2 + digits.len()..].starts_with('>'),
        ) {
            most = most.max(k);
        }
        rest = &rest[at + 2..];
    }
    most
}

/// Renders an answer template with the question's slots and `free` c-tags; `None` when a
/// slot it uses has no value.
pub fn render(template: &str, slots: &Slots, free: &[&str]) -> Option<String> {
    let mut out = String::with_capacity(template.len() + 32);
    let mut rest = template;
    while let Some(at) = rest.find('<') {
        out.push_str(&rest[..at]);
        let tail = &rest[at..];
        let Some(end) = tail.find('>') else {
            out.push_str(tail);
            return Some(out);
        };
        let marker = &tail[1..end];
        let value = slot_value(marker, slots, free);
        match value {
            Some(Ok(v)) => out.push_str(&v),
            Some(Err(())) => return None,
            // Not a slot marker: literal text.
            None => out.push_str(&tail[..=end]),
        }
        rest = &tail[end + 1..];
    }
    out.push_str(rest);
    Some(out)
}

/// The value of slot `marker` (`C2`, `D1^`, `F3`): `None` when it is not a slot marker,
/// `Some(Err)` when the slot has no value.
fn slot_value(marker: &str, slots: &Slots, free: &[&str]) -> Option<Result<String, ()>> {
    let (kind, rest) = marker.split_at_checked(1)?;
    let (digits, capital) = match rest.strip_suffix('^') {
        Some(d) => (d, true),
        None => (rest, false),
    };
    let k: usize = digits.parse().ok().filter(|k| *k >= 1)?;
    let got = match (kind, capital) {
        ("C", false) => slots.tags.get(k - 1).cloned(),
        ("F", false) => free.get(k - 1).map(|s| s.to_string()),
        ("D", _) => slots.descriptions.get(k - 1).map(|d| {
            if capital {
                capitalise(d)
            } else {
                d.to_lowercase()
            }
        }),
        _ => return None,
    };
    Some(got.ok_or(()))
}

fn capitalise(s: &str) -> String {
    let lower = s.to_lowercase();
    let mut c = lower.chars();
    match c.next() {
        Some(f) => f.to_uppercase().chain(c).collect(),
        None => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lex() -> Lexicon {
        Lexicon::new(vec!["blue car".into(), "car".into(), "grey car".into()]).unwrap()
    }

    #[test]
    fn question_and_answer_templates_round_trip() {
        let l = lex();
        let q = "Where is the blue car that is to the front left of the ego vehicle going?";
        let (t, s) = question_template(q, &l);
        assert_eq!(
            t,
            "Where is the <D1> that is to the front left of the ego vehicle going?"
        );
        assert_eq!(s.descriptions, vec!["blue car"]);
        let a = answer_template("The blue car is going straight. Blue car.", &s, &l);
        assert_eq!(a, "The <D1> is going straight. <D1^>.");
        let (_, s2) = question_template(
            "Where is the grey car that is to the front left of the ego vehicle going?",
            &l,
        );
        assert_eq!(
            render(&a, &s2, &[]).unwrap(),
            "The grey car is going straight. Grey car."
        );
    }

    #[test]
    fn c_tags_and_free_slots() {
        let l = lex();
        let q = "Would <c1,CAM_FRONT,86.0,131.0> be in the moving direction of <c2,CAM_FRONT,58.0,155.3>?";
        let (t, s) = question_template(q, &l);
        assert_eq!(t, "Would <C1> be in the moving direction of <C2>?");
        let a = answer_template(
            "<c2,CAM_FRONT,58.0,155.3>, <c9,CAM_FRONT,1.0,2.0>, <c9,CAM_FRONT,1.0,2.0>.",
            &s,
            &l,
        );
        assert_eq!(a, "<C2>, <F1>, <F1>.");
        assert_eq!(free_slots(&a), 1);
        assert_eq!(render(&a, &s, &[]), None);
        assert_eq!(
            render(&a, &s, &["<c5,CAM_FRONT,3.0,4.0>"]).unwrap(),
            "<c2,CAM_FRONT,58.0,155.3>, <c5,CAM_FRONT,3.0,4.0>, <c5,CAM_FRONT,3.0,4.0>."
        );
        // A description inside a word is not one ("scar"), nor is an unknown marker a slot.
        let (t, _) = question_template("A scar on <x>?", &l);
        assert_eq!(t, "A scar on <x>?");
        assert_eq!(render("<x> <C9>", &s, &[]), None);
        assert_eq!(render("<x>", &s, &[]).unwrap(), "<x>");
    }
}
