//! The figures of a run, computed from its records: per stage the QAs answered, failed and
//! exactly right, their backend time and tokens; behaviour accuracy (overall, speed,
//! steering) of the B answers; and the motion stage's planning metrics, computed by the
//! same function as `eval-motion` (so the oracle's row equals the B* row there).

use super::record::{ErrorKind, FrameRecord};
use crate::dataset::Stage;
use crate::motion::data::sample_of;
use crate::motion::evaluate::score;
use crate::motion::sample::MotionSample;
use drivelm_core::behavior::{BehaviorAccuracy, BehaviorAccuracyReport};
use drivelm_core::metrics::{Averaging, PlanningReport};
use serde::{Deserialize, Serialize};

/// One stage's figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageSummary {
    /// The stage.
    pub stage: Stage,
    /// QAs.
    pub qas: usize,
    /// QAs with an answer.
    pub answered: usize,
    /// QAs whose backend failed.
    pub failed: usize,
    /// QAs not asked (a parent or the frame failed).
    pub not_asked: usize,
    /// Share of the stage's QAs answered exactly as the ground truth.
    pub exact: Option<f64>,
    /// Backend seconds.
    pub seconds: f64,
    /// Prompt tokens.
    pub prompt_tokens: u64,
    /// Answer tokens.
    pub completion_tokens: u64,
}

/// Behaviour accuracy of the B answers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BehaviorSummary {
    /// Frames with a B QA and a known true behaviour.
    pub frames: u64,
    /// B answers that could not be read (counted as wrong).
    pub unreadable: u64,
    /// Overall / speed / steering accuracy.
    pub accuracy: Option<BehaviorAccuracyReport>,
    /// The counts and confusion matrices.
    pub counts: BehaviorAccuracy,
}

/// The motion stage's figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotionSummary {
    /// Planning metrics (L2, ADE, FDE, collisions).
    pub planning: PlanningReport,
    /// Share of plans whose behaviour bins equal the true behaviour.
    pub behavior_consistency: f64,
    /// Share of plans the guard replaced.
    pub guard_interventions: Option<f64>,
    /// Frames planned without a behaviour (no readable B answer).
    pub without_behavior: usize,
    /// Seconds spent planning.
    pub seconds: f64,
}

/// A run's figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Frames.
    pub frames: usize,
    /// Frames whose record is complete.
    pub complete_frames: usize,
    /// Frames with input problems.
    pub frames_with_issues: usize,
    /// Per stage, P1 to B.
    pub stages: Vec<StageSummary>,
    /// Behaviour accuracy.
    pub behavior: BehaviorSummary,
    /// Motion, when any frame was planned.
    pub motion: Option<MotionSummary>,
}

