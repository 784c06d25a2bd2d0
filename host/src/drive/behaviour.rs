//! Behaviour sources of the closed loop, asked every 0.5 s.
//!
//! `expert`: the bins of the expert's own plan for the current state, the privileged upper
//! bound: a copy of the world and of the expert drives on for 3 s, and the ego's rear-axle
//! positions at each 0.5 s, in the ego frame of now, are classified exactly as the data
//! generator labels a key frame's behaviour.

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
    let frame = EgoFrame::new(world.ego.rear);
    let mut w = world.clone();
    let mut e = expert.clone();
    let mut pts = [Vec2::ZERO; HORIZON];
    for p in pts.iter_mut() {
        for _ in 0..STEPS_PER_WAYPOINT {
            let d = e.decide(&w);
            w.step(d.controls);
        }
        let [x, y] = frame.point(w.ego.rear.pos);
        *p = Vec2::new(x as f32, y as f32);
    }
    let future = Trajectory::new(pts).ok()?;
    Some(BehaviorThresholds::DRIVELM.classify(&future))
}
