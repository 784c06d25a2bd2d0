//! `drivelm analyze`: each plan's behaviour sentence, trajectory tokens and collisions, and
//! planning metrics against ground truth where the file gives it.

use crate::motion::sample::uniad_vehicle;
use crate::motion::uniad_frames::{
    corners, points, AgentCorners, EgoBoxSize, FrameInputs, RowInputs, SplitInputs,
};
use crate::trajectory_file::{TrajectoryCase, TrajectoryFile};
use drivelm_core::behavior::{Behavior, BehaviorAccuracy, BehaviorAccuracyReport};
use drivelm_core::collision::uniad::{
    rasterize_occupancy, uniad_collisions, BevOccupancy, OccupancyForecast, UniadCollisions,
    UniadEgoBox,
};
use drivelm_core::collision::{check_collisions, AgentForecast};
use drivelm_core::metrics::{Averaging, PlanningAccumulator, PlanningFrame, PlanningReport};
use drivelm_core::{HORIZON, STEP_SECONDS};
use serde::Serialize;

/// What `analyze` found for one plan.
#[derive(Debug, Clone, Serialize)]
pub struct Analysis {
    /// The case's id.
    pub id: String,
    /// Behaviour bins of the plan.
    pub behavior: Behavior,
    /// The DriveLM sentence.
    pub sentence: String,
    /// Mean per-step displacement `[dx, dy]`, metres per 0.5 s.
    pub mean_step: [f64; 2],
    /// Token ids, SOT first.
    pub tokens: Vec<u32>,
    /// Coordinates the tokenizer clamped into its range.
    pub clamped: u16,
    /// The first collision, if any.
    pub collision: Option<CollisionInfo>,
    /// Behaviour of the ground truth, when given.
    pub truth_behavior: Option<Behavior>,
    /// L2 error at each step against the truth, metres.
    pub l2: Option<[f64; HORIZON]>,
    /// UniAD's grid flags at each step, when the truth is given.
    pub uniad: Option<UniadFlags>,
}

/// UniAD's per-step grid collision flags of one plan.
#[derive(Debug, Clone, Serialize)]
pub struct UniadFlags {
    /// `obj_col`: the waypoint's cell is occupied (false on excluded steps).
    pub point: [bool; HORIZON],
    /// `obj_box_col`: the ego box covers an occupied cell (false on excluded steps).
    pub boxed: [bool; HORIZON],
    /// The ground truth's own box collides, so the step is not scored.
    pub excluded: [bool; HORIZON],
}

impl From<UniadCollisions<HORIZON>> for UniadFlags {
    fn from(u: UniadCollisions<HORIZON>) -> Self {
        UniadFlags {
            point: u.point,
            boxed: u.boxed,
            excluded: u.excluded,
        }
    }
}

/// A collision, by step, time and agent id.
#[derive(Debug, Clone, Serialize)]
pub struct CollisionInfo {
    /// Waypoint index.
    pub step: usize,
    /// Seconds ahead.
    pub seconds: f32,
    /// The agent's id.
    pub agent: String,
}

/// Totals over the file.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Plans analysed.
    pub trajectories: usize,
    /// Plans that collide.
    pub colliding: usize,
    /// Plans the tokenizer clamped.
    pub clamped: usize,
    /// Planning metrics over the plans with ground truth.
    pub planning: Option<PlanningReport>,
    /// Behaviour of plans against their truth's behaviour.
    pub behavior: Option<BehaviorAccuracyReport>,
}

/// Analysis of a whole file.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Per plan, in file order.
    pub trajectories: Vec<Analysis>,
    /// Totals.
    pub summary: Summary,
}

/// A case whose agents are invalid.
#[derive(Debug, thiserror::Error)]
#[error("trajectories[{index}] ({id}): agents[{agent}] ({agent_id}): {message}")]
pub struct AnalyzeError {
    /// Position of the case.
    pub index: usize,
    /// Its id.
    pub id: String,
    /// Position of the agent.
    pub agent: usize,
    /// The agent's id.
    pub agent_id: String,
    /// What is wrong.
    pub message: String,
}

