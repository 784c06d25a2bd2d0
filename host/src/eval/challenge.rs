//! The challenge's figures from the selected QAs: accuracy (tag 0), ChatGPT score (tag 1),
//! language (tag 2), match (tag 3), and the final score. A part that cannot be computed
//! (nothing scored in it, or judge scores missing) is `None`, with the reason in `missing`.

use super::coords;
use super::judge::{Judge, Verdict};
use super::language::{self, LanguageEval, LanguageScores};
use super::missing::{Missing, Part, Reason};
use super::npmean::py_mean;
use super::official::Item;
use super::score;
use crate::dataset::ChallengeTag;
use serde::Serialize;

/// How many QAs carry a tag and how many of them the graph rule lets count.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct TagCount {
    /// QAs with the tag.
    pub total: usize,
    /// Of those, scored.
    pub scored: usize,
}

/// A judge failure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JudgeFailure {
    /// The QA.
    pub id: String,
    /// The part that needed the score.
    pub part: &'static str,
    /// Why.
    pub reason: String,
}

/// Per-QA figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ItemScores {
    /// Exact match (tag 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub exact: Option<bool>,
    /// Judge score (tags 1 and 3).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub judge: Option<f64>,
    /// Match F1 x 100 (tag 3).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub match_f1: Option<f64>,
    /// Caption scores (tag 2).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub language: Option<language::CaptionScores>,
}

/// The challenge figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChallengeScores {
    /// Counts by tag (0..3).
    pub counts: [TagCount; 4],
    /// Accuracy in [0, 1].
    pub accuracy: Option<f64>,
    /// Mean judge score over tag 1, 0..100.
    pub chatgpt: Option<f64>,
    /// Caption metrics over tag 2.
    pub language: Option<LanguageScores>,
    /// The normalised language part of the final score.
    pub language_score: Option<f64>,
    /// Mean match F1 x 100 over tag 3.
    pub match_f1: Option<f64>,
    /// Mean judge score over tag 3.
    pub match_chatgpt: Option<f64>,
    /// (match_f1 + match_chatgpt) / 2.
    #[serde(rename = "match")]
    pub match_score: Option<f64>,
    /// The final score.
    pub final_score: Option<f64>,
    /// Why parts are missing.
    pub missing: Vec<Missing>,
    /// Judged answers that got no score.
    pub judge_failures: Vec<JudgeFailure>,
    /// Notes on quirks of the reference that the data triggered.
    pub warnings: Vec<String>,
    /// Per QA, aligned with the items.
    #[serde(skip)]
    pub per_item: Vec<ItemScores>,
    /// The scored tag-2 captions as tokenised for the caption metrics, in order.
    #[serde(skip)]
    pub language_captions: Option<Vec<language::CaptionScores>>,
}

