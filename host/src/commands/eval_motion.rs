//! `drivelm eval-motion --data DIR --model FILE`.

use crate::motion::baselines::CommandMeans;
use crate::motion::checkpoint;
use crate::motion::data::read_split;
use crate::motion::evaluate::{evaluate_split, render, SplitReport};
use crate::motion::uniad_frames;
use anyhow::{Context, Result};
use drivelm_core::metrics::Averaging;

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
    /// How the figures at 1 / 2 / 3 s are read: `uniad` (the value at that step) or
    /// `stp3` (the mean over the steps up to it).
    #[arg(long, default_value = "uniad", value_parser = parse_averaging)]
    pub averaging: Averaging,
    /// Also write the inputs of UniAD's metric (every agent's class and annotated corners,
    /// the truth and each row's plans) to this file, for the reference port in
    /// `scripts/uniad_reference.py`.
    #[arg(long)]
    pub uniad_frames: Option<PathBuf>,
}

/// What the table's columns mean.
const LEGEND: &str = "avg L2: mean of L2 at 1 / 2 / 3 s (UniAD's Avg.); ADE: mean L2 over the 6 waypoints; FDE: L2 at 3 s.
col box: the simulator's ego footprint as an oriented box against every agent's true future (an agent that leaves is held at its last box), mean of 1 / 2 / 3 s.
col grid: UniAD's obj_box_col with UniAD's conventions: vehicle classes only, agents absent where not annotated, its 4.084 x 1.85 m ego box 0.5 m ahead, boxes drawn as cv2.fillPoly draws them; mean of 1 / 2 / 3 s.
Figures at t read the `{averaging}` way (uniad: the value at t; stp3: the mean up to t).";

/// Parses `--averaging`.
pub fn parse_averaging(s: &str) -> Result<Averaging, String> {
    Averaging::from_name(s).ok_or_else(|| format!("`{s}`: expected `uniad` or `stp3`"))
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
    let mut dumps = Vec::new();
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
            a.averaging,
        )?);
        if a.uniad_frames.is_some() {
            if let Some(r) = reports.last() {
                dumps.push(uniad_frames::split(split, &samples, &r.rows));
            }
        }
    }
    anyhow::ensure!(
        !reports.is_empty(),
        "{}: neither val.json nor ped.json found",
        a.data.display()
    );
    let json = serde_json::to_string_pretty(&reports)?;
    if let Some(path) = &a.uniad_frames {
        uniad_frames::write(path, &dumps)?;
    }
    if let Some(out) = &a.out {
        crate::atomic::write_atomic(out, |w| Ok(std::io::Write::write_all(w, json.as_bytes())?))?;
    }
    if a.json {
        println!("{json}");
    } else {
        for r in &reports {
            println!("{}", render(r));
        }
        println!("{}", LEGEND.replace("{averaging}", a.averaging.name()));
    }
    Ok(())
}