fn forecasts(
    index: usize,
    case: &TrajectoryCase,
) -> Result<Vec<AgentForecast<HORIZON>>, AnalyzeError> {
    case.agents
        .iter()
        .enumerate()
        .map(|(j, a)| {
            a.forecast().map_err(|message| AnalyzeError {
                index,
                id: case.id.clone(),
                agent: j,
                agent_id: a.id.clone(),
                message,
            })
        })
        .collect()
}

/// Analyses every case of `file`, the planning figures at 1 / 2 / 3 s read as `averaging`
/// says.
pub fn analyze(file: &TrajectoryFile, averaging: Averaging) -> Result<Report, AnalyzeError> {
    let thresholds = file.config.thresholds.unwrap_or_default();
    let tokenizer = file.config.tokenizer.unwrap_or_default();
    let footprint = file.config.footprint.unwrap_or_default();
    let uniad_box = file
        .config
        .uniad_footprint
        .map_or_else(UniadEgoBox::uniad, |f| UniadEgoBox::from_footprint(&f));
    let mut grids: Box<[BevOccupancy; HORIZON]> =
        Box::new(std::array::from_fn(|_| BevOccupancy::new()));
    let mut planning = PlanningAccumulator::new();
    let mut behavior_acc = BehaviorAccuracy::new();
    let mut out = Vec::with_capacity(file.trajectories.len());

    for (index, case) in file.trajectories.iter().enumerate() {
        let agents = forecasts(index, case)?;
        let behavior = thresholds.classify(&case.plan);
        let (dx, dy) = case.plan.mean_step();
        let encoded = tokenizer.encode(&case.plan);
        let collisions =
            check_collisions(&case.plan, &footprint, &agents).map_err(|e| AnalyzeError {
                index,
                id: case.id.clone(),
                agent: 0,
                agent_id: "<ego footprint>".into(),
                message: e.to_string(),
            })?;
        let collision = collisions.first.map(|c| CollisionInfo {
            step: c.step,
            seconds: (c.step + 1) as f32 * STEP_SECONDS,
            agent: case
                .agents
                .get(c.agent)
                .map(|a| a.id.clone())
                .unwrap_or_default(),
        });
        let mut l2 = None;
        let mut truth_behavior = None;
        let mut uniad_flags = None;
        if let Some(truth) = &case.truth {
            // UniAD's occupancy holds vehicles only; an agent without a class is one.
            let occupancy: Vec<OccupancyForecast<HORIZON>> = case
                .agents
                .iter()
                .zip(&agents)
                .filter(|(spec, _)| spec.class.as_deref().is_none_or(uniad_vehicle))
                .map(|(_, f)| OccupancyForecast::from(f))
                .collect();
            rasterize_occupancy(&occupancy, &mut grids);
            let uniad = uniad_collisions(&case.plan, truth, &grids, &uniad_box);
            uniad_flags = Some(UniadFlags::from(uniad));
            planning.record(&PlanningFrame {
                plan: &case.plan,
                truth,
                box_collision: collisions.per_step,
                uniad: Some(uniad),
            });
            let tb = thresholds.classify(truth);
            behavior_acc.record(Some(behavior), tb);
            truth_behavior = Some(tb);
            l2 = Some(std::array::from_fn(|i| {
                case.plan.points()[i].distance_f64(truth.points()[i])
            }));
        }
        out.push(Analysis {
            id: case.id.clone(),
            behavior,
            sentence: behavior.sentence().to_string(),
            mean_step: [dx, dy],
            tokens: encoded.tokens().collect(),
            clamped: encoded.clamped.count,
            collision,
            truth_behavior,
            l2,
            uniad: uniad_flags,
        });
    }
    let summary = Summary {
        trajectories: out.len(),
        colliding: out.iter().filter(|a| a.collision.is_some()).count(),
        clamped: out.iter().filter(|a| a.clamped > 0).count(),
        planning: planning.report_with(averaging),
        behavior: behavior_acc.report(),
    };
    Ok(Report {
        trajectories: out,
        summary,
    })
}

