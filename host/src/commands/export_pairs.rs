//! `drivelm export-pairs --data DIR --split train --context graph --out pairs.jsonl`.

use super::agent::{load_frames, RunArgs};
use super::backend::{data_folder, DataArgs};
use crate::agent::export::write_pairs;
use crate::agent::prompt::ContextMode;
use crate::agent::run::ImageResolver;
use anyhow::Result;
use std::path::PathBuf;

/// Writes teacher-forcing pairs (prompt with ground-truth context, answer, image paths) as
/// JSON lines, for training any model on the graph.
#[derive(Debug, clap::Args)]
pub struct ExportPairsArgs {
    /// The data (`--split` defaults to `train`).
    #[command(flatten)]
    pub data: DataArgs,
    /// Which parents' ground-truth answers each prompt holds (`gt` is `graph`).
    #[arg(long, value_enum, default_value_t = ContextMode::Graph)]
    pub context: ContextMode,
    /// Question selection, image options and `--ego-state` (the motion options, `--system`,
    /// `--chunk` and `--quiet` do not apply; `--behavior-context` is refused).
    #[command(flatten)]
    pub run: RunArgs,
    /// The JSON-lines file to write (atomically).
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `drivelm export-pairs`.
pub fn run(a: &ExportPairsArgs) -> Result<()> {
    if a.run.behavior_context.is_some() {
        anyhow::bail!(
            "drivelm export-pairs writes each QA's prompt with every context parent the mode gives: \
             --behavior-context does not apply"
        );
    }
    let file = a.data.file("train")?;
    let loaded = load_frames(&file, &a.run)?;
    let images = ImageResolver {
        root: a
            .run
            .image_root
            .clone()
            .unwrap_or_else(|| data_folder(&file)),
        prefixes: a.run.image_prefixes.clone(),
    };
    let done = write_pairs(&loaded.frames, a.context, a.run.ego_state, &images, &a.out)?;
    super::warn_all(&done.issues);
    println!(
        "{}: {} pairs from {} frames ({} context{}{})",
        a.out.display(),
        done.pairs,
        loaded.frames.len(),
        a.context.name(),
        if a.run.ego_state { ", ego state" } else { "" },
        if done.issues.is_empty() {
            String::new()
        } else {
            format!("; {} warnings", done.issues.len())
        }
    );
    Ok(())
}
