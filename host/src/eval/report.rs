//! The evaluation report: JSON (`--json`) and a text table, every figure in full f64
//! precision (shortest round-trip form), and breakdowns by stage and question type.

use super::challenge::{ChallengeScores, ItemScores};
use super::missing::{reason_of, Part, Reason};
use super::official::Item;
use super::paper::{BehaviorMetrics, Completeness};
use crate::analyze::Summary as MotionSummary;
use crate::dataset::Stage;
use regex::Regex;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::OnceLock;

/// Everything `drivelm eval` computed.
#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    /// The prediction file.
    pub predictions: String,
    /// The ground-truth file.
    pub ground_truth: String,
    /// The judge used (model, or "none").
    pub judge: String,
    /// The challenge figures.
    pub challenge: ChallengeScores,
    /// The paper's metrics.
    pub paper: PaperMetrics,
    /// Breakdowns, with `--per-question`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub per_question: Option<PerQuestion>,
}

/// The paper's metrics.
#[derive(Debug, Clone, Serialize)]
pub struct PaperMetrics {
    /// Behaviour accuracy.
    pub behavior: BehaviorMetrics,
    /// Completeness.
    pub completeness: Completeness,
    /// METEOR over the scored tag-2 answers, when a METEOR jar was given.
    pub meteor: Option<f64>,
    /// ADE / FDE / collisions of motion predictions, when a trajectory file was given.
    pub motion: Option<MotionSummary>,
    /// Metrics not computed, and why.
    pub not_computed: Vec<String>,
}

/// Aggregates of one group of QAs.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Group {
    /// QAs in the group.
    pub questions: usize,
    /// Of those, scored by the graph rule.
    pub scored: usize,
    /// Accuracy over the scored tag-0 QAs.
    pub accuracy: Option<f64>,
    /// Mean judge score over the scored, judged QAs.
    pub judge: Option<f64>,
    /// Mean match F1 x 100 over the scored tag-3 QAs.
    pub match_f1: Option<f64>,
    /// Mean ROUGE_L over the scored tag-2 QAs.
    pub rouge_l: Option<f64>,
}

/// One QA in the breakdown.
#[derive(Debug, Clone, Serialize)]
pub struct QuestionRow {
    /// `scene_frame_index`.
    pub id: String,
    /// Stage.
    pub stage: Stage,
    /// Question type.
    pub question_type: String,
    /// Tags (numbers).
    pub tags: Vec<u8>,
    /// Scored by the graph rule.
    pub scored: bool,
    /// Its figures.
    pub scores: ItemScores,
}

/// Breakdowns by stage and by question type, and every QA.
#[derive(Debug, Clone, Serialize)]
pub struct PerQuestion {
    /// By stage.
    pub by_stage: BTreeMap<Stage, Group>,
    /// By question type (the question with object tags and options blanked).
    pub by_type: BTreeMap<String, Group>,
    /// Every QA.
    pub questions: Vec<QuestionRow>,
}

/// The question's type: object tags become `<c>`, numbers `N`, options are dropped.
pub fn question_type(q: &str) -> String {
    static TAG: OnceLock<Regex> = OnceLock::new();
    static NUM: OnceLock<Regex> = OnceLock::new();
    let tag = TAG.get_or_init(|| Regex::new(r"<c\d+,[^>]*>").expect("valid regex"));
    let num = NUM.get_or_init(|| Regex::new(r"\d+(\.\d+)?").expect("valid regex"));
    let q = q
        .split(" Please select the correct answer")
        .next()
        .unwrap_or(q);
    num.replace_all(&tag.replace_all(q, "<c>"), "N")
        .into_owned()
}

fn mean(v: &[f64]) -> Option<f64> {
    super::npmean::py_mean(v)
}

