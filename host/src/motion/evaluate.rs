//! `drivelm eval-motion`: the motion stage against the paper's baselines, side by side, on
//! the val and `ped` splits: L2 at 1 / 2 / 3 s, ADE, FDE, collision rates (oriented boxes
//! against the agents' true futures, and UniAD's grid), behaviour consistency and guard
//! interventions.

use super::baselines::{constant_velocity, CommandMeans};
use super::net::MotionNet;
use super::sample::{BehaviorContext, MotionSample};
use drivelm_core::behavior::BehaviorThresholds;
use drivelm_core::collision::check_collisions;
use drivelm_core::collision::uniad::{
    rasterize_occupancy, uniad_collisions, BevOccupancy, UniadEgoBox,
};
use drivelm_core::metrics::{Averaging, PlanningAccumulator, PlanningFrame, PlanningReport};
use drivelm_core::motion::prefix::prefix;
use drivelm_core::motion::{Arena, GuardFlags};
use drivelm_core::quant::Kernel;
use drivelm_core::{Trajectory, HORIZON};
use rayon::prelude::*;
use serde::Serialize;

/// One method's figures on one split.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// The method.
    pub method: String,
    /// What the method was told: `B*` (ground-truth behaviour), `none`, or `-`.
    pub context: String,
    /// Planning metrics.
    pub planning: PlanningReport,
    /// Share of outputs whose behaviour bins equal the ground-truth behaviour.
    pub behavior_consistency: f64,
    /// Share of requests where the guard replaced the model's trajectory.
    pub guard_interventions: Option<f64>,
    /// The plans scored, one per frame (for `--uniad-frames`).
    #[serde(skip)]
    pub plans: Vec<Trajectory<HORIZON>>,
}

/// All methods on one split.
#[derive(Debug, Clone, Serialize)]
pub struct SplitReport {
    /// Split name.
    pub split: String,
    /// Frames scored.
    pub frames: usize,
    /// One row per method and context.
    pub rows: Vec<Row>,
}

/// Sums of one method over many frames (mergeable, so the scoring runs in parallel).
#[derive(Clone, Default)]
struct Tally {
    planning: PlanningAccumulator,
    consistent: u64,
    interventions: u64,
}

impl Tally {
    fn merge(mut self, o: Tally) -> Tally {
        self.planning.merge(&o.planning);
        self.consistent += o.consistent;
        self.interventions += o.interventions;
        self
    }
}

/// Scores `plans` (one per sample, with the guard's flags when a guard ran), the figures
/// at 1 / 2 / 3 s read as `averaging` says.
pub fn score(
    samples: &[MotionSample],
    plans: &[Trajectory<HORIZON>],
    flags: Option<&[GuardFlags]>,
    averaging: Averaging,
) -> (PlanningReport, f64, Option<f64>) {
    let thresholds = BehaviorThresholds::DRIVELM;
    let tally = samples
        .par_iter()
        .zip(plans.par_iter())
        .enumerate()
        .fold(
            || {
                (
                    Tally::default(),
                    Box::new(std::array::from_fn::<_, HORIZON, _>(|_| {
                        BevOccupancy::new()
                    })),
                )
            },
            |(mut t, mut grids), (i, (s, plan))| {
                let boxes = check_collisions(plan, &s.footprint, s.truth_boxes())
                    .map(|r| r.per_step)
                    .unwrap_or([false; HORIZON]);
                // UniAD's column with UniAD's conventions: its occupancy (vehicles, present
                // steps only) and its fixed ego box, whatever the simulated vehicle.
                let occupancy: Vec<_> = s.uniad_occupancy().collect();
                rasterize_occupancy(&occupancy, &mut grids);
                let uniad = uniad_collisions(plan, &s.future, &grids, &UniadEgoBox::uniad());
                t.planning.record(&PlanningFrame {
                    plan,
                    truth: &s.future,
                    box_collision: boxes,
                    uniad: Some(uniad),
                });
                t.consistent += u64::from(thresholds.classify(plan) == s.behavior);
                if let Some(f) = flags.and_then(|f| f.get(i)) {
                    t.interventions += u64::from(f.intervened());
                }
                (t, grids)
            },
        )
        .map(|(t, _)| t)
        .reduce(Tally::default, Tally::merge);
    let n = samples.len().max(1) as f64;
    let report = tally
        .planning
        .report_with(averaging)
        .unwrap_or(PlanningReport {
            frames: 0,
            averaging,
            l2: [f64::NAN; 3],
            avg_l2: f64::NAN,
            ade: f64::NAN,
            fde: f64::NAN,
            collision: [f64::NAN; 3],
            collision_mean: f64::NAN,
            uniad_point: None,
            uniad_box: None,
            uniad_box_mean: None,
        });
    (
        report,
        tally.consistent as f64 / n,
        flags.map(|_| tally.interventions as f64 / n),
    )
}

fn row(
    method: &str,
    context: &str,
    samples: &[MotionSample],
    plans: &[Trajectory<HORIZON>],
    flags: Option<&[GuardFlags]>,
    averaging: Averaging,
) -> Row {
    let (planning, behavior_consistency, guard_interventions) =
        score(samples, plans, flags, averaging);
    Row {
        method: method.to_string(),
        context: context.to_string(),
        planning,
        behavior_consistency,
        guard_interventions,
        plans: plans.to_vec(),
    }
}

