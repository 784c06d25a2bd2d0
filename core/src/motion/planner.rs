//! One planning request end to end: conditioning tokens, constrained decoding, the
//! detokenizer, then the guard.

use super::arena::{Arena, Parts};
use super::decode::{decode, BehaviorLock, TOKENS};
use super::guard::{guard, GuardConfig, GuardFlags};
use super::model::{ModelError, MotionModel};
use super::prefix::prefix;
use super::request::MotionRequest;
use super::stages::{Clock, Meter, NoClock, StageCosts};
use crate::behavior::Behavior;
use crate::collision::Collision;
use crate::trajectory::{Trajectory, HORIZON};

/// Why a plan could not be made.
#[derive(Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum MotionError {
    /// The model or its arena.
    Model(ModelError),
}

impl From<ModelError> for MotionError {
    fn from(e: ModelError) -> Self {
        MotionError::Model(e)
    }
}

impl core::error::Error for MotionError {}

impl core::fmt::Display for MotionError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            MotionError::Model(e) => write!(f, "{e}"),
        }
    }
}

/// A plan.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MotionPlan {
    /// The model's tokens: SOT, 12 bins, EOT.
    pub tokens: [u32; TOKENS],
    /// The model's trajectory (bin centres).
    pub model_trajectory: Trajectory<HORIZON>,
    /// The trajectory to drive (the model's, or the guard's fallback).
    pub trajectory: Trajectory<HORIZON>,
    /// Behaviour bins of the model's trajectory.
    pub behavior: Behavior,
    /// What the guard found and did.
    pub flags: GuardFlags,
    /// The model trajectory's first predicted collision.
    pub collision: Option<Collision>,
}

/// A model with its guard.
#[derive(Clone, Debug)]
pub struct MotionPlanner<'a> {
    model: MotionModel<'a>,
    guard: GuardConfig,
    lock: bool,
}

impl<'a> MotionPlanner<'a> {
    /// A planner with the default guard.
    pub fn new(model: MotionModel<'a>) -> Self {
        MotionPlanner {
            model,
            guard: GuardConfig::default(),
            lock: false,
        }
    }

    /// Locks decoding to the commanded behaviour (off by default): when a request carries
    /// one, the last waypoint's bins are restricted so that the plan's behaviour (its mean
    /// step, in the guard's thresholds) is the commanded one (see `decode`).
    pub fn with_behavior_lock(mut self, lock: bool) -> Self {
        self.set_behavior_lock(lock);
        self
    }

    /// Turns the behaviour lock on or off (see [`Self::with_behavior_lock`]).
    pub fn set_behavior_lock(&mut self, lock: bool) {
        self.lock = lock;
    }

    /// Whether the behaviour lock is on.
    pub fn behavior_lock(&self) -> bool {
        self.lock
    }

    /// Replaces the guard's parameters.
    pub fn with_guard(mut self, guard: GuardConfig) -> Self {
        self.guard = guard;
        self
    }

    /// The model.
    pub fn model(&self) -> &MotionModel<'a> {
        &self.model
    }

    /// Plans for `req` in `arena` (sized by [`MotionModel::arena_len`]).
    pub fn plan(
        &self,
        req: &MotionRequest,
        arena: &mut Arena<'_>,
    ) -> Result<MotionPlan, MotionError> {
        self.plan_timed(req, arena, &mut NoClock).map(|(p, _)| p)
    }

    /// [`MotionPlanner::plan`], with what each stage cost on `clock` (the same plan: the
    /// readings change nothing else).
    pub fn plan_timed<C: Clock>(
        &self,
        req: &MotionRequest,
        arena: &mut Arena<'_>,
        clock: &mut C,
    ) -> Result<(MotionPlan, StageCosts), MotionError> {
        let mut meter = Meter::start(clock);
        let cfg = self.model.config();
        let (f, b) = self.model.arena_len();
        let mut parts =
            Parts::cut(arena, cfg, self.model.max_bins()).ok_or(ModelError::ArenaTooSmall {
                f32_len: f,
                byte_len: b,
            })?;
        let pre = prefix(cfg, req);
        let lock = req
            .behavior
            .filter(|_| self.lock)
            .map(|behavior| BehaviorLock {
                behavior,
                thresholds: self.guard.thresholds,
            });
        // (Building the prefix counts as prefill.)
        let (tokens, bins) = decode(&self.model, &pre, &mut parts, lock.as_ref(), &mut meter)?;
        let model_trajectory = self.model.tokenizer().decode_bins(&bins);
        let outcome = guard(&self.guard, &cfg.footprint, req, &model_trajectory);
        let plan = MotionPlan {
            tokens,
            model_trajectory,
            trajectory: outcome.trajectory,
            behavior: self.guard.thresholds.classify(&model_trajectory),
            flags: outcome.flags,
            collision: outcome.collision,
        };
        meter.charge(|c| &mut c.guard);
        Ok((plan, meter.costs))
    }
}
