//! `drivelm analyze FILE [--json]`.

use crate::analyze::{analyze, render_text};
use crate::trajectory_file::TrajectoryFile;
use anyhow::{Context, Result};
use std::path::PathBuf;

/// Behaviour sentence, trajectory tokens and collisions of each plan in a trajectory file,
/// and planning metrics against ground truth where it is given.
#[derive(Debug, clap::Args)]
pub struct AnalyzeArgs {
    /// The trajectory file (JSON; see `examples/trajectories.json`).
    pub file: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `drivelm analyze`.
pub fn run(args: &AnalyzeArgs) -> Result<()> {
    let input: TrajectoryFile = crate::json::read(&args.file)?;
    let report = analyze(&input).with_context(|| args.file.display().to_string())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", render_text(&report));
    }
    Ok(())
}
