//! The motion stage (M) of the agent: the onboard runtime plans from the behaviour the
//! agent read out of its B answer, with a quantized container, exactly as `eval-motion`
//! runs the container (so with the oracle's behaviour the figures equal its B* row).

use crate::dataset::motion::MotionFrame;
use crate::motion::data::request_of;
use anyhow::Result;
use drivelm_core::behavior::Behavior;
use drivelm_core::motion::{Arena, GuardFlags, MotionPlanner, MotionRequest};
use drivelm_core::quant::Kernel;
use drivelm_core::{Trajectory, HORIZON};
use serde::{Deserialize, Serialize};

/// What M produced for one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotionRecord {
    /// The behaviour the planner was told (`None`: planned without one).
    pub behavior: Option<Behavior>,
    /// The trajectory to drive (the guard's output).
    pub plan: Trajectory<HORIZON>,
    /// The model's own trajectory, before the guard.
    pub model_plan: Trajectory<HORIZON>,
    /// Behaviour bins of the model's trajectory.
    pub plan_behavior: Behavior,
    /// The guard's flags (`GuardFlags` bits).
    pub guard: GuardFlags,
    /// The ground-truth future.
    pub truth: Trajectory<HORIZON>,
}

/// A planner over a container's bytes, with arenas sized for it.
pub struct MotionStage<'a> {
    planner: MotionPlanner<'a>,
    arena: (usize, usize),
}

impl<'a> MotionStage<'a> {
    /// Loads the container (its parse and model checks are the runtime's own); `pack`
    /// holds the matrices repacked for this CPU's kernel (see `motion::runtime`).
    pub fn new(container: &'a [u8], pack: &'a mut Vec<u8>) -> Result<MotionStage<'a>> {
        let planner = crate::motion::runtime::planner(container, Kernel::best(), pack)?;
        let arena = planner.model().arena_len();
        Ok(MotionStage { planner, arena })
    }

    /// Scratch memory for one planning thread (reused from frame to frame).
    pub fn scratch(&self) -> (Vec<f32>, Vec<u8>) {
        (vec![0.0; self.arena.0], vec![0; self.arena.1])
    }

    /// The request for a frame's motion record when told `behavior`, as `eval-motion`
    /// builds it.
    pub fn request(
        &self,
        motion: &MotionFrame,
        behavior: Option<Behavior>,
    ) -> Result<MotionRequest> {
        request_of(motion, behavior)
    }

    /// Runs the onboard planner (model and guard) on `req`; `truth` is the frame's
    /// ground-truth future, kept beside the plan.
    pub fn run(
        &self,
        req: &MotionRequest,
        truth: Trajectory<HORIZON>,
        scratch: &mut (Vec<f32>, Vec<u8>),
    ) -> Result<MotionRecord> {
        let p = self
            .planner
            .plan(req, &mut Arena::new(&mut scratch.0, &mut scratch.1))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(MotionRecord {
            behavior: req.behavior,
            plan: p.trajectory,
            model_plan: p.model_trajectory,
            plan_behavior: p.behavior,
            guard: p.flags,
            truth,
        })
    }
}
