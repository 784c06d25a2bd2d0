//! The official challenge algorithm (`challenge/evaluation.py`, DriveLM HEAD 2024-05):
//! which QAs are scored, and for which part.
//!
//! QAs are visited scene by scene, frame by frame, in file order; a frame's QAs in the
//! order perception, prediction, planning, behaviour, and QA `i` is answered by the
//! prediction with id `scene_frame_i`. The first QA of a frame is always scored, and the
//! ground-truth coordinate pairs its answer matched form the frame's "graph"; every later
//! QA is scored only when every coordinate pair of its *question* is in that graph (exact
//! float equality; a question without coordinates passes).

use super::coords::{self, Pair};
use crate::dataset::{ChallengeTag, EvalData, EvalScene, PredictedAnswer, Stage};
use anyhow::{anyhow, bail, Result};
use rayon::prelude::*;
use rustc_hash::FxHashMap as HashMap;
use std::borrow::Cow;
use std::path::Path;

/// One QA of the ground truth with its prediction.
#[derive(Debug, Clone, PartialEq)]
pub struct Item<'a> {
    /// Position in the list of all items (ground-truth order).
    pub position: usize,
    /// `scene_frame_index`.
    pub id: String,
    /// Scene token.
    pub scene: &'a str,
    /// Frame token.
    pub frame: &'a str,
    /// Stage of the QA.
    pub stage: Stage,
    /// The ground-truth question (with the multiple-choice options, without `<image>`).
    pub question: &'a str,
    /// The ground-truth answer.
    pub gt: &'a str,
    /// The predicted answer.
    pub answer: &'a str,
    /// The QA's tags.
    pub tags: Vec<ChallengeTag>,
    /// Whether the graph rule lets the QA count.
    pub scored: bool,
}

impl Item<'_> {
    /// Whether the QA carries `tag`.
    pub fn has(&self, tag: ChallengeTag) -> bool {
        self.tags.contains(&tag)
    }
}

/// Predictions by id: the position of each in the prediction list.
pub type PredIndex<'d> = HashMap<Cow<'d, str>, usize>;

/// Indexes a prediction list by id; every id must be unique. Needs only the predictions,
/// so it runs while the ground truth is still being read.
pub fn index_by_id<'d>(pred_path: &Path, preds: &[PredictedAnswer<'d>]) -> Result<PredIndex<'d>> {
    let mut by_id: PredIndex<'d> =
        HashMap::with_capacity_and_hasher(preds.len(), Default::default());
    for (i, p) in preds.iter().enumerate() {
        if let Some(first) = by_id.insert(p.id.clone(), i) {
            bail!(
                "{}: at `[{i}].id`: duplicate id {:?} (also at `[{first}].id`)",
                pred_path.display(),
                p.id
            );
        }
    }
    Ok(by_id)
}

/// What the walk of one scene found.
struct SceneWalk<'a> {
    /// Its items (positions relative to the scene).
    items: Vec<Item<'a>>,
    /// How many QAs it has.
    expected: usize,
    /// Ids of its QAs without a prediction.
    missing: Vec<String>,
    /// Its first error other than a missing prediction.
    error: Option<anyhow::Error>,
}

