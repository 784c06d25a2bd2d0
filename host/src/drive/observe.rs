//! What the motion module is asked at a step of the live world: the ego's state and the
//! agents around it in the ego frame, computed exactly as the data generator writes a key
//! frame's motion record (`gvqa_gen::view`, the same rounding) and as `motion::data` reads
//! it back, so the model sees in closed loop what it was trained on.

use crate::gvqa_gen::view::{class_name, round, AGENT_RADIUS};
use crate::motion::sample::raw_agent;
use crate::sim::ego::EGO_REAR_TO_CENTER;
use crate::sim::geometry::EgoFrame;
use crate::sim::world::World;
use drivelm_core::behavior::Behavior;
use drivelm_core::motion::{MotionRequest, RequestError, RouteCommand, MAX_AGENTS};
use std::collections::{HashMap, VecDeque};

/// Steps between the two states an agent's acceleration is differenced over: the 4 Hz of
/// the generator's log (5 steps of 50 ms).
const ACCEL_STEPS: usize = 5;

/// The agents' speeds of the last few steps, for their accelerations.
#[derive(Default)]
pub struct SpeedHistory {
    steps: VecDeque<HashMap<u32, f64>>,
}

impl SpeedHistory {
    /// Records the speeds of the world's actors after a step.
    pub fn record(&mut self, world: &World) {
        let speeds = world.others().map(|a| (a.id, a.speed)).collect();
        self.steps.push_back(speeds);
        while self.steps.len() > ACCEL_STEPS {
            self.steps.pop_front();
        }
    }

    /// An actor's acceleration over the last 0.25 s (0 when it was not there).
    fn acceleration(&self, id: u32, speed: f64) -> f64 {
        match self.steps.front().and_then(|s| s.get(&id)) {
            Some(before) if self.steps.len() == ACCEL_STEPS => {
                (speed - before) / crate::sim::episode::LOG_DT
            }
            _ => 0.0,
        }
    }
}

/// The request for the world's current state, told `behavior`.
pub fn request(
    world: &World,
    history: &SpeedHistory,
    behavior: Option<Behavior>,
) -> Result<MotionRequest, RequestError> {
    let ego = &world.ego;
    let frame = EgoFrame::new(ego.rear);
    let c = ego.center();
    let mut near: Vec<_> = world
        .others()
        .map(|a| (a.pose.pos.dist(c), a))
        .filter(|(d, _)| *d < AGENT_RADIUS)
        .collect();
    near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.id.cmp(&b.1.id)));
    let agents: Vec<_> = near
        .into_iter()
        .filter_map(|(_, a)| {
            let p = frame.point(a.pose.pos);
            let v = frame.vector(a.velocity());
            raw_agent(
                class_name(a.class),
                [
                    round(p[0], 3),
                    round(p[1], 3),
                    round(frame.yaw(a.pose.yaw), 3),
                ],
                [round(v[0], 3), round(v[1], 3)],
                Some(round(history.acceleration(a.id, a.speed), 3)),
                round(a.length, 3),
                round(a.width, 3),
            )
        })
        .take(MAX_AGENTS)
        .collect();
    let command = world
        .route
        .point_at(world.ego_s + EGO_REAR_TO_CENTER)
        .command;
    let command = RouteCommand::from_name(command.name()).unwrap_or(RouteCommand::Follow);
    let behavior = behavior.map(|b| (b.speed.index() as u8, b.steer.index() as u8));
    MotionRequest::from_raw(
        behavior,
        Some(round(ego.speed, 3).clamp(0.0, 69.0) as f32),
        command as u8,
        &agents,
    )?
    .with_dynamics(
        Some(round(ego.acceleration, 3).clamp(-19.0, 19.0) as f32),
        Some(round(ego.yaw_rate, 4).clamp(-2.9, 2.9) as f32),
    )
}
