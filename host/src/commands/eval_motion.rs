//! `drivelm eval-motion --data DIR --model FILE`.

use crate::motion::baselines::CommandMeans;
use crate::motion::checkpoint;
use crate::motion::data::read_split;
use crate::motion::evaluate::{evaluate_split, render, SplitReport};
use anyhow::{Context, Result};

use std::path::{Path, PathBuf};

/// Evaluates the motion stage on `DIR/val.json` and `DIR/ped.json` (those present): the
/// float model (candle) and the quantized containers run by the core runtime, with and
/// without the guard, with ground-truth behaviour (B*) and without behaviour, beside the
/// paper's baselines (Command Mean, constant velocity) and the expert itself.
#[derive(Debug, clap::Args)]
pub struct EvalMotionArgs {
    /// Folder with the splits (from `drivelm generate`).
    #[arg(long)]
    pub data: PathBuf,
    /// The float checkpoint (safetensors from `drivelm train-motion`).
    #[arg(long)]
    pub model: PathBuf,
    /// Device containers to run (default: `<model stem>-q8_0.dlmc` and `-q4_0.dlmc` next to
    /// the checkpoint, those that exist).
    #[arg(long = "container")]
    pub containers: Vec<PathBuf>,
    /// Print JSON instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Also write the JSON report to this file.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

fn default_containers(model: &Path) -> Vec<PathBuf> {
    let stem = model
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("model");
    ["q8_0", "q4_0"]
        .iter()
        .map(|q| model.with_file_name(format!("{stem}-{q}.dlmc")))
        .filter(|p| p.exists())
        .collect()
}

/// Runs `drivelm eval-motion`.
pub fn run(a: &EvalMotionArgs) -> Result<()> {
    let ck = checkpoint::load(&a.model)?;
    // The Command Mean baseline averages the training futures: the checkpoint records them;
    // older checkpoints fall back on the data folder's train split.
    let command_means: CommandMeans =
        match serde_json::from_value(ck.training["command_means"].clone()) {
            Ok(m) => m,
            Err(_) if a.data.join("train.json").exists() => {
                CommandMeans::fit(&read_split(&a.data, "train")?)
            }
            Err(e) => anyhow::bail!(
                "{}: the checkpoint carries no command means ({e}) and {} has no train.json",
                a.model.display(),
                a.data.display()
            ),
        };
    let paths = if a.containers.is_empty() {
        default_containers(&a.model)
    } else {
        a.containers.clone()
    };
    let mut containers = Vec::new();
    for p in &paths {
        let bytes = std::fs::read(p).with_context(|| format!("{}: cannot read", p.display()))?;
        let label = p
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("container")
            .to_string();
        containers.push((label, bytes));
    }
    let mut reports: Vec<SplitReport> = Vec::new();
    for split in ["val", "ped"] {
        if !a.data.join(format!("{split}.json")).exists() {
            continue;
        }
        let samples = read_split(&a.data, split)?;
        reports.push(evaluate_split(
            split,
            &samples,
            &command_means,
            &ck.net,
            &containers,
        )?);
    }
    anyhow::ensure!(
        !reports.is_empty(),
        "{}: neither val.json nor ped.json found",
        a.data.display()
    );
    let json = serde_json::to_string_pretty(&reports)?;
    if let Some(out) = &a.out {
        crate::atomic::write_atomic(out, |w| Ok(std::io::Write::write_all(w, json.as_bytes())?))?;
    }
    if a.json {
        println!("{json}");
    } else {
        for r in &reports {
            println!("{}", render(r));
        }
        println!("col box: oriented-box collisions with the agents' true futures (mean of 1/2/3 s); col grid: UniAD's obj_box_col");
    }
    Ok(())
}
