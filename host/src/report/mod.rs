//! `drivelm report`: one self-contained HTML page of a run folder, for reading a run frame
//! by frame: the run's figures first, then per key frame its images with the c-tagged
//! objects and the trajectories drawn over them, the behaviour and motion figures, the QA
//! graph and every QA beside its ground truth.
//!
//! - [`load`], [`scores`]: what the page is made from (`run.json`, `frames.jsonl`,
//!   `scores.json`);
//! - [`page`], [`overview`], [`section`]: the page, its summary and a frame's section;
//! - [`image`], [`overlay`]: embedded images and what is drawn over them;
//! - [`graph_svg`], [`order`], [`outcome`]: the QA graph and table;
//! - [`escape`], [`figures`]: text and numbers on the page.

pub mod escape;
pub mod figures;
pub mod graph_svg;
pub mod image;
pub mod load;
pub mod order;
pub mod outcome;
pub mod overlay;
pub mod overview;
pub mod page;
pub mod scores;
pub mod section;

use anyhow::Result;
use std::io::Write;
use std::path::Path;

/// What [`write_report`] wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReportStats {
    /// Frames in the run.
    pub frames: usize,
    /// Frames with a section on the page.
    pub shown: usize,
    /// Size of the page, bytes.
    pub bytes: usize,
}

/// Reads the run folder `run_dir` and writes its page to `out` atomically, with the
/// sections of its first `limit` frames (all without one).
pub fn write_report(run_dir: &Path, out: &Path, limit: Option<usize>) -> Result<ReportStats> {
    let run = load::RunData::read(run_dir)?;
    let html = page::render(&run, limit);
    crate::atomic::write_atomic(out, |w| Ok(w.write_all(html.as_bytes())?))?;
    let frames = run.records.len();
    Ok(ReportStats {
        frames,
        shown: limit.map_or(frames, |n| n.min(frames)),
        bytes: html.len(),
    })
}
