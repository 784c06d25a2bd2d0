//! The `drivelm` command.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use drivelm::analyze::{analyze, render_text};
use drivelm::trajectory_file::TrajectoryFile;
use std::path::PathBuf;
use std::process::ExitCode;

/// DriveLM-RS: graph visual question answering for driving, with an onboard motion stage.
#[derive(Debug, Parser)]
#[command(name = "drivelm", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Behaviour sentence, trajectory tokens and collisions of each plan in a trajectory
    /// file, and planning metrics against ground truth where it is given.
    Analyze {
        /// The trajectory file (JSON; see `examples/trajectories.json`).
        file: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // `{:#}` prints the whole cause chain on one line; no backtrace for input errors.
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Analyze { file, json } => {
            let input: TrajectoryFile = drivelm::json::read(&file)?;
            let report = analyze(&input).with_context(|| format!("{}", file.display()))?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print!("{}", render_text(&report));
            }
        }
    }
    Ok(())
}
