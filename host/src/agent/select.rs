//! Which QAs of a key frame the agent answers:
//!
//! - `all`: every QA of the frame;
//! - `challenge`: the challenge's subset and form, exactly as `drivelm extract` then
//!   `drivelm convert --seed SEED` build it (so the run's `output.json` scores against that
//!   `test_eval.json`);
//! - a pattern file: per stage, a list of regular expressions (case-insensitive, matched
//!   anywhere in the question) with optional challenge tags; a QA is kept when a pattern of
//!   its stage matches, and takes the tags of the first that does. A stage the file does
//!   not name keeps no QA.
//!
//! ```json
//! {"perception": [{"pattern": "moving status", "tag": [0]}],
//!  "behavior": [{"pattern": "^Predict the behavior"}]}
//! ```

use super::frame::AgentFrame;
use crate::dataset::{DriveLmData, QaSet, Stage};
use crate::eval::convert::{self, SeededPicker};
use anyhow::{Context, Result};
use regex::{Regex, RegexBuilder};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The question selection of a run.
#[derive(Debug, Clone)]
pub enum Selection {
    /// Every QA.
    All,
    /// The challenge subset, multiple choice drawn with `seed` (the current option lists).
    Challenge {
        /// Seed of `drivelm convert`.
        seed: u64,
    },
    /// Per-stage patterns from a file.
    Patterns(PatternSet),
}

impl Selection {
    /// Parses `all`, `challenge` or a pattern file path; `seed` is the challenge draw's.
    pub fn parse(spec: &str, seed: u64) -> Result<Selection> {
        match spec {
            "all" => Ok(Selection::All),
            "challenge" => Ok(Selection::Challenge { seed }),
            path => Ok(Selection::Patterns(PatternSet::read(Path::new(path))?)),
        }
    }

    /// A description for the run's records.
    pub fn describe(&self) -> String {
        match self {
            Selection::All => "all".to_string(),
            Selection::Challenge { seed } => format!("challenge (convert seed {seed})"),
            Selection::Patterns(p) => format!("patterns from {}", p.source.display()),
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PatternEntry {
    pattern: String,
    #[serde(default)]
    tag: Option<Vec<u8>>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PatternFile {
    #[serde(default)]
    perception: Vec<PatternEntry>,
    #[serde(default)]
    prediction: Vec<PatternEntry>,
    #[serde(default)]
    planning: Vec<PatternEntry>,
    #[serde(default)]
    behavior: Vec<PatternEntry>,
}

/// Compiled per-stage patterns.
#[derive(Debug, Clone)]
pub struct PatternSet {
    source: PathBuf,
    stages: [Vec<(Regex, Option<Vec<u8>>)>; 4],
}

impl PatternSet {
    /// Reads a pattern file; a bad regular expression or tag names its place.
    pub fn read(path: &Path) -> Result<PatternSet> {
        let file: PatternFile = crate::json::read(path)?;
        let lists = [
            file.perception,
            file.prediction,
            file.planning,
            file.behavior,
        ];
        let mut stages: [Vec<(Regex, Option<Vec<u8>>)>; 4] = Default::default();
        for ((stage, list), out) in Stage::ALL.iter().zip(lists).zip(stages.iter_mut()) {
            for (i, e) in list.into_iter().enumerate() {
                let at = || format!("{}: at `{}[{i}]`", path.display(), stage.key());
                let re = RegexBuilder::new(&e.pattern)
                    .case_insensitive(true)
                    .build()
                    .with_context(|| format!("{}.pattern", at()))?;
                if let Some(t) = &e.tag {
                    crate::dataset::ChallengeTag::parse_list(t).map_err(|n| {
                        anyhow::anyhow!("{}.tag: {n} is not a challenge tag (0..3)", at())
                    })?;
                }
                out.push((re, e.tag));
            }
        }
        Ok(PatternSet {
            source: path.to_path_buf(),
            stages,
        })
    }

    fn select(&self, qa: &QaSet) -> QaSet {
        let mut out = QaSet::default();
        for (k, stage) in Stage::ALL.iter().enumerate() {
            for q in qa.stage(*stage) {
                if let Some((_, tag)) = self.stages[k].iter().find(|(re, _)| re.is_match(&q.q)) {
                    let mut q = q.clone();
                    q.tag = tag.clone();
                    out.stage_mut(*stage).push(q);
                }
            }
        }
        out
    }
}

/// The frames of `data` with the QAs `selection` keeps, in file order.
pub fn frames(data: &DriveLmData, selection: &Selection) -> Result<Vec<AgentFrame>> {
    let chosen: DriveLmData = match selection {
        Selection::All => data.clone(),
        Selection::Challenge { seed } => convert::convert(
            &convert::extract(data),
            &convert::MOVING_STATUS_OPTIONS,
            &mut SeededPicker::new(*seed),
        )?,
        Selection::Patterns(p) => {
            let mut d = data.clone();
            for s in d.values_mut() {
                for f in s.key_frames.values_mut() {
                    f.qa = p.select(&f.qa);
                }
            }
            d
        }
    };
    let mut out = Vec::new();
    for (scene_id, scene) in data {
        for (frame_id, frame) in &scene.key_frames {
            let qas = &chosen[scene_id].key_frames[frame_id].qa;
            out.push(AgentFrame::new(scene_id, frame_id, qas, frame));
        }
    }
    Ok(out)
}

/// The selected QAs as an evaluation file (`test_eval.json` form: questions, answers and
/// tags), the ground truth the run's `output.json` is scored against.
pub fn eval_file(frames: &[AgentFrame]) -> DriveLmData {
    let mut out = DriveLmData::new();
    for f in frames {
        let scene = out
            .entry(f.scene.clone())
            .or_insert_with(|| crate::dataset::Scene {
                scene_description: None,
                key_frames: Default::default(),
                extra: Default::default(),
            });
        let mut qa = QaSet::default();
        for q in &f.qas {
            let mut x = crate::dataset::Qa::new(q.question.to_string(), q.truth.to_string());
            x.tag = q.tags.as_deref().map(<[u8]>::to_vec);
            qa.stage_mut(q.stage).push(x);
        }
        let image_paths = Some(
            f.images
                .iter()
                .map(|(c, p)| (c.clone(), Some(p.clone())))
                .collect(),
        );
        scene.key_frames.insert(
            f.frame.clone(),
            crate::dataset::KeyFrame {
                key_object_infos: None,
                qa,
                image_paths,
                extra: Default::default(),
            },
        );
    }
    out
}
