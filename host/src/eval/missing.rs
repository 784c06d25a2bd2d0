//! Why a part of the challenge score was not computed, as a typed value: the evaluation
//! produces it, the text table, the JSON report and the HTML report render it, and it is
//! read back from `scores.json` in one place. In JSON it stays the sentence
//! `"part: reason"` the reports have always carried.

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

/// A part of the challenge score.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// Multiple-choice accuracy (tag 0).
    Accuracy,
    /// The judge's mean score (tag 1).
    Chatgpt,
    /// The caption metrics (tag 2).
    Language,
    /// Match F1 and the judge (tag 3).
    Match,
    /// The weighted final score.
    FinalScore,
}

impl Part {
    /// Every part, in report order.
    pub const ALL: [Part; 5] = [
        Part::Accuracy,
        Part::Chatgpt,
        Part::Language,
        Part::Match,
        Part::FinalScore,
    ];

    /// The name used in reports (the JSON keys of the official script).
    pub fn name(self) -> &'static str {
        match self {
            Part::Accuracy => "accuracy",
            Part::Chatgpt => "chatgpt",
            Part::Language => "language",
            Part::Match => "match",
            Part::FinalScore => "final_score",
        }
    }

    fn from_name(s: &str) -> Option<Part> {
        Part::ALL.into_iter().find(|p| p.name() == s)
    }
}

/// Why a part is missing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Reason {
    /// No scored QA carries the part's tag.
    NoScoredAnswers,
    /// The judge gave no score for `failed` of the part's `total` answers.
    JudgeScoresMissing {
        /// Answers without a score.
        failed: usize,
        /// Answers judged.
        total: usize,
    },
    /// The final score needs every part.
    NeedsEveryPart,
    /// A reason this version does not know (read from another version's file).
    Other(String),
}

impl fmt::Display for Reason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Reason::NoScoredAnswers => f.write_str(NO_SCORED),
            Reason::JudgeScoresMissing { failed, total } => {
                write!(f, "{failed} of {total}{JUDGE_MISSING}")
            }
            Reason::NeedsEveryPart => f.write_str(NEEDS_EVERY_PART),
            Reason::Other(s) => f.write_str(s),
        }
    }
}

const NO_SCORED: &str = "no scored answers";
const JUDGE_MISSING: &str = " judge scores missing (see judge_failures)";
const NEEDS_EVERY_PART: &str = "needs every part";

impl Reason {
    fn parse(s: &str) -> Reason {
        match s {
            NO_SCORED => return Reason::NoScoredAnswers,
            NEEDS_EVERY_PART => return Reason::NeedsEveryPart,
            _ => {}
        }
        let judged = s.strip_suffix(JUDGE_MISSING).and_then(|counts| {
            let (failed, total) = counts.split_once(" of ")?;
            Some(Reason::JudgeScoresMissing {
                failed: failed.parse().ok()?,
                total: total.parse().ok()?,
            })
        });
        judged.unwrap_or_else(|| Reason::Other(s.to_string()))
    }
}

/// One missing part and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Missing {
    /// The part.
    pub part: Part,
    /// Why.
    pub reason: Reason,
}

impl Missing {
    /// `part` is missing for `reason`.
    pub fn new(part: Part, reason: Reason) -> Missing {
        Missing { part, reason }
    }
}

impl fmt::Display for Missing {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.part.name(), self.reason)
    }
}

/// Why `part` is missing, when `missing` says.
pub fn reason_of(missing: &[Missing], part: Part) -> Option<&Reason> {
    missing.iter().find(|m| m.part == part).map(|m| &m.reason)
}

impl Serialize for Missing {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Missing {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Missing, D::Error> {
        let s = String::deserialize(d)?;
        let (part, reason) = s
            .split_once(": ")
            .and_then(|(p, r)| Some((Part::from_name(p)?, r)))
            .ok_or_else(|| {
                serde::de::Error::custom(format!(
                    "`{s}`: expected `part: reason` with part one of accuracy, chatgpt, \
                     language, match, final_score"
                ))
            })?;
        Ok(Missing::new(part, Reason::parse(reason)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_reason_reads_back_as_written() {
        let all = [
            Missing::new(Part::Accuracy, Reason::NoScoredAnswers),
            Missing::new(
                Part::Chatgpt,
                Reason::JudgeScoresMissing {
                    failed: 3,
                    total: 120,
                },
            ),
            Missing::new(Part::FinalScore, Reason::NeedsEveryPart),
            Missing::new(Part::Match, Reason::Other("a newer reason".into())),
        ];
        let json = serde_json::to_string(&all).unwrap();
        assert_eq!(
            json,
            r#"["accuracy: no scored answers","chatgpt: 3 of 120 judge scores missing (see judge_failures)","final_score: needs every part","match: a newer reason"]"#
        );
        let back: Vec<Missing> = serde_json::from_str(&json).unwrap();
        assert_eq!(back, all);
        assert!(serde_json::from_str::<Missing>(r#""bleu: no""#).is_err());
    }
}
