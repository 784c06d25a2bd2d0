//! `drivelm demo`: the main job, end to end on freshly generated data and without network.
//!
//! 1. generate small `train`, `val` and `ped` splits with the built-in simulator;
//! 2. fit the `prior` backend on `train` (the best local backend until a local model lands);
//! 3. run the agent on `val` with the challenge's questions and graph context, plan the
//!    motion with the shipped Q4_0 container, and score `output.json` with `drivelm eval`;
//! 4. the context ablation (none / chain / graph / gt) on `val` and `ped`, beside Command
//!    Mean and the ground-truth behaviour;
//! 5. the motion stage's own table (`eval-motion`: float, Q8_0, Q4_0, with and without the
//!    guard, beside the baselines);
//! 6. an HTML report of the graph-context run on `val`.
//!
//! The splits' seeds never meet: the prior and the motion model never saw val or ped.

use super::ablate::{self, AblateArgs};
use super::agent::{self, RunArgs};
use super::backend::{BackendArgs, BackendKind, DataArgs};
use super::eval_motion::{self, EvalMotionArgs};
use crate::agent::prompt::ContextMode;
use crate::gvqa_gen::generate::generate;
use crate::gvqa_gen::splits::Split;
use anyhow::{Context, Result};
use clap::Parser;
use std::path::PathBuf;

/// Generate small splits, answer the GVQA graph with the prior, plan, score, ablate and
/// write a report.
#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Where the splits, runs and report go.
    #[arg(long, default_value = "target/demo")]
    pub out: PathBuf,
    /// Folder of the shipped models (`motion.safetensors`, `motion-q8_0.dlmc`, `motion-q4_0.dlmc`).
    #[arg(long, default_value = "models")]
    pub models: PathBuf,
    /// Train scenes (the prior is fitted on them).
    #[arg(long, default_value_t = 6)]
    pub train_scenes: u64,
    /// Val scenes.
    #[arg(long, default_value_t = 2)]
    pub val_scenes: u64,
    /// Ped scenes.
    #[arg(long, default_value_t = 8)]
    pub ped_scenes: u64,
    /// Seed of the generated scenes.
    #[arg(long, default_value_t = 2026)]
    pub seed: u64,
    /// Key frames shown in the HTML report.
    #[arg(long, default_value_t = 40)]
    pub report_frames: usize,
}

/// Run options as `drivelm agent` would parse them from `args`.
fn run_args(args: &[&str]) -> Result<RunArgs> {
    #[derive(Parser)]
    struct Wrapper {
        #[command(flatten)]
        run: RunArgs,
    }
    let argv = std::iter::once("demo").chain(args.iter().copied());
    Ok(Wrapper::try_parse_from(argv)?.run)
}

/// Runs `drivelm demo`.
pub fn run(a: &DemoArgs) -> Result<()> {
    let model = a.models.join("motion.safetensors");
    let container = a.models.join("motion-q4_0.dlmc");
    anyhow::ensure!(
        model.exists() && container.exists(),
        "{}: shipped models not found (run from the repository root, or pass --models)",
        a.models.display()
    );
    let started = std::time::Instant::now();
    // The demo shows the whole chain running: runs left by an earlier demo (perhaps of an
    // older version) would be resumed, that is skipped, so they are started afresh.
    let runs = a.out.join("runs");
    if runs.exists() {
        std::fs::remove_dir_all(&runs).with_context(|| {
            format!("{}: cannot remove the earlier demo's runs", runs.display())
        })?;
    }
    let data = a.out.join("data");
    for (split, scenes) in [
        (Split::Train, a.train_scenes),
        (Split::Val, a.val_scenes),
        (Split::Ped, a.ped_scenes),
    ] {
        let stats = generate(split, scenes, a.seed, &data, |_| {})
            .with_context(|| format!("generating the {} split", split.name()))?;
        println!(
            "generated {}: {} scenes, {} key frames, {} QAs ({:.1} s)",
            split.name(),
            scenes,
            stats.key_frames,
            stats.qas,
            started.elapsed().as_secs_f64()
        );
    }
    let prior = a.out.join("prior.json");
    super::fit_prior::run(&super::fit_prior::FitPriorArgs {
        data: DataArgs {
            data: Some(data.clone()),
            split: Some("train".into()),
            input: None,
        },
        out: prior.clone(),
    })?;
    let backend = BackendArgs {
        backend: BackendKind::Prior,
        prior: Some(prior),
        ..BackendArgs::defaults()?
    };
    let container_arg = container.display().to_string();

    println!("\n== the agent on val: challenge questions, graph context, motion from the answers");
    let run = run_args(&[
        "--questions",
        "challenge",
        "--container",
        &container_arg,
        "--quiet",
    ])?;
    let val = data.join("val.json");
    let loaded = agent::load_frames(&val, &run)?;
    let prior_backend = backend.build()?;
    let bytes = agent::read_container(&run)?;
    let challenge_dir = a.out.join("runs/val-challenge-graph");
    let outcome = agent::run_job(
        &loaded,
        prior_backend.as_ref(),
        ContextMode::Graph,
        &run,
        challenge_dir.clone(),
        bytes.as_deref(),
    )?;
    agent::print_outcome(&outcome, &challenge_dir);

    println!("\n== context ablation (every QA of the graph), val and ped");
    let ablate_dir = a.out.join("runs/ablate");
    ablate::run(&AblateArgs {
        data: DataArgs {
            data: Some(data.clone()),
            split: None,
            input: None,
        },
        splits: vec!["val".into(), "ped".into()],
        backend: backend.clone(),
        run: run_args(&["--container", &container_arg, "--quiet"])?,
        model: model.clone(),
        question_wise: false,
        out: ablate_dir.clone(),
    })?;

    println!("\n== the motion stage beside its baselines (ground-truth or no behaviour)");
    eval_motion::run(&EvalMotionArgs {
        data: data.clone(),
        model,
        containers: Vec::new(),
        json: false,
        out: Some(a.out.join("eval-motion.json")),
        averaging: drivelm_core::metrics::Averaging::Uniad,
        uniad_frames: None,
    })?;

    let report = a.out.join("report.html");
    super::report::run(&super::report::ReportArgs {
        run: ablate_dir.join("val-graph"),
        out: report.clone(),
        limit: Some(a.report_frames),
    })?;
    println!(
        "\ndone in {:.1} s; report: {}",
        started.elapsed().as_secs_f64(),
        report.display()
    );
    Ok(())
}
