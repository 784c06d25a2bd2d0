//! `drivelm train-motion --data DIR --out FILE`.

use crate::motion::data::read_split;
use crate::motion::train::{train, TrainConfig};
use anyhow::Result;
use drivelm_core::motion::MotionConfig;
use std::path::PathBuf;

/// Trains the motion model (trajectory tokens conditioned on behaviour, ego speed, route
/// command and the nearest agents) on `DIR/train.json`, validating on `DIR/val.json`, and
/// writes a safetensors checkpoint that `drivelm-quantize` turns into device containers.
#[derive(Debug, clap::Args)]
pub struct TrainMotionArgs {
    /// Folder with `train.json` and `val.json` (from `drivelm generate`).
    #[arg(long)]
    pub data: PathBuf,
    /// Checkpoint to write (safetensors).
    #[arg(long)]
    pub out: PathBuf,
    /// Optimiser steps.
    #[arg(long, default_value_t = TrainConfig::default().steps)]
    pub steps: usize,
    /// Sequences per step.
    #[arg(long, default_value_t = TrainConfig::default().batch)]
    pub batch: usize,
    /// Peak learning rate.
    #[arg(long, default_value_t = TrainConfig::default().lr)]
    pub lr: f64,
    /// Seed of initialisation and data order.
    #[arg(long, default_value_t = TrainConfig::default().seed)]
    pub seed: u64,
    /// Validate every this many steps.
    #[arg(long, default_value_t = TrainConfig::default().eval_every)]
    pub eval_every: usize,
    /// The last this many steps train through the Q4_0 fake quantizer (0: plain float).
    #[arg(long, default_value_t = TrainConfig::default().qat_steps)]
    pub qat_steps: usize,
    /// Train without the ego speed (as the paper's open-loop models).
    #[arg(long)]
    pub no_ego_state: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `drivelm train-motion`.
pub fn run(a: &TrainMotionArgs) -> Result<()> {
    let train_set = read_split(&a.data, "train")?;
    let val_set = read_split(&a.data, "val")?;
    let footprint = train_set.first().map(|s| s.footprint).ok_or_else(|| {
        anyhow::anyhow!(
            "{}: no training frames",
            a.data.join("train.json").display()
        )
    })?;
    let cfg = MotionConfig {
        use_ego_state: !a.no_ego_state,
        footprint,
        ..MotionConfig::DEFAULT
    };
    let tc = TrainConfig {
        steps: a.steps,
        batch: a.batch,
        lr: a.lr,
        seed: a.seed,
        eval_every: a.eval_every,
        qat_steps: a.qat_steps.min(a.steps),
        ..TrainConfig::default()
    };
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(tc.steps as u64);
        b.set_style(indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} steps {elapsed_precise} (eta {eta}) {msg}",
        )?);
        b
    };
    println!(
        "training on {} frames, validating on {} (d_model {}, {} layers, ego state {})",
        train_set.len(),
        val_set.len(),
        cfg.d_model,
        cfg.n_layers,
        cfg.use_ego_state
    );
    let report = train(cfg, &tc, &train_set, &val_set, &a.out, &bar)?;
    bar.finish_and_clear();
    let last = report.curve.last();
    println!(
        "{} parameters, {} steps in {:.0} s; final loss {:.4}, val ADE {:.3} m; wrote {}",
        report.parameters,
        tc.steps,
        report.seconds,
        last.map_or(f64::NAN, |p| p.train_loss),
        last.map_or(f64::NAN, |p| p.val_ade),
        a.out.display()
    );
    Ok(())
}
