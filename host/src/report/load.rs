//! Reading a run folder for the report: `run.json`, the records of `frames.jsonl` in the
//! order the run wrote them, and the figures of `scores.json` — or, when the run did not get
//! as far as writing it, the figures computed again from the records.

use super::scores::{self, EvalView};
use crate::agent::outputs::SCORES;
use crate::agent::record::FrameRecord;
use crate::agent::rundir::{self, RunConfig, CONFIG, FRAMES};
use crate::agent::summary::{self, RunSummary};
use crate::dataset::motion::MotionFrame;
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

/// The challenge figures of a run, or why there are none.
#[derive(Debug, Clone, PartialEq)]
pub enum Challenge {
    /// The run was evaluated.
    Scored(Box<EvalView>),
    /// Why it was not.
    NotComputed(String),
}

/// Everything the report shows of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunData {
    /// The run folder.
    pub dir: PathBuf,
    /// Its settings.
    pub config: RunConfig,
    /// One record per key frame (the last one the run wrote), in the order the frames first
    /// appear in `frames.jsonl` (data order).
    pub records: Vec<FrameRecord>,
    /// The run's figures.
    pub summary: RunSummary,
    /// The challenge figures.
    pub challenge: Challenge,
    /// What the reader should know about where the figures come from.
    pub notes: Vec<String>,
}

/// Why a run without `scores.json` has no challenge figures.
const NO_SCORES_CHALLENGE: &str = "scores.json is missing (the run has not finished), so it was \
                                   not evaluated";
/// Why a run with scores but without a challenge report has none.
const UNTAGGED_CHALLENGE: &str = "the question selection carries no challenge tags (`drivelm \
                                  agent --questions challenge` is scored)";

impl RunData {
    /// Reads the run folder `dir`. Errors name the file: a missing folder, `run.json` or
    /// `frames.jsonl`, an unreadable line, a malformed `scores.json`.
    pub fn read(dir: &Path) -> Result<RunData> {
        if !dir.is_dir() {
            bail!("{}: no such run folder", dir.display());
        }
        let config_path = dir.join(CONFIG);
        if !config_path.exists() {
            bail!(
                "{}: missing; {} is not a run folder of `drivelm agent`",
                config_path.display(),
                dir.display()
            );
        }
        let config: RunConfig = crate::json::read(&config_path)?;
        let frames = dir.join(FRAMES);
        if !frames.exists() {
            bail!("{}: missing (the run recorded no frame)", frames.display());
        }
        // In the order of each frame's first line: the run appends frames in data order
        // and compacts the file to that order; a frame asked again keeps its place.
        let records: Vec<FrameRecord> = rundir::read_records(&frames)?.into_values().collect();
        let mut notes = Vec::new();
        let (summary, challenge) = match scores::read(&dir.join(SCORES))? {
            Some(s) => {
                if s.summary.frames != records.len() {
                    notes.push(format!(
                        "{SCORES} counts {} frames but {FRAMES} holds {}: the figures are those \
                         of the run's last finish",
                        s.summary.frames,
                        records.len()
                    ));
                }
                if s.run != config {
                    notes.push(format!(
                        "{SCORES} was written with other settings than {CONFIG}"
                    ));
                }
                let challenge = s.challenge.map_or_else(
                    || Challenge::NotComputed(UNTAGGED_CHALLENGE.to_string()),
                    |c| Challenge::Scored(Box::new(c)),
                );
                (s.summary, challenge)
            }
            None => {
                notes.push(format!(
                    "{SCORES} is missing (the run has not finished): the figures are computed \
                     from {FRAMES}"
                ));
                let motion = motion_frames(&config, &records, &mut notes);
                let refs: Vec<&FrameRecord> = records.iter().collect();
                let m: Vec<Option<&MotionFrame>> = motion.iter().map(Option::as_ref).collect();
                let summary = summary::summarize(&refs, &m)
                    .with_context(|| format!("{}: summary", frames.display()))?;
                (
                    summary,
                    Challenge::NotComputed(NO_SCORES_CHALLENGE.to_string()),
                )
            }
        };
        Ok(RunData {
            dir: dir.to_path_buf(),
            config,
            records,
            summary,
            challenge,
            notes,
        })
    }
}

/// The motion records of the data file for the collision metrics, by record; all `None`
/// (with a note) when the data file cannot be read.
fn motion_frames(
    config: &RunConfig,
    records: &[FrameRecord],
    notes: &mut Vec<String>,
) -> Vec<Option<MotionFrame>> {
    let planned = records.iter().filter(|r| r.motion.is_some()).count();
    if planned == 0 {
        return vec![None; records.len()];
    }
    let data = match crate::dataset::read_dataset(Path::new(&config.data)) {
        Ok(d) => d,
        Err(e) => {
            notes.push(format!(
                "motion metrics not computed: they need the agents of the data file, and {e}"
            ));
            return vec![None; records.len()];
        }
    };
    let mut lost = 0usize;
    let out: Vec<Option<MotionFrame>> = records
        .iter()
        .map(|r| {
            let m = data
                .get(&r.scene)
                .and_then(|s| s.key_frames.get(&r.frame))
                .and_then(|kf| crate::dataset::motion::motion_of(kf).ok().flatten());
            lost += usize::from(r.motion.is_some() && m.is_none());
            m
        })
        .collect();
    if lost > 0 {
        notes.push(format!(
            "{lost} of {planned} planned frames have no motion record in {} and are left out \
             of the motion metrics",
            config.data
        ));
    }
    out
}
