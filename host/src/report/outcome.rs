//! How one QA of a record came out: answered exactly as the ground truth (the summary's
//! `exact`), answered otherwise, or an error item instead of an answer.

use crate::agent::record::{ErrorKind, QaError, QaRecord};

/// A QA's outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome<'a> {
    /// The answer equals the ground truth byte for byte.
    Exact,
    /// Answered, not exactly.
    Mismatch,
    /// No answer: the error item.
    Error(&'a QaError),
    /// Neither answer nor error item (a record this version would not write).
    Missing,
}

impl<'a> Outcome<'a> {
    /// The outcome of `q`.
    pub fn of(q: &'a QaRecord) -> Outcome<'a> {
        match (&q.answer, &q.error) {
            (Some(a), _) if **a == *q.truth => Outcome::Exact,
            (Some(_), _) => Outcome::Mismatch,
            (None, Some(e)) => Outcome::Error(e),
            (None, None) => Outcome::Missing,
        }
    }

    /// CSS class: `ok`, `wrong` or `err`.
    pub fn class(&self) -> &'static str {
        match self {
            Outcome::Exact => "ok",
            Outcome::Mismatch => "wrong",
            Outcome::Error(_) | Outcome::Missing => "err",
        }
    }

    /// A short mark that reads without colour.
    pub fn mark(&self) -> &'static str {
        match self {
            Outcome::Exact => "\u{2713} exact",
            Outcome::Mismatch => "\u{2717} mismatch",
            Outcome::Error(e) if e.kind == ErrorKind::Backend => "\u{26a0} backend error",
            Outcome::Error(_) => "\u{26a0} not asked",
            Outcome::Missing => "\u{26a0} no answer, no error item",
        }
    }
}
