//! What the report reads from `scores.json` (written by `drivelm agent`, see
//! [`crate::agent::job::Scores`]): the run's summary as it is, and of the `drivelm eval`
//! report only the challenge figures the page shows. The figures are read, never
//! recomputed, so the page shows exactly what the run scored.

use crate::agent::rundir::RunConfig;
use crate::agent::summary::RunSummary;
use crate::eval::missing::{reason_of, Missing, Part};
use serde::Deserialize;
use std::path::Path;

/// The parts of `scores.json` the report shows.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ScoresFile {
    /// The run's settings as the scores were computed with.
    pub run: RunConfig,
    /// The run's figures.
    pub summary: RunSummary,
    /// The challenge evaluation, when the questions carried challenge tags.
    #[serde(default)]
    pub challenge: Option<EvalView>,
}

/// The `drivelm eval` report, as far as the page shows it.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct EvalView {
    /// The judge used.
    #[serde(default)]
    pub judge: String,
    /// The challenge figures.
    pub challenge: ChallengeView,
}

/// QAs with one challenge tag, and how many of them the graph rule scores.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
pub struct TagCountView {
    /// QAs with the tag.
    pub total: usize,
    /// Of those, scored.
    pub scored: usize,
}

/// The caption metrics.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct LanguageView {
    /// BLEU-1..4.
    #[serde(rename = "Bleu")]
    pub bleu: [f64; 4],
    /// ROUGE_L.
    #[serde(rename = "ROUGE_L")]
    pub rouge_l: f64,
    /// CIDEr.
    #[serde(rename = "CIDEr")]
    pub cider: f64,
}

/// The challenge figures (`crate::eval::challenge::ChallengeScores`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ChallengeView {
    /// QAs per tag 0..3 (accuracy, ChatGPT, language, match).
    #[serde(default)]
    pub counts: Vec<TagCountView>,
    /// Accuracy in [0, 1].
    pub accuracy: Option<f64>,
    /// Mean judge score, 0..100.
    pub chatgpt: Option<f64>,
    /// Caption metrics.
    pub language: Option<LanguageView>,
    /// The language part of the final score.
    pub language_score: Option<f64>,
    /// Match F1 x 100.
    pub match_f1: Option<f64>,
    /// The match score.
    #[serde(rename = "match")]
    pub match_score: Option<f64>,
    /// The final score.
    pub final_score: Option<f64>,
    /// Why parts are missing.
    #[serde(default)]
    pub missing: Vec<Missing>,
}

impl ChallengeView {
    /// Why `part` is missing.
    pub fn reason(&self, part: Part) -> String {
        reason_of(&self.missing, part).map_or("no reason recorded".to_string(), ToString::to_string)
    }
}

/// Reads `path`, `None` when there is no such file.
pub fn read(path: &Path) -> anyhow::Result<Option<ScoresFile>> {
    if !path.exists() {
        return Ok(None);
    }
    Ok(Some(crate::json::read(path)?))
}
