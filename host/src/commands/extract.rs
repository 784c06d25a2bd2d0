//! `drivelm extract --input train.json --out test.json`: the challenge's QA subset.

use crate::eval::convert;
use anyhow::Result;
use std::path::PathBuf;

/// Selects each frame's challenge QAs and tags them, as the official `extract_data.py`.
#[derive(Debug, clap::Args)]
pub struct ExtractArgs {
    /// DriveLM-nuScenes v1.1 train or val JSON.
    #[arg(long)]
    pub input: PathBuf,
    /// Where to write the challenge file (test.json format); written atomically.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `drivelm extract`.
pub fn run(args: &ExtractArgs) -> Result<()> {
    let data = crate::dataset::read_dataset(&args.input)?;
    let out = convert::extract(&data);
    crate::dataset::write_dataset(&args.out, &out)?;
    let (frames, qas) = out
        .values()
        .flat_map(|s| s.key_frames.values())
        .fold((0usize, 0usize), |(f, q), frame| {
            (f + 1, q + frame.qa.len())
        });
    eprintln!(
        "{}: {frames} frames, {qas} questions selected",
        args.out.display()
    );
    Ok(())
}
