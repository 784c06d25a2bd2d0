//! `drivelm ablate --data DIR --backend prior --prior FILE`: the context ablation, the
//! analogue of the DriveLM paper's Table 2 (DriveLM-Agent with no / chain / graph context)
//! and of its CARLA-ped table: behaviour accuracy (overall, speed, steering) and the motion
//! stage's L2 / ADE / collisions for each context mode, on `val` and `ped`, with Command
//! Mean and the ground-truth behaviour (B*) beside them.

use super::agent::{load_frames, read_container, run_job, RunArgs};
use super::backend::{BackendArgs, DataArgs};
use crate::agent::prompt::{ContextMode, QuestionWise};
use crate::motion::baselines::CommandMeans;
use crate::motion::data::read_split;
use crate::motion::evaluate::{container_plans, score};
use crate::motion::sample::BehaviorContext;
use anyhow::{bail, Context, Result};
use drivelm_core::behavior::BehaviorAccuracyReport;
use drivelm_core::metrics::Averaging;
use drivelm_core::metrics::PlanningReport;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Runs the agent in every context mode on each split and prints one table.
#[derive(Debug, clap::Args)]
pub struct AblateArgs {
    /// Folder of a generated data set (`--split` is ignored: see `--splits`).
    #[command(flatten)]
    pub data: DataArgs,
    /// The splits to run, those of the folder that exist.
    #[arg(long, value_delimiter = ',', default_value = "val,ped")]
    pub splits: Vec<String>,
    /// The backend.
    #[command(flatten)]
    pub backend: BackendArgs,
    /// Run options (`--questions` defaults to every QA of the graph).
    #[command(flatten)]
    pub run: RunArgs,
    /// The float motion checkpoint whose training record holds the Command Mean baseline.
    #[arg(long, default_value = "models/motion.safetensors")]
    pub model: PathBuf,
    /// Also the paper's question-wise ablation (its Table 3): `graph` mode with the
    /// behaviour question's context limited to P1, then P1 + P2 (P1 + P2 + P3 is the
    /// `graph` row).
    #[arg(long)]
    pub question_wise: bool,
    /// Folder of the runs (`<split>-<mode>` each, resumable) and `ablation.json`.
    #[arg(long, default_value = "target/ablate")]
    pub out: PathBuf,
}

/// One row of the table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AblationRow {
    /// The split.
    pub split: String,
    /// The method (`Command Mean`, the backend, `ground-truth behaviour`).
    pub method: String,
    /// The context mode, or `-`.
    pub context: String,
    /// Behaviour accuracy, where the method answers B.
    pub behavior: Option<BehaviorAccuracyReport>,
    /// Motion metrics.
    pub planning: PlanningReport,
    /// Share of plans whose bins equal the true behaviour.
    pub behavior_consistency: f64,
}

fn command_means(model: &Path) -> Result<CommandMeans> {
    let ck = crate::motion::checkpoint::load(model)?;
    serde_json::from_value(ck.training["command_means"].clone()).with_context(|| {
        format!(
            "{}: no command means in the training record",
            model.display()
        )
    })
}

fn baselines(
    dir: &Path,
    split: &str,
    means: &CommandMeans,
    container: Option<&[u8]>,
) -> Result<Vec<AblationRow>> {
    let samples = read_split(dir, split)?;
    let cm: Vec<_> = samples.iter().map(|s| means.plan(s.command)).collect();
    let (planning, behavior_consistency, _) = score(&samples, &cm, None, Averaging::Uniad);
    let mut rows = vec![AblationRow {
        split: split.to_string(),
        method: "Command Mean".into(),
        context: "-".into(),
        behavior: None,
        planning,
        behavior_consistency,
    }];
    if let Some(bytes) = container {
        let (_, guarded, flags) =
            container_plans(bytes, &samples, BehaviorContext::GroundTruth, false)?;
        let (planning, behavior_consistency, _) =
            score(&samples, &guarded, Some(&flags), Averaging::Uniad);
        rows.push(AblationRow {
            split: split.to_string(),
            method: "ground-truth behaviour (B*)".into(),
            context: "-".into(),
            behavior: None,
            planning,
            behavior_consistency,
        });
    }
    Ok(rows)
}

