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

/// Checks a prediction list against the ground truth and indexes it by id: every id must
/// be unique and belong to the ground truth, and every ground-truth QA must be answered.
pub fn index_predictions<'p, 'd>(
    pred_path: &Path,
    preds: &'p [PredictedAnswer<'d>],
    gt_path: &Path,
    gt: &EvalData<'_>,
) -> Result<HashMap<&'p str, &'p PredictedAnswer<'d>>> {
    let mut by_id: HashMap<&str, (usize, &PredictedAnswer<'d>)> =
        HashMap::with_capacity_and_hasher(preds.len(), Default::default());
    for (i, p) in preds.iter().enumerate() {
        if let Some((first, _)) = by_id.insert(p.id.as_ref(), (i, p)) {
            bail!(
                "{}: at `[{i}].id`: duplicate id {:?} (also at `[{first}].id`)",
                pred_path.display(),
                p.id
            );
        }
    }
    // Per scene in parallel, merged in file order: (questions, ids without a prediction).
    let scenes: Vec<_> = gt.iter().collect();
    let per_scene: Vec<(usize, Vec<String>)> = scenes
        .par_iter()
        .map(|(scene, s)| {
            let mut expected = 0usize;
            let mut missing = Vec::new();
            for (frame, f) in &s.key_frames {
                for (i, _, _) in f.qa.in_order() {
                    expected += 1;
                    let id = format!("{scene}_{frame}_{i}");
                    if !by_id.contains_key(id.as_str()) {
                        missing.push(id);
                    }
                }
            }
            (expected, missing)
        })
        .collect();
    let expected: usize = per_scene.iter().map(|(n, _)| n).sum();
    let missing: Vec<String> = per_scene.into_iter().flat_map(|(_, m)| m).collect();
    if !missing.is_empty() {
        let shown: Vec<&str> = missing.iter().take(5).map(String::as_str).collect();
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
    Ok(by_id.into_iter().map(|(k, (_, p))| (k, p)).collect())
}

/// Walks the ground truth as the official script does and marks which QAs count. Scenes
/// are independent, so they are walked in parallel; items and the first error come out in
/// file order all the same.
pub fn select<'a>(
    gt_path: &Path,
    gt: &'a EvalData<'_>,
    preds: &HashMap<&str, &'a PredictedAnswer<'_>>,
) -> Result<Vec<Item<'a>>> {
    let scenes: Vec<(&'a String, &'a EvalScene<'_>)> = gt.iter().collect();
    let per_scene: Vec<Result<Vec<Item<'a>>>> = scenes
        .par_iter()
        .map(|&(scene, s)| select_scene(gt_path, scene, s, preds))
        .collect();
    let mut items = Vec::with_capacity(
        per_scene
            .iter()
            .map(|r| r.as_ref().map_or(0, Vec::len))
            .sum(),
    );
    for scene_items in per_scene {
        for mut item in scene_items? {
            item.position = items.len();
            items.push(item);
        }
    }
    Ok(items)
}

/// The items of one scene (positions relative to the scene).
fn select_scene<'a>(
    gt_path: &Path,
    scene: &'a str,
    s: &'a EvalScene<'_>,
    preds: &HashMap<&str, &'a PredictedAnswer<'_>>,
) -> Result<Vec<Item<'a>>> {
    let mut items = Vec::new();
    for (frame, f) in &s.key_frames {
        let mut graph: Vec<Pair> = Vec::new();
        for (i, stage, qa) in f.qa.in_order() {
            let id = format!("{scene}_{frame}_{i}");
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
            let tags = match qa.challenge_tags() {
                None => bail!("{}: no `tag` (not an evaluation file?)", at()),
                Some(Err(n)) => bail!("{}.tag: {n} is not a challenge tag (0..3)", at()),
                Some(Ok(t)) => t,
            };
            let answer = preds
                .get(id.as_str())
                .ok_or_else(|| anyhow!("no prediction for {id}"))?
                .answer
                .as_ref();
            let scored = if i == 0 {
                graph = coords::match_result(answer, &qa.a)
                    .map_err(|e| anyhow!("{}.A: {e}", at()))?
                    .matched;
                true
            } else {
                let q = coords::pairs(&qa.q).map_err(|e| anyhow!("{}.Q: {e}", at()))?;
                q.iter().all(|p| graph.contains(p))
            };
            items.push(Item {
                position: items.len(),
                id,
                scene,
                frame,
                stage,
                question: &qa.q,
                gt: &qa.a,
                answer,
                tags,
                scored,
            });
        }
    }
    Ok(items)
}