/// The figures of `records`; `samples` are the frames' motion records (by frame id order
/// of `records`, `None` where a frame has none), for the collision metrics.
pub fn summarize(
    records: &[&FrameRecord],
    motion: &[Option<&crate::dataset::motion::MotionFrame>],
) -> anyhow::Result<RunSummary> {
    let mut stages: Vec<StageSummary> = Stage::ALL
        .iter()
        .map(|&stage| StageSummary {
            stage,
            qas: 0,
            answered: 0,
            failed: 0,
            not_asked: 0,
            exact: None,
            seconds: 0.0,
            prompt_tokens: 0,
            completion_tokens: 0,
        })
        .collect();
    let mut exact = [0usize; 4];
    let mut counts = BehaviorAccuracy::new();
    let mut unreadable = 0u64;
    let mut frames = 0u64;
    let mut samples: Vec<MotionSample> = Vec::new();
    let mut plans = Vec::new();
    let mut flags = Vec::new();
    let mut without_behavior = 0usize;
    let mut motion_seconds = 0.0;
    for (r, m) in records.iter().zip(motion) {
        for q in &r.qas {
            let k = Stage::ALL.iter().position(|s| *s == q.stage).unwrap_or(0);
            let s = &mut stages[k];
            s.qas += 1;
            s.seconds += q.seconds;
            s.prompt_tokens += q.prompt_tokens;
            s.completion_tokens += q.completion_tokens;
            match (&q.answer, &q.error) {
                (Some(a), _) => {
                    s.answered += 1;
                    exact[k] += usize::from(**a == *q.truth);
                }
                (None, Some(e)) if e.kind == ErrorKind::Backend => s.failed += 1,
                _ => s.not_asked += 1,
            }
        }
        if let Some(b) = &r.behavior {
            if let Some(truth) = b.truth {
                frames += 1;
                unreadable += u64::from(b.predicted.is_none());
                counts.record(b.predicted, truth);
            }
        }
        if let (Some(plan), Some(m)) = (&r.motion, m) {
            samples.push(sample_of(r.id(), m)?);
            plans.push(plan.plan);
            flags.push(plan.guard);
            without_behavior += usize::from(plan.behavior.is_none());
            motion_seconds += r.seconds.motion;
        }
    }
    for (s, e) in stages.iter_mut().zip(exact) {
        s.exact = (s.qas > 0).then(|| e as f64 / s.qas as f64);
    }
    let motion = (!samples.is_empty()).then(|| {
        let (planning, behavior_consistency, guard_interventions) =
            score(&samples, &plans, Some(&flags), Averaging::Uniad);
        MotionSummary {
            planning,
            behavior_consistency,
            guard_interventions,
            without_behavior,
            seconds: motion_seconds,
        }
    });
    Ok(RunSummary {
        frames: records.len(),
        complete_frames: records.iter().filter(|r| r.complete).count(),
        frames_with_issues: records.iter().filter(|r| !r.issues.is_empty()).count(),
        stages,
        behavior: BehaviorSummary {
            frames,
            unreadable,
            accuracy: counts.report(),
            counts,
        },
        motion,
    })
}

fn pct(x: Option<f64>) -> String {
    x.map_or("-".to_string(), |v| format!("{:.2}", 100.0 * v))
}

/// The summary as text tables.
pub fn render(s: &RunSummary) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} frames ({} complete, {} with input issues)",
        s.frames, s.complete_frames, s.frames_with_issues
    );
    let _ = writeln!(
        out,
        "{:<11} {:>7} {:>8} {:>6} {:>9} {:>8} {:>9} {:>11} {:>11}",
        "stage",
        "QAs",
        "answered",
        "failed",
        "not asked",
        "exact %",
        "backend s",
        "prompt tok",
        "answer tok"
    );
    for st in &s.stages {
        let _ = writeln!(
            out,
            "{:<11} {:>7} {:>8} {:>6} {:>9} {:>8} {:>9.3} {:>11} {:>11}",
            st.stage.key(),
            st.qas,
            st.answered,
            st.failed,
            st.not_asked,
            pct(st.exact),
            st.seconds,
            st.prompt_tokens,
            st.completion_tokens
        );
    }
    let b = &s.behavior;
    let _ = writeln!(
        out,
        "behaviour accuracy over {} frames: overall {} %, speed {} %, steer {} % ({} unreadable answers)",
        b.frames,
        pct(b.accuracy.map(|a| a.overall)),
        pct(b.accuracy.map(|a| a.speed)),
        pct(b.accuracy.map(|a| a.steer)),
        b.unreadable
    );
    if let Some(m) = &s.motion {
        let p = &m.planning;
        let _ = writeln!(
            out,
            "motion over {} frames: L2 {:.3} / {:.3} / {:.3} m, avg L2 {:.3}, ADE {:.3}, FDE {:.3}, col box {:.2} %, col grid {:.2} %, behaviour consistency {:.1} %, guard {} ({} planned without behaviour)",
            p.frames,
            p.l2[0],
            p.l2[1],
            p.l2[2],
            p.avg_l2,
            p.ade,
            p.fde,
            100.0 * p.collision_mean,
            100.0 * p.uniad_box_mean.unwrap_or(f64::NAN),
            100.0 * m.behavior_consistency,
            m.guard_interventions
                .map_or("-".to_string(), |g| format!("{:.1} %", 100.0 * g)),
            m.without_behavior
        );
    }
    out
}
