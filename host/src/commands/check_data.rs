//! `drivelm check-data FILE [--examples N] [--json]`.

use anyhow::{bail, Result};
use std::path::PathBuf;

/// Answers of a key frame that contradict each other, per rule; fails on any.
#[derive(Debug, clap::Args)]
pub struct CheckDataArgs {
    /// A DriveLM JSON file (DriveLM-CARLA node ids; files without them check nothing).
    pub file: PathBuf,
    /// Examples printed per rule.
    #[arg(long, default_value_t = 3)]
    pub examples: usize,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `drivelm check-data`; an error (exit status 1) when a rule finds a contradiction.
pub fn run(args: &CheckDataArgs) -> Result<()> {
    let data = crate::dataset::read_dataset(&args.file)?;
    let report = crate::datacheck::check(&data, args.examples);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.render());
    }
    let n = report.contradictions();
    if n > 0 {
        bail!(
            "{}: {n} contradictions in {} checks",
            args.file.display(),
            report.checked()
        );
    }
    Ok(())
}