/// The inputs of UniAD's metric for every case with a truth (`analyze --uniad-frames`),
/// with the plans and figures of `report` as one row.
pub fn uniad_inputs(file: &TrajectoryFile, report: &Report) -> Result<SplitInputs, AnalyzeError> {
    let mut frames = Vec::new();
    let mut plans = Vec::new();
    for (index, case) in file.trajectories.iter().enumerate() {
        let Some(truth) = &case.truth else { continue };
        let agents = forecasts(index, case)?;
        frames.push(FrameInputs {
            id: case.id.clone(),
            truth: points(truth),
            agents: case
                .agents
                .iter()
                .zip(&agents)
                .map(|(spec, f)| AgentCorners {
                    class: spec.class.clone(),
                    corners: f.boxes.iter().map(|b| Some(corners(b))).collect(),
                })
                .collect(),
        });
        plans.push(points(&case.plan));
    }
    let ego_box = file
        .config
        .uniad_footprint
        .map_or(EgoBoxSize::UNIAD, |f| EgoBoxSize {
            length: f64::from(f.length),
            width: f64::from(f.width),
            offset: f64::from(f.center_offset),
        });
    let planning = report.summary.planning.as_ref();
    Ok(SplitInputs {
        split: "analyze".into(),
        ego_box,
        frames,
        rows: vec![RowInputs {
            method: "analyze".into(),
            context: "-".into(),
            plans,
            uniad_point: planning.and_then(|p| p.uniad_point),
            uniad_box: planning.and_then(|p| p.uniad_box),
            averaging: planning.map_or("uniad", |p| p.averaging.name()),
        }],
    })
}

/// Formats a report for people.
pub fn render_text(r: &Report) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    for a in &r.trajectories {
        let _ = writeln!(s, "{}", a.id);
        let _ = writeln!(
            s,
            "  behaviour  {} ({}, {})",
            a.sentence,
            a.behavior.speed.name(),
            a.behavior.steer.name()
        );
        let _ = writeln!(
            s,
            "  mean step  dx {:+.3} m, dy {:+.3} m per 0.5 s",
            a.mean_step[0], a.mean_step[1]
        );
        let ids: Vec<String> = a.tokens.iter().map(u32::to_string).collect();
        let _ = writeln!(s, "  tokens     {}", ids.join(" "));
        if a.clamped > 0 {
            let _ = writeln!(
                s,
                "  clamped    {} coordinate(s) outside the tokenizer range",
                a.clamped
            );
        }
        match &a.collision {
            Some(c) => {
                let _ = writeln!(
                    s,
                    "  collision  step {} ({:.1} s) with {}",
                    c.step, c.seconds, c.agent
                );
            }
            None => {
                let _ = writeln!(s, "  collision  none");
            }
        }
        if let (Some(l2), Some(tb)) = (&a.l2, &a.truth_behavior) {
            let _ = writeln!(
                s,
                "  vs truth   L2 1s {:.3} m, 2s {:.3} m, 3s {:.3} m; truth behaviour ({}, {})",
                l2[1],
                l2[3],
                l2[5],
                tb.speed.name(),
                tb.steer.name()
            );
        }
    }
    let sm = &r.summary;
    let _ = writeln!(
        s,
        "\n{} trajectories, {} colliding, {} clamped",
        sm.trajectories, sm.colliding, sm.clamped
    );
    if let Some(p) = &sm.planning {
        let _ = writeln!(
            s,
            "planning over {} with truth: L2 1s {:.3} / 2s {:.3} / 3s {:.3} m, avg L2 {:.3} m, ADE {:.3} m, FDE {:.3} m, collision {:.3} (box), {:.3} (UniAD grid)",
            p.frames,
            p.l2[0],
            p.l2[1],
            p.l2[2],
            p.avg_l2,
            p.ade,
            p.fde,
            p.collision_mean,
            p.uniad_box_mean.unwrap_or(f64::NAN)
        );
    }
    if let Some(b) = &sm.behavior {
        let _ = writeln!(
            s,
            "behaviour vs truth: overall {:.3}, speed {:.3}, steer {:.3}",
            b.overall, b.speed, b.steer
        );
    }
    s
}