/// The table as text.
pub fn render(rows: &[AblationRow]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<5} {:<30} {:<14} {:>7} {:>7} {:>7} {:>6} {:>6} {:>6} {:>6} {:>6} {:>8} {:>8}",
        "split",
        "method",
        "context",
        "beh %",
        "speed %",
        "steer %",
        "L2 1s",
        "L2 2s",
        "L2 3s",
        "avg L2",
        "ADE",
        "col box",
        "col grid"
    );
    let pct = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{:.2}", 100.0 * v));
    for r in rows {
        let p = &r.planning;
        let _ = writeln!(
            s,
            "{:<5} {:<30} {:<14} {:>7} {:>7} {:>7} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>7.2}% {:>7.2}%",
            r.split,
            r.method,
            r.context,
            pct(r.behavior.map(|b| b.overall)),
            pct(r.behavior.map(|b| b.speed)),
            pct(r.behavior.map(|b| b.steer)),
            p.l2[0],
            p.l2[1],
            p.l2[2],
            p.avg_l2,
            p.ade,
            100.0 * p.collision_mean,
            100.0 * p.uniad_box_mean.unwrap_or(f64::NAN)
        );
    }
    s
}

/// Runs `drivelm ablate`.
pub fn run(a: &AblateArgs) -> Result<()> {
    let Some(dir) = &a.data.data else {
        bail!("drivelm ablate reads a generated data folder: give --data DIR");
    };
    if a.run.behavior_context.is_some() {
        bail!("drivelm ablate runs every context mode: for the question-wise rows, give --question-wise instead of --behavior-context");
    }
    let backend = a
        .backend
        .build_for_run(super::backend::EgoPrompts::Flag(a.run.ego_state))?;
    let container = read_container(&a.run)?;
    let means = command_means(&a.model)?;
    let mut rows = Vec::new();
    for split in &a.splits {
        let file = dir.join(format!("{split}.json"));
        if !file.exists() {
            continue;
        }
        let loaded = load_frames(&file, &a.run)?;
        let mut split_rows = baselines(dir, split, &means, container.as_deref())?;
        // Every mode, then the question-wise rows (graph mode, B's context limited).
        let mut runs: Vec<(ContextMode, Option<QuestionWise>)> =
            ContextMode::ALL.iter().map(|&m| (m, None)).collect();
        if a.question_wise {
            runs.extend(
                [QuestionWise::P1, QuestionWise::P2].map(|l| (ContextMode::Graph, Some(l))),
            );
        }
        for (mode, limit) in runs {
            let (name, context) = match limit {
                None => (mode.name().to_string(), mode.name().to_string()),
                Some(l) => (
                    format!(
                        "{}-b-{}",
                        mode.name(),
                        l.label().to_lowercase().replace('+', "")
                    ),
                    format!("{} B<-{}", mode.name(), l.label()),
                ),
            };
            let out = a.out.join(format!("{split}-{name}"));
            let run = RunArgs {
                behavior_context: limit,
                ..a.run.clone()
            };
            let o = run_job(
                &loaded,
                backend.as_ref(),
                mode,
                &run,
                out,
                container.as_deref(),
            )?;
            let sum = &o.scores.summary;
            let Some(m) = &sum.motion else {
                bail!(
                    "{}: no frame was planned (no motion records?)",
                    file.display()
                );
            };
            split_rows.insert(
                split_rows.len() - usize::from(container.is_some()),
                AblationRow {
                    split: split.clone(),
                    method: backend.name(),
                    context,
                    behavior: sum.behavior.accuracy,
                    planning: m.planning,
                    behavior_consistency: m.behavior_consistency,
                },
            );
        }
        rows.extend(split_rows);
    }
    if rows.is_empty() {
        bail!(
            "{}: none of the splits {:?} exists",
            dir.display(),
            a.splits
        );
    }
    crate::atomic::write_json_atomic(&a.out.join("ablation.json"), &rows)?;
    print!("{}", render(&rows));
    println!(
        "beh: behaviour accuracy of the B answers; motion: {} with the guard, planned from the \
         answered behaviour; avg L2: mean of L2 at 1 / 2 / 3 s; ADE: mean over the 6 waypoints; \
         col box: oriented boxes vs the agents' true futures; col grid: UniAD's obj_box_col \
         (vehicles only, UniAD's ego box). Runs and ablation.json in {}",
        a.run.container.display(),
        a.out.display()
    );
    Ok(())
}
