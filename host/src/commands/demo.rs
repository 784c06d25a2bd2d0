//! `drivelm demo`: the main job. Generates a small val split and a `ped` split with the
//! built-in simulator, then evaluates the shipped motion model (float, Q8_0 and Q4_0
//! containers run by the core runtime, with the guard) beside the paper's baselines.
//! Needs no network: the models ship in `models/`.

use super::eval_motion::{self, EvalMotionArgs};
use crate::gvqa_gen::generate::generate;
use crate::gvqa_gen::splits::Split;
use anyhow::{Context, Result};
use std::path::PathBuf;

/// Generate a small val and ped split and evaluate the shipped motion model on them.
#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Where the generated splits go.
    #[arg(long, default_value = "target/demo")]
    pub out: PathBuf,
    /// Folder of the shipped models (`motion.safetensors`, `motion-q8_0.dlmc`, `motion-q4_0.dlmc`).
    #[arg(long, default_value = "models")]
    pub models: PathBuf,
    /// Val scenes to generate.
    #[arg(long, default_value_t = 6)]
    pub val_scenes: u64,
    /// Ped scenes to generate.
    #[arg(long, default_value_t = 12)]
    pub ped_scenes: u64,
    /// Seed of the generated scenes.
    #[arg(long, default_value_t = 2026)]
    pub seed: u64,
}

/// Runs `drivelm demo`.
pub fn run(a: &DemoArgs) -> Result<()> {
    let model = a.models.join("motion.safetensors");
    anyhow::ensure!(
        model.exists(),
        "{}: shipped model not found (run from the repository root, or pass --models)",
        model.display()
    );
    let started = std::time::Instant::now();
    for (split, scenes) in [(Split::Val, a.val_scenes), (Split::Ped, a.ped_scenes)] {
        let stats = generate(split, scenes, a.seed, &a.out, |_| {})
            .with_context(|| format!("generating the {} split", split.name()))?;
        println!(
            "generated {}: {} scenes, {} key frames ({:.1} s)",
            split.name(),
            scenes,
            stats.key_frames,
            started.elapsed().as_secs_f64()
        );
    }
    eval_motion::run(&EvalMotionArgs {
        data: a.out.clone(),
        model,
        containers: Vec::new(),
        json: false,
        out: Some(a.out.join("eval-motion.json")),
    })?;
    println!(
        "done in {:.1} s; JSON report in {}",
        started.elapsed().as_secs_f64(),
        a.out.join("eval-motion.json").display()
    );
    Ok(())
}