fn group(rows: &[(&Item<'_>, &ItemScores)]) -> Group {
    let scored: Vec<&(&Item<'_>, &ItemScores)> = rows.iter().filter(|(i, _)| i.scored).collect();
    let acc: Vec<f64> = scored
        .iter()
        .filter_map(|(_, s)| s.exact.map(|e| if e { 1.0 } else { 0.0 }))
        .collect();
    let judge: Vec<f64> = scored.iter().filter_map(|(_, s)| s.judge).collect();
    let f1: Vec<f64> = scored.iter().filter_map(|(_, s)| s.match_f1).collect();
    let rouge: Vec<f64> = scored
        .iter()
        .filter_map(|(_, s)| s.language.as_ref().map(|l| l.rouge_l))
        .collect();
    Group {
        questions: rows.len(),
        scored: scored.len(),
        accuracy: mean(&acc),
        judge: mean(&judge),
        match_f1: mean(&f1),
        rouge_l: mean(&rouge),
    }
}

/// The breakdowns of `items`.
pub fn per_question(items: &[Item<'_>], scores: &[ItemScores]) -> PerQuestion {
    let rows: Vec<(&Item<'_>, &ItemScores)> = items.iter().zip(scores).collect();
    let mut by_stage: BTreeMap<Stage, Vec<(&Item<'_>, &ItemScores)>> = BTreeMap::new();
    let mut by_type: BTreeMap<String, Vec<(&Item<'_>, &ItemScores)>> = BTreeMap::new();
    for r in &rows {
        by_stage.entry(r.0.stage).or_default().push(*r);
        by_type
            .entry(format!(
                "{}: {}",
                r.0.stage.key(),
                question_type(r.0.question)
            ))
            .or_default()
            .push(*r);
    }
    PerQuestion {
        by_stage: by_stage.into_iter().map(|(k, v)| (k, group(&v))).collect(),
        by_type: by_type.into_iter().map(|(k, v)| (k, group(&v))).collect(),
        questions: rows
            .iter()
            .map(|(i, s)| QuestionRow {
                id: i.id.clone(),
                stage: i.stage,
                question_type: question_type(i.question),
                tags: i.tags.iter().map(|t| t.number()).collect(),
                scored: i.scored,
                scores: (*s).clone(),
            })
            .collect(),
    }
}

/// A figure in full precision (shortest form that reads back to the same f64).
pub fn fig(x: f64) -> String {
    format!("{x:?}")
}

fn opt(x: Option<f64>, why: &str) -> String {
    x.map_or_else(|| format!("not computed ({why})"), fig)
}

/// The text table.
pub fn render_text(r: &EvalReport) -> String {
    let c = &r.challenge;
    let mut s = String::new();
    let _ = writeln!(s, "DriveLM challenge evaluation");
    let _ = writeln!(s, "  predictions   {}", r.predictions);
    let _ = writeln!(s, "  ground truth  {}", r.ground_truth);
    let _ = writeln!(s, "  judge         {}", r.judge);
    let _ = writeln!(s);
    let _ = writeln!(s, "{:<16} {:>13}  score", "part", "scored/total");
    let names = ["accuracy", "chatgpt", "language", "match"];
    let missing = |p: Part| -> String {
        reason_of(&c.missing, p).map_or("see missing".to_string(), ToString::to_string)
    };
    let values = [
        opt(c.accuracy, &missing(Part::Accuracy)),
        opt(c.chatgpt, &missing(Part::Chatgpt)),
        opt(c.language_score, &missing(Part::Language)),
        opt(c.match_score, &missing(Part::Match)),
    ];
    for (i, (n, v)) in names.iter().zip(values).enumerate() {
        let k = c.counts[i];
        let _ = writeln!(
            s,
            "{n:<16} {:>13}  {v}",
            format!("{}/{}", k.scored, k.total)
        );
    }
    if let Some(l) = &c.language {
        for (i, b) in l.bleu.iter().enumerate() {
            let _ = writeln!(s, "  Bleu_{:<10} {:>13}  {}", i + 1, "", fig(*b));
        }
        let _ = writeln!(s, "  {:<14} {:>13}  {}", "ROUGE_L", "", fig(l.rouge_l));
        let _ = writeln!(s, "  {:<14} {:>13}  {}", "CIDEr", "", fig(l.cider));
    }
    let _ = writeln!(
        s,
        "  {:<14} {:>13}  {}",
        "match F1 x 100",
        "",
        opt(c.match_f1, &Reason::NoScoredAnswers.to_string())
    );
    let _ = writeln!(
        s,
        "  {:<14} {:>13}  {}",
        "match chatgpt",
        "",
        opt(c.match_chatgpt, &missing(Part::Match))
    );
    let _ = writeln!(
        s,
        "{:<16} {:>13}  {}",
        "final score",
        "",
        opt(c.final_score, &Reason::NeedsEveryPart.to_string())
    );
    for m in &c.missing {
        let _ = writeln!(s, "missing: {m}");
    }
    // Failures grouped by reason: a missing judge fails every item the same way.
    let mut reasons: Vec<(&str, Vec<&str>)> = Vec::new();
    for f in &c.judge_failures {
        match reasons.iter_mut().find(|(r, _)| *r == f.reason) {
            Some((_, ids)) => ids.push(&f.id),
            None => reasons.push((&f.reason, vec![&f.id])),
        }
    }
    for (reason, ids) in reasons {
        let shown: Vec<&str> = ids.iter().take(3).copied().collect();
        let more = if ids.len() > 3 { ", ..." } else { "" };
        let _ = writeln!(
            s,
            "judge: {} answer(s) not scored ({}{more}): {reason}",
            ids.len(),
            shown.join(", ")
        );
    }
    for w in &c.warnings {
        let _ = writeln!(s, "warning: {w}");
    }
    let p = &r.paper;
    let _ = writeln!(s);
    let _ = writeln!(s, "DriveLM paper metrics");
    match &p.behavior.report {
        Some(b) => {
            let _ = writeln!(
                s,
                "  behaviour accuracy  overall {}  speed {}  steer {}  ({} answers, {} unreadable)",
                fig(b.overall),
                fig(b.speed),
                fig(b.steer),
                p.behavior.counts.total,
                p.behavior.counts.unreadable
            );
        }
        None => {
            let _ = writeln!(
                s,
                "  behaviour accuracy  not computed (no behaviour questions)"
            );
        }
    }
    let cm = &p.completeness;
    let _ = writeln!(
        s,
        "  completeness        {} of frames' scored QAs pass {} ({} frames; {} frames complete; {} QAs without a score)",
        opt(cm.mean, "no scored QAs"),
        fig(cm.threshold),
        cm.frames,
        opt(cm.complete_frames, "no frames"),
        cm.unscored
    );
    if let Some(m) = p.motion.as_ref().and_then(|m| m.planning.as_ref()) {
        let _ = writeln!(
            s,
            "  motion              avg L2 {}  ADE {}  FDE {}  collision {} ({} plans)",
            fig(m.avg_l2),
            fig(m.ade),
            fig(m.fde),
            fig(m.collision_mean),
            m.frames
        );
    }
    if let Some(m) = p.meteor {
        let _ = writeln!(s, "  METEOR              {}", fig(m));
    }
    for n in &p.not_computed {
        let _ = writeln!(s, "  not computed: {n}");
    }
    if let Some(pq) = &r.per_question {
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "By stage (scored/questions: accuracy | judge | match F1 x 100 | ROUGE_L)"
        );
        let line = |g: &Group| {
            let f = |x: Option<f64>| x.map_or("-".to_string(), fig);
            format!(
                "{}/{}: {} | {} | {} | {}",
                g.scored,
                g.questions,
                f(g.accuracy),
                f(g.judge),
                f(g.match_f1),
                f(g.rouge_l)
            )
        };
        for (k, g) in &pq.by_stage {
            let _ = writeln!(s, "  {:<12} {}", k.key(), line(g));
        }
        let _ = writeln!(s, "By question type");
        for (k, g) in &pq.by_type {
            let _ = writeln!(s, "  {k}\n      {}", line(g));
        }
    }
    s
}
