//! Behaviour sources of the closed loop, asked every 0.5 s.
//!
//! `expert`: the bins of the expert's own plan for the current state, the privileged upper
//! bound: a copy of the world and of the expert drives on for 3 s, and the ego's rear-axle
//! positions at each 0.5 s, in the ego frame of now, are classified exactly as the data
//! generator labels a key frame's behaviour.

use crate::sim::episode::{log_frame, FrameLog, LOG_EVERY};
use crate::sim::expert::Expert;
use crate::sim::geometry::EgoFrame;
use crate::sim::world::World;
use drivelm_core::behavior::{Behavior, BehaviorThresholds};
use drivelm_core::geom::Vec2;
use drivelm_core::{Trajectory, HORIZON};

/// Simulation steps per waypoint (0.5 s at 20 Hz).
const STEPS_PER_WAYPOINT: usize = 10;

/// The behaviour of the expert's plan from the state of `world`, with `expert` in the state
/// it has there (neither is changed).
pub fn expert_behaviour(world: &World, expert: &Expert) -> Option<Behavior> {
    rollout(world, expert, false).0
}

/// [`expert_behaviour`], and the rollout's 4 Hz log after now (12 frames, 0.25 to 3 s): the
/// future a key frame of the data generator is labelled from.
pub fn expert_behaviour_log(world: &World, expert: &Expert) -> (Option<Behavior>, Vec<FrameLog>) {
    rollout(world, expert, true)
}

fn rollout(world: &World, expert: &Expert, log: bool) -> (Option<Behavior>, Vec<FrameLog>) {
    let frame = EgoFrame::new(world.ego.rear);
    let mut w = world.clone();
    let mut e = expert.clone();
    let mut pts = [Vec2::ZERO; HORIZON];
    let mut frames = Vec::new();
    for p in pts.iter_mut() {
        for _ in 0..STEPS_PER_WAYPOINT {
            let d = e.decide(&w);
            if log && w.tick != world.tick && w.tick.is_multiple_of(LOG_EVERY) {
                frames.push(log_frame(&w, &d));
            }
            w.step(d.controls);
        }
        let [x, y] = frame.point(w.ego.rear.pos);
        *p = Vec2::new(x as f32, y as f32);
    }
    if log {
        let d = e.decide(&w);
        frames.push(log_frame(&w, &d));
    }
    let behaviour = Trajectory::new(pts)
        .ok()
        .map(|future| BehaviorThresholds::DRIVELM.classify(&future));
    (behaviour, frames)
}