/// The float model's greedy plans.
pub fn float_plans(
    net: &MotionNet,
    samples: &[MotionSample],
    ctx: BehaviorContext,
) -> anyhow::Result<Vec<Trajectory<HORIZON>>> {
    let cfg = net.config();
    let prefixes: Vec<Vec<u32>> = samples
        .iter()
        .map(|s| Ok(prefix(cfg, &s.request(ctx)?).iter().copied().collect()))
        .collect::<anyhow::Result<_>>()?;
    let chunks: Vec<Vec<Vec<u32>>> = prefixes.chunks(512).map(<[_]>::to_vec).collect();
    let decoded = chunks
        .iter()
        .map(|c| net.decode(c))
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(decoded
        .into_iter()
        .flatten()
        .map(|bins| net.tokenizer().decode_bins(&bins))
        .collect())
}

/// The core runtime's plans from a container: the model's trajectories and the guarded
/// ones with their flags; decoding locked to the commanded behaviour when `lock`.
pub fn container_plans(
    bytes: &[u8],
    samples: &[MotionSample],
    ctx: BehaviorContext,
    lock: bool,
) -> anyhow::Result<(
    Vec<Trajectory<HORIZON>>,
    Vec<Trajectory<HORIZON>>,
    Vec<GuardFlags>,
)> {
    let mut pack = Vec::new();
    let planner =
        super::runtime::planner(bytes, Kernel::best(), &mut pack)?.with_behavior_lock(lock);
    let (fl, bl) = planner.model().arena_len();
    let plans: Vec<_> = samples
        .par_iter()
        .map_init(
            || (vec![0.0f32; fl], vec![0u8; bl]),
            |(f, b), s| -> anyhow::Result<_> {
                let req = s
                    .request(ctx)
                    .map_err(|e| anyhow::anyhow!("{}: {e}", s.id))?;
                let p = planner
                    .plan(&req, &mut Arena::new(f, b))
                    .map_err(|e| anyhow::anyhow!("{}: {e}", s.id))?;
                Ok((p.model_trajectory, p.trajectory, p.flags))
            },
        )
        .collect::<anyhow::Result<_>>()?;
    let mut raw = Vec::with_capacity(plans.len());
    let mut guarded = Vec::with_capacity(plans.len());
    let mut flags = Vec::with_capacity(plans.len());
    for (r, g, f) in plans {
        raw.push(r);
        guarded.push(g);
        flags.push(f);
    }
    Ok((raw, guarded, flags))
}

/// Every method on one split.
pub fn evaluate_split(
    split: &str,
    samples: &[MotionSample],
    command_means: &CommandMeans,
    net: &MotionNet,
    containers: &[(String, Vec<u8>)],
    averaging: Averaging,
) -> anyhow::Result<SplitReport> {
    let mut rows = Vec::new();
    let truth: Vec<_> = samples.iter().map(|s| s.future).collect();
    rows.push(row(
        "expert (ground truth)",
        "-",
        samples,
        &truth,
        None,
        averaging,
    ));
    let cm: Vec<_> = samples
        .iter()
        .map(|s| command_means.plan(s.command))
        .collect();
    rows.push(row("Command Mean", "-", samples, &cm, None, averaging));
    let cv: Vec<_> = samples
        .iter()
        .map(|s| constant_velocity(s.ego_speed))
        .collect();
    rows.push(row("constant velocity", "-", samples, &cv, None, averaging));
    for (ctx, name) in [
        (BehaviorContext::GroundTruth, "B*"),
        (BehaviorContext::None, "none"),
    ] {
        rows.push(row(
            "float model (candle)",
            name,
            samples,
            &float_plans(net, samples, ctx)?,
            None,
            averaging,
        ));
        for (label, bytes) in containers {
            // The behaviour lock acts only where a behaviour is commanded.
            let locks: &[bool] = if ctx == BehaviorContext::None {
                &[false]
            } else {
                &[false, true]
            };
            for &lock in locks {
                let (raw, guarded, flags) = container_plans(bytes, samples, ctx, lock)?;
                let locked = if lock { ", locked" } else { "" };
                rows.push(row(
                    &format!("{label} (core runtime{locked})"),
                    name,
                    samples,
                    &raw,
                    None,
                    averaging,
                ));
                rows.push(row(
                    &format!("{label} (core runtime{locked}) + guard"),
                    name,
                    samples,
                    &guarded,
                    Some(&flags),
                    averaging,
                ));
            }
        }
    }
    Ok(SplitReport {
        split: split.to_string(),
        frames: samples.len(),
        rows,
    })
}

/// The table of a split report.
pub fn render(r: &SplitReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "{} ({} frames)", r.split, r.frames);
    let _ = writeln!(
        s,
        "{:<42} {:<5} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>8} {:>8} {:>8} {:>6}",
        "method",
        "beh.",
        "L2 1s",
        "L2 2s",
        "L2 3s",
        "avg L2",
        "ADE",
        "FDE",
        "col box",
        "col grid",
        "beh ok",
        "guard"
    );
    for row in &r.rows {
        let p = &row.planning;
        let _ = writeln!(
            s,
            "{:<42} {:<5} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>7.2}% {:>7.2}% {:>7.1}% {:>6}",
            row.method,
            row.context,
            p.l2[0],
            p.l2[1],
            p.l2[2],
            p.avg_l2,
            p.ade,
            p.fde,
            100.0 * p.collision_mean,
            100.0 * p.uniad_box_mean.unwrap_or(f64::NAN),
            100.0 * row.behavior_consistency,
            row.guard_interventions
                .map_or("-".to_string(), |g| format!("{:.1}%", 100.0 * g)),
        );
    }
    s
}
