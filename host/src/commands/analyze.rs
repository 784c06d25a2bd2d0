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
    /// How the planning figures at 1 / 2 / 3 s are read: `uniad` or `stp3`.
    #[arg(long, default_value = "uniad", value_parser = super::eval_motion::parse_averaging)]
    pub averaging: drivelm_core::metrics::Averaging,
    /// Also write the inputs of UniAD's metric (agents' classes and corners, truths, plans)
    /// to this file, for the reference port in `scripts/uniad_reference.py`.
    #[arg(long)]
    pub uniad_frames: Option<PathBuf>,
}

/// Runs `drivelm analyze`.
pub fn run(args: &AnalyzeArgs) -> Result<()> {
    let input: TrajectoryFile = crate::json::read(&args.file)?;
    let report =
        analyze(&input, args.averaging).with_context(|| args.file.display().to_string())?;
    if let Some(path) = &args.uniad_frames {
        let inputs = crate::analyze::uniad_inputs(&input, &report)
            .with_context(|| args.file.display().to_string())?;
        crate::motion::uniad_frames::write(path, std::slice::from_ref(&inputs))?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", render_text(&report));
    }
    Ok(())
}
