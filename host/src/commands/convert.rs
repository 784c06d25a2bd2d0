//! `drivelm convert --input test.json --out test_eval.json [--seed N]`: the multiple-choice
//! evaluation file.

use crate::eval::convert::{self, SeededPicker};
use anyhow::Result;
use std::path::PathBuf;

/// Which moving-status option list to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MovingStatusOptions {
    /// The current official list (7 options, with "Drive backward.").
    Current,
    /// The 6-option list the released test_eval.json was built with.
    Released,
}

/// Turns moving-status and behaviour QAs into 4-way multiple choice, as the official
/// `convert_data.py`, with a seeded draw of the options.
#[derive(Debug, clap::Args)]
pub struct ConvertArgs {
    /// A challenge file in test.json format (from `drivelm extract`).
    #[arg(long)]
    pub input: PathBuf,
    /// Where to write the evaluation file (test_eval.json format); written atomically.
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of the option draw (the official script is unseeded).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Moving-status option list.
    #[arg(long, value_enum, default_value_t = MovingStatusOptions::Current)]
    pub moving_status_options: MovingStatusOptions,
}

/// Runs `drivelm convert`.
pub fn run(args: &ConvertArgs) -> Result<()> {
    let data = crate::dataset::read_dataset(&args.input)?;
    let list: &[&str] = match args.moving_status_options {
        MovingStatusOptions::Current => &convert::MOVING_STATUS_OPTIONS,
        MovingStatusOptions::Released => &convert::MOVING_STATUS_OPTIONS_2024_03_05,
    };
    let out = convert::convert(&data, list, &mut SeededPicker::new(args.seed))
        .map_err(|e| e.context(args.input.display().to_string()))?;
    crate::dataset::write_dataset(&args.out, &out)
}
