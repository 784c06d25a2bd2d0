//! The subcommands of `drivelm`: each module holds its arguments (clap) and its `run`.

pub mod analyze;
pub mod generate;
pub mod sim_eval;
