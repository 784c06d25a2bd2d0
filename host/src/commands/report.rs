//! `drivelm report RUN_DIR --out report.html [--limit N]`: one self-contained HTML page of a
//! run folder (see [`crate::report`]).

use anyhow::Result;
use std::path::PathBuf;

/// Writes the HTML report of a run folder.
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// The run folder (`drivelm agent --out`).
    pub run: PathBuf,
    /// The page to write (atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// Show only the first N frames (the summary still covers the whole run).
    #[arg(long)]
    pub limit: Option<usize>,
}

/// Runs `drivelm report`.
pub fn run(a: &ReportArgs) -> Result<()> {
    let s = crate::report::write_report(&a.run, &a.out, a.limit)?;
    println!(
        "{}: {} of {} frames, {} bytes",
        a.out.display(),
        s.shown,
        s.frames,
        s.bytes
    );
    Ok(())
}
