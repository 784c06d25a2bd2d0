//! The subcommands of `drivelm`: each module holds its arguments (clap) and its `run`.

pub mod analyze;
pub mod demo;
pub mod eval_motion;
pub mod generate;
pub mod sim_eval;
pub mod train_motion;
