//! A whole run: the frames still to answer go through the [`Runner`] chunk by chunk, each
//! chunk's records appended to the run folder; then the outputs are written and scored.

use super::backend::Backend;
use super::frame::AgentFrame;
use super::motion::MotionStage;
use super::outputs;
use super::record::FrameRecord;
use super::run::{ChunkTiming, RunOptions, Runner};
use super::rundir::{RunConfig, RunDir};
use super::summary::{self, RunSummary};
use crate::eval::report::EvalReport;
use anyhow::{Context, Result};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// What to run.
pub struct Job<'a> {
    /// The data file the frames come from.
    pub data: PathBuf,
    /// The frames, in data order.
    pub frames: &'a [AgentFrame],
    /// The question selection's description.
    pub questions: String,
    /// The backend.
    pub backend: &'a dyn Backend,
    /// The motion container (path and bytes), when M runs.
    pub container: Option<(PathBuf, &'a [u8])>,
    /// Answering options.
    pub options: RunOptions,
    /// The run folder.
    pub out: PathBuf,
    /// Frames per chunk (one backend call per wave and chunk).
    pub chunk: usize,
    /// Show a progress bar.
    pub progress: bool,
}

/// The scores file.
#[derive(Debug, Clone, Serialize)]
pub struct Scores {
    /// The run's settings.
    pub run: RunConfig,
    /// The run's figures.
    pub summary: RunSummary,
    /// The `drivelm eval` report of `output.json` against `questions.json` (without a judge),
    /// when the questions carry challenge tags.
    pub challenge: Option<EvalReport>,
}

/// What a run produced.
pub struct Outcome {
    /// The records, in data order.
    pub records: Vec<FrameRecord>,
    /// The scores.
    pub scores: Scores,
    /// Times of the chunks answered by this invocation.
    pub timing: ChunkTiming,
    /// Frames answered by this invocation (the rest were already recorded).
    pub answered_now: usize,
}

impl Job<'_> {
    fn config(&self) -> RunConfig {
        RunConfig {
            format: super::rundir::FORMAT.to_string(),
            version: super::rundir::VERSION,
            data: self.data.display().to_string(),
            backend: self.backend.name(),
            context: self.options.context,
            questions: self.questions.clone(),
            container: self
                .container
                .as_ref()
                .map(|(p, _)| p.display().to_string()),
            system: self.options.system.clone(),
            images: format!(
                "root {} prefixes {:?}",
                self.options.images.root.display(),
                self.options.images.prefixes
            ),
            ego_state: self.options.ego_state,
            behavior_context: self.options.behavior_context,
        }
    }

    /// Runs (or resumes) the job and writes its outputs.
    pub fn run(&self) -> Result<Outcome> {
        let config = self.config();
        let (mut dir, mut recorded) = RunDir::open(&self.out, &config)?;
        let mut pack = Vec::new();
        let stage = match &self.container {
            Some((p, bytes)) => Some(
                MotionStage::new(bytes, &mut pack)
                    .with_context(|| format!("{}: motion container", p.display()))?,
            ),
            None => None,
        };
        let runner = Runner::new(self.backend, stage.as_ref(), self.options.clone());
        let todo: Vec<&AgentFrame> = self
            .frames
            .iter()
            .filter(|f| !recorded.get(&f.id()).is_some_and(|r| r.complete))
            .collect();
        let bar = progress_bar(self.progress, todo.len());
        let mut timing = ChunkTiming::default();
        for chunk in todo.chunks(self.chunk.max(1)) {
            let (records, t) = runner.run_chunk(chunk);
            timing.add(&t);
            dir.append(&records)?;
            bar.inc(records.len() as u64);
            for r in records {
                recorded.insert(r.id(), r);
            }
        }
        bar.finish_and_clear();
        let mut records = Vec::with_capacity(self.frames.len());
        for f in self.frames {
            let r = recorded.swap_remove(&f.id()).with_context(|| {
                format!("{}: no record of frame {}", dir.path().display(), f.id())
            })?;
            records.push(r);
        }
        let refs: Vec<&FrameRecord> = records.iter().collect();
        dir.compact(&refs)?;
        let scores = write_outputs(dir.path(), config, self.frames, &refs)?;
        Ok(Outcome {
            answered_now: todo.len(),
            records,
            scores,
            timing,
        })
    }
}

fn progress_bar(show: bool, len: usize) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} answering {pos}/{len} frames [{elapsed_precise} < {eta_precise}] {per_sec}",
    ) {
        bar.set_style(style);
    }
    bar
}

fn write_outputs(
    dir: &Path,
    config: RunConfig,
    frames: &[AgentFrame],
    records: &[&FrameRecord],
) -> Result<Scores> {
    let motion: Vec<Option<&crate::dataset::motion::MotionFrame>> =
        frames.iter().map(|f| f.motion.as_ref()).collect();
    outputs::write_predictions(dir, records)?;
    outputs::write_trajectories(dir, records, &motion)?;
    let summary = summary::summarize(records, &motion)?;
    let tagged = frames.iter().flat_map(|f| &f.qas).any(|q| q.tags.is_some());
    let challenge = if tagged {
        let questions = dir.join(outputs::QUESTIONS);
        crate::dataset::write_dataset(&questions, &super::select::eval_file(frames))?;
        Some(crate::commands::eval::evaluate(
            &crate::commands::eval::EvalArgs::files(dir.join(outputs::OUTPUT), questions),
        )?)
    } else {
        None
    };
    let scores = Scores {
        run: config,
        summary,
        challenge,
    };
    crate::atomic::write_json_atomic(&dir.join(outputs::SCORES), &scores)?;
    Ok(scores)
}
