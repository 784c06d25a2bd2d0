//! The guard around the model: is the output's behaviour the commanded one, does it collide
//! with the agents' forecasts, and if it does, a safe replacement: comfortable braking
//! along the planned path (then harder braking if that still collides).

use super::request::MotionRequest;
use crate::behavior::{Behavior, BehaviorThresholds};
use crate::collision::{check_collisions, AgentForecast, Collision, EgoFootprint};
use crate::geom::Vec2;
use crate::trajectory::{Trajectory, HORIZON, STEP_SECONDS};

/// What the guard found and did (bit set).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GuardFlags(pub u8);

impl GuardFlags {
    /// The output's speed bin differs from the commanded one.
    pub const SPEED_MISMATCH: u8 = 1;
    /// The output's steering bin differs from the commanded one.
    pub const STEER_MISMATCH: u8 = 2;
    /// The model's trajectory collides with an agent's forecast.
    pub const COLLISION_PREDICTED: u8 = 4;
    /// The trajectory returned is the braking fallback.
    pub const FALLBACK: u8 = 8;
    /// Even the hardest braking fallback collides (it is returned anyway: it is the least
    /// harmful plan available).
    pub const FALLBACK_COLLIDES: u8 = 16;

    /// Whether a flag is set.
    pub fn has(&self, flag: u8) -> bool {
        self.0 & flag != 0
    }

    /// Whether the guard replaced the model's trajectory.
    pub fn intervened(&self) -> bool {
        self.has(Self::FALLBACK)
    }

    /// Whether the behaviour differs from the commanded one in either bin.
    pub fn behavior_mismatch(&self) -> bool {
        self.0 & (Self::SPEED_MISMATCH | Self::STEER_MISMATCH) != 0
    }
}

/// The guard's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GuardConfig {
    /// Deceleration of the comfortable fallback, m/s^2.
    pub comfortable_decel: f32,
    /// Deceleration of the hard fallback, m/s^2.
    pub hard_decel: f32,
    /// Behaviour bin thresholds.
    pub thresholds: BehaviorThresholds,
}

impl Default for GuardConfig {
    fn default() -> Self {
        GuardConfig {
            // 3 m/s^2 is a firm but comfortable stop; 8 m/s^2 is near the tyre limit (the
            // PDM-Lite expert brakes at up to 8.7 m/s^2 at low speed).
            comfortable_decel: 3.0,
            hard_decel: 8.0,
            thresholds: BehaviorThresholds::DRIVELM,
        }
    }
}

/// The guard's verdict.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct GuardOutcome {
    /// The trajectory to drive.
    pub trajectory: Trajectory<HORIZON>,
    /// What happened.
    pub flags: GuardFlags,
    /// The model trajectory's first collision, if any.
    pub collision: Option<Collision>,
}

/// Point at arc length `s` along the polyline origin -> `path` points, continuing straight
/// past its end (along its last direction) when `s` exceeds its length.
fn along(path: &Trajectory<HORIZON>, s: f32) -> Vec2 {
    let mut prev = Vec2::ZERO;
    let mut dir = Vec2::FORWARD;
    let mut left = s;
    for p in path.points() {
        let seg = *p - prev;
        let len = seg.length();
        if let Some(u) = seg.normalized(1e-3) {
            dir = u;
        }
        if left <= len {
            return prev + dir * left;
        }
        left -= len;
        prev = *p;
    }
    prev + dir * left
}

/// Braking at `decel` from `v0` along the planned path.
fn braking(path: &Trajectory<HORIZON>, v0: f32, decel: f32) -> Trajectory<HORIZON> {
    let stop = if decel > 0.0 {
        v0 / decel
    } else {
        f32::INFINITY
    };
    let mut pts = [Vec2::ZERO; HORIZON];
    for (i, p) in pts.iter_mut().enumerate() {
        let t = (i as f32 + 1.0) * STEP_SECONDS;
        let t = t.min(stop);
        let s = (v0 * t - 0.5 * decel * t * t).max(0.0);
        *p = along(path, s);
    }
    // Points lie within |v0| x 3 s + the path of a validated trajectory: always in range.
    Trajectory::new(pts).unwrap_or(*path)
}

/// The speed the ego has now: the request's, else the model's first step.
fn current_speed(req: &MotionRequest, model: &Trajectory<HORIZON>) -> f32 {
    req.ego_speed.unwrap_or_else(|| {
        model
            .points()
            .first()
            .map_or(0.0, |p| p.length() / STEP_SECONDS)
    })
}

/// Runs the guard on a model trajectory.
pub fn guard(
    cfg: &GuardConfig,
    footprint: &EgoFootprint,
    req: &MotionRequest,
    forecasts: &[AgentForecast<HORIZON>],
    model: &Trajectory<HORIZON>,
) -> GuardOutcome {
    let mut flags = 0u8;
    let out: Behavior = cfg.thresholds.classify(model);
    if let Some(b) = req.behavior {
        if b.speed != out.speed {
            flags |= GuardFlags::SPEED_MISMATCH;
        }
        if b.steer != out.steer {
            flags |= GuardFlags::STEER_MISMATCH;
        }
    }
    let first = check_collisions(model, footprint, forecasts)
        .ok()
        .and_then(|r| r.first);
    let mut trajectory = *model;
    if first.is_some() {
        flags |= GuardFlags::COLLISION_PREDICTED | GuardFlags::FALLBACK;
        let v0 = current_speed(req, model);
        let collides = |t: &Trajectory<HORIZON>| {
            check_collisions(t, footprint, forecasts).map_or(true, |r| r.first.is_some())
        };
        let soft = braking(model, v0, cfg.comfortable_decel);
        trajectory = if !collides(&soft) {
            soft
        } else {
            let hard = braking(model, v0, cfg.hard_decel);
            if collides(&hard) {
                flags |= GuardFlags::FALLBACK_COLLIDES;
            }
            hard
        };
    }
    GuardOutcome {
        trajectory,
        flags: GuardFlags(flags),
        collision: first,
    }
}
