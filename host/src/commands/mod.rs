//! The subcommands of `drivelm`: each module holds its arguments (clap) and its `run`.

pub mod ablate;
pub mod agent;
pub mod analyze;
pub mod ask;
pub mod backend;
pub mod check_data;
pub mod convert;
pub mod demo;
pub mod drive;
pub mod eval;
pub mod eval_motion;
pub mod export_pairs;
pub mod extract;
pub mod fit_prior;
pub mod generate;
pub mod report;
pub mod serve;
pub mod sim_eval;
pub mod train_motion;
pub mod train_tokenizer;
pub mod train_vlm;

/// Most warnings a command prints one by one; the rest are counted.
const WARNINGS_SHOWN: usize = 10;

/// Prints `messages` to standard error as warnings: the first [`WARNINGS_SHOWN`] in full,
/// then how many more there are.
pub(crate) fn warn_all(messages: &[String]) {
    for m in messages.iter().take(WARNINGS_SHOWN) {
        eprintln!("warning: {m}");
    }
    if messages.len() > WARNINGS_SHOWN {
        eprintln!("warning: ... and {} more", messages.len() - WARNINGS_SHOWN);
    }
}