fn judged_mean(
    items: &[&Item<'_>],
    verdicts: &[Verdict],
    part: Part,
    failures: &mut Vec<JudgeFailure>,
    missing: &mut Vec<Missing>,
) -> Option<f64> {
    let mut scores = Vec::with_capacity(verdicts.len());
    let before = failures.len();
    for (it, v) in items.iter().zip(verdicts) {
        match v {
            Verdict::Score(s, _) => scores.push(*s),
            Verdict::Failed(reason) => failures.push(JudgeFailure {
                id: it.id.clone(),
                part: part.name(),
                reason: reason.clone(),
            }),
        }
    }
    let failed = failures.len() - before;
    if items.is_empty() {
        missing.push(Missing::new(part, Reason::NoScoredAnswers));
        None
    } else if failed > 0 {
        missing.push(Missing::new(
            part,
            Reason::JudgeScoresMissing {
                failed,
                total: items.len(),
            },
        ));
        None
    } else {
        py_mean(&scores)
    }
}

/// Computes the challenge figures for `items`, asking `judge` for tags 1 and 3.
pub fn compute(items: &[Item<'_>], judge: &Judge) -> anyhow::Result<ChallengeScores> {
    let mut counts = [TagCount::default(); 4];
    for it in items {
        for t in &it.tags {
            let c = &mut counts[t.number() as usize];
            c.total += 1;
            c.scored += usize::from(it.scored);
        }
    }
    let scored =
        |t: ChallengeTag| -> Vec<&Item> { items.iter().filter(|i| i.scored && i.has(t)).collect() };
    let mut missing = Vec::new();
    let mut failures = Vec::new();
    let mut warnings = Vec::new();
    let mut per_item = vec![
        ItemScores {
            exact: None,
            judge: None,
            match_f1: None,
            language: None,
        };
        items.len()
    ];

    // Accuracy: exact string equality.
    let acc_items = scored(ChallengeTag::Accuracy);
    let acc: Vec<f64> = acc_items
        .iter()
        .map(|i| {
            let ok = i.answer == i.gt;
            per_item[i.position].exact = Some(ok);
            if ok {
                1.0
            } else {
                0.0
            }
        })
        .collect();
    let accuracy = py_mean(&acc);
    if accuracy.is_none() {
        missing.push(Missing::new(Part::Accuracy, Reason::NoScoredAnswers));
    }

    // Judge scores for tags 1 and 3 in one batch (identical prompts asked once).
    let gpt_items = scored(ChallengeTag::Judge);
    let match_items = scored(ChallengeTag::Match);
    let pairs: Vec<(&str, &str)> = gpt_items
        .iter()
        .chain(match_items.iter())
        .map(|i| (i.answer, i.gt))
        .collect();
    // The judge (network or cache) and the caption metrics (CPU) run side by side.
    let lang_items = scored(ChallengeTag::Language);
    let answers: Vec<&str> = lang_items.iter().map(|i| i.answer).collect();
    let refs: Vec<&str> = lang_items.iter().map(|i| i.gt).collect();
    let (verdicts, lang) = rayon::join(
        || judge.judge_all(&pairs),
        || (!lang_items.is_empty()).then(|| language::evaluate(&answers, &refs)),
    );
    let (gpt_verdicts, match_verdicts) = verdicts.split_at(gpt_items.len());
    for (it, v) in gpt_items.iter().chain(match_items.iter()).zip(&verdicts) {
        if let Some(s) = v.score() {
            per_item[it.position].judge = Some(s);
        }
    }
    let chatgpt = judged_mean(
        &gpt_items,
        gpt_verdicts,
        Part::Chatgpt,
        &mut failures,
        &mut missing,
    );

    // Language: one corpus evaluation.
    let lang: Option<LanguageEval> = if let Some(l) = lang {
        let l = l.map_err(anyhow::Error::msg)?;
        for (side, extra) in ["references", "predictions"].iter().zip(l.extra_lines) {
            if extra > 0 {
                warnings.push(format!(
                    "language: the {side} hold {extra} line break(s) other than \\n (\\r, \\v, \\f, \
                     U+2028, U+2029); as in the reference, later captions were shifted"
                ));
            }
        }
        for (it, c) in lang_items.iter().zip(&l.captions) {
            per_item[it.position].language = Some(c.clone());
        }
        Some(l)
    } else {
        missing.push(Missing::new(Part::Language, Reason::NoScoredAnswers));
        None
    };

    // Match: F1 of coordinates, averaged with the judge.
    let mut f1s = Vec::with_capacity(match_items.len());
    for it in &match_items {
        let r = coords::match_result(it.answer, it.gt)
            .map_err(|e| anyhow::anyhow!("{}: ground-truth answer: {e}", it.id))?;
        f1s.push(r.f1 * 100.0);
        per_item[it.position].match_f1 = Some(r.f1 * 100.0);
    }
    let match_f1 = py_mean(&f1s);
    let match_chatgpt = judged_mean(
        &match_items,
        match_verdicts,
        Part::Match,
        &mut failures,
        &mut missing,
    );
    let match_score = match (match_f1, match_chatgpt) {
        (Some(f), Some(g)) => Some((f + g) / 2.0),
        _ => None,
    };

    let language_scores = lang.as_ref().map(|l| l.scores);
    let language_score = language_scores.as_ref().map(score::language_score);
    let final_score = match (chatgpt, language_score, match_score, accuracy) {
        (Some(c), Some(l), Some(m), Some(a)) => Some(score::final_score(c, l, m, a)),
        _ => {
            missing.push(Missing::new(Part::FinalScore, Reason::NeedsEveryPart));
            None
        }
    };
    Ok(ChallengeScores {
        counts,
        accuracy,
        chatgpt,
        language: language_scores,
        language_score,
        match_f1,
        match_chatgpt,
        match_score,
        final_score,
        missing,
        judge_failures: failures,
        warnings,
        per_item,
        language_captions: lang.map(|l| l.captions),
    })
}