/// Walks the ground truth as the official script does and marks which QAs count, after
/// checking the predictions against it: every ground-truth QA must be answered, and every
/// prediction must belong to a QA (these errors come first). Scenes are independent, so
/// they are walked in parallel; items and errors come out in file order all the same.
pub fn select<'a>(
    pred_path: &Path,
    preds: &'a [PredictedAnswer<'_>],
    by_id: &PredIndex<'_>,
    gt_path: &Path,
    gt: &'a EvalData<'_>,
) -> Result<Vec<Item<'a>>> {
    let scenes: Vec<(&'a String, &'a EvalScene<'_>)> = gt.iter().collect();
    let walks: Vec<SceneWalk<'a>> = scenes
        .par_iter()
        .map(|&(scene, s)| walk_scene(gt_path, scene, s, preds, by_id))
        .collect();
    let expected: usize = walks.iter().map(|w| w.expected).sum();
    let missing: Vec<&str> = walks
        .iter()
        .flat_map(|w| w.missing.iter().map(String::as_str))
        .collect();
    if !missing.is_empty() {
        let shown: Vec<&str> = missing.iter().take(5).copied().collect();
        bail!(
            "{}: no prediction for {} of the {expected} questions of {} (ids {}{})",
            pred_path.display(),
            missing.len(),
            gt_path.display(),
            shown.join(", "),
            if missing.len() > 5 { ", ..." } else { "" }
        );
    }
    if by_id.len() > expected {
        // Every expected id is present, so the surplus are ids the ground truth lacks.
        let mut known = rustc_hash::FxHashSet::default();
        for (scene, s) in gt {
            for (frame, f) in &s.key_frames {
                for (i, _, _) in f.qa.in_order() {
                    known.insert(format!("{scene}_{frame}_{i}"));
                }
            }
        }
        let (pos, p) = preds
            .iter()
            .enumerate()
            .find(|(_, p)| !known.contains(p.id.as_ref()))
            .ok_or_else(|| anyhow!("internal: surplus prediction not found"))?;
        bail!(
            "{}: at `[{pos}].id`: id {:?} is not a question of {} ({} such ids)",
            pred_path.display(),
            p.id,
            gt_path.display(),
            by_id.len() - expected
        );
    }
    let mut items = Vec::with_capacity(expected);
    for walk in walks {
        if let Some(e) = walk.error {
            return Err(e);
        }
        for mut item in walk.items {
            item.position = items.len();
            items.push(item);
        }
    }
    Ok(items)
}

/// Walks one scene. After an error it only goes on looking for missing predictions, which
/// are reported first.
fn walk_scene<'a>(
    gt_path: &Path,
    scene: &'a str,
    s: &'a EvalScene<'_>,
    preds: &'a [PredictedAnswer<'_>],
    by_id: &PredIndex<'_>,
) -> SceneWalk<'a> {
    let mut walk = SceneWalk {
        items: Vec::new(),
        expected: 0,
        missing: Vec::new(),
        error: None,
    };
    for (frame, f) in &s.key_frames {
        let mut graph: Vec<Pair> = Vec::new();
        for (i, stage, qa) in f.qa.in_order() {
            walk.expected += 1;
            let id = format!("{scene}_{frame}_{i}");
            let Some(answer) = by_id.get(id.as_str()).and_then(|&k| preds.get(k)) else {
                walk.missing.push(id);
                continue;
            };
            if walk.error.is_some() {
                continue;
            }
            let at = || {
                let stage_index =
                    f.qa.in_order()
                        .filter(|(j, st, _)| *st == stage && *j < i)
                        .count();
                format!(
                    "{}: at `{scene}.key_frames.{frame}.QA.{}[{stage_index}]`",
                    gt_path.display(),
                    stage.key()
                )
            };
            let answer = answer.answer.as_ref();
            let position = walk.items.len();
            let item = (|id: String| -> Result<Item<'a>> {
                let tags = match qa.challenge_tags() {
                    None => bail!("{}: no `tag` (not an evaluation file?)", at()),
                    Some(Err(n)) => bail!("{}.tag: {n} is not a challenge tag (0..3)", at()),
                    Some(Ok(t)) => t,
                };
                let scored = if i == 0 {
                    graph = coords::match_result(answer, &qa.a)
                        .map_err(|e| anyhow!("{}.A: {e}", at()))?
                        .matched;
                    true
                } else {
                    let q = coords::pairs(&qa.q).map_err(|e| anyhow!("{}.Q: {e}", at()))?;
                    q.iter().all(|p| graph.contains(p))
                };
                Ok(Item {
                    position,
                    id,
                    scene,
                    frame,
                    stage,
                    question: &qa.q,
                    gt: &qa.a,
                    answer,
                    tags,
                    scored,
                })
            })(id);
            match item {
                Ok(item) => walk.items.push(item),
                Err(e) => walk.error = Some(e),
            }
        }
    }
    walk
}
