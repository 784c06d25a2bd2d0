//! Metrics of the DriveLM paper that the challenge script does not compute: behaviour
//! accuracy (overall, speed, steering) from the behaviour answers, and completeness (the
//! share of a frame's scored QAs whose score passes a threshold).

use super::challenge::ItemScores;
use super::official::Item;
use crate::dataset::Stage;
use drivelm_core::behavior::{
    parse_behavior_answer, parse_choice_letter, Behavior, BehaviorAccuracy, BehaviorAccuracyReport,
    BehaviorChoices,
};
use serde::Serialize;

/// Behaviour accuracy over every behaviour QA (the graph rule does not apply).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BehaviorMetrics {
    /// Counts and confusion matrices.
    pub counts: BehaviorAccuracy,
    /// The ratios, when any QA was read.
    pub report: Option<BehaviorAccuracyReport>,
    /// Ground truths that could not be read as a behaviour (not counted).
    pub unreadable_truths: Vec<String>,
}

/// The behaviour a ground-truth answer states: a sentence, or a letter of the question's
/// options.
fn truth_behavior(question: &str, gt: &str) -> Option<Behavior> {
    match Behavior::parse_sentence(gt) {
        Ok(b) => Some(b),
        Err(_) => {
            let i = parse_choice_letter(gt).ok()?;
            BehaviorChoices::parse(question).ok()?.get(i)
        }
    }
}

/// Behaviour accuracy of the predictions: an answer is read as a letter or an exact
/// sentence, else the speed and steering phrases are looked for in its text.
pub fn behavior(items: &[Item<'_>]) -> BehaviorMetrics {
    let mut counts = BehaviorAccuracy::new();
    let mut unreadable_truths = Vec::new();
    for it in items.iter().filter(|i| i.stage == Stage::Behavior) {
        let Some(truth) = truth_behavior(it.question, it.gt) else {
            unreadable_truths.push(it.id.clone());
            continue;
        };
        let predicted = parse_behavior_answer(it.question, it.answer)
            .or_else(|_| Behavior::spot_in_text(it.answer))
            .ok();
        counts.record(predicted, truth);
    }
    BehaviorMetrics {
        report: counts.report(),
        counts,
        unreadable_truths,
    }
}

/// Completeness of the frames.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Completeness {
    /// A QA passes when its score (0..100) is at least this.
    pub threshold: f64,
    /// Frames with at least one scored QA.
    pub frames: usize,
    /// Mean over those frames of the share of scored QAs that pass.
    pub mean: Option<f64>,
    /// Share of frames whose scored QAs all pass.
    pub complete_frames: Option<f64>,
    /// Scored QAs without a score (judge missing), left out.
    pub unscored: usize,
}

/// A QA's score on 0..100: exact match x 100 (tag 0), the judge's score (tag 1), the mean
/// of F1 x 100 and the judge (tag 3), ROUGE_L x 100 (tag 2). With several tags, the first
/// available in that order.
pub fn item_score(s: &ItemScores) -> Option<f64> {
    if let Some(e) = s.exact {
        return Some(if e { 100.0 } else { 0.0 });
    }
    match (s.match_f1, s.judge) {
        (Some(f), Some(j)) => return Some((f + j) / 2.0),
        (Some(_), None) => return None,
        (None, Some(j)) => return Some(j),
        (None, None) => {}
    }
    s.language.as_ref().map(|l| l.rouge_l * 100.0)
}

/// Completeness over the scored QAs of each frame.
pub fn completeness(items: &[Item<'_>], scores: &[ItemScores], threshold: f64) -> Completeness {
    let mut frames: Vec<((&str, &str), usize, usize)> = Vec::new();
    let mut unscored = 0;
    for (it, s) in items.iter().zip(scores) {
        if !it.scored {
            continue;
        }
        let key = (it.scene, it.frame);
        if frames.last().is_none_or(|f| f.0 != key) {
            frames.push((key, 0, 0));
        }
        match item_score(s) {
            Some(v) => {
                if let Some(f) = frames.last_mut() {
                    f.1 += 1;
                    f.2 += usize::from(v >= threshold);
                }
            }
            None => unscored += 1,
        }
    }
    frames.retain(|f| f.1 > 0);
    let n = frames.len();
    let shares: Vec<f64> = frames.iter().map(|f| f.2 as f64 / f.1 as f64).collect();
    Completeness {
        threshold,
        frames: n,
        mean: super::npmean::py_mean(&shares),
        complete_frames: (n > 0)
            .then(|| frames.iter().filter(|f| f.1 == f.2).count() as f64 / n as f64),
        unscored,
    }
}
