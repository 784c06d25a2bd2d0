//! What the motion module is asked at a step of the live world: the ego's state and the
//! agents around it in the ego frame, computed exactly as the data generator writes a key
//! frame's motion record (`gvqa_gen::view`, the same rounding) and as `motion::data` reads
//! it back, so the model sees in closed loop what it was trained on.

use crate::gvqa_gen::view::{class_name, round, AGENT_RADIUS};
use crate::motion::sample::raw_agent;
use crate::sim::ego::EGO_LENGTH;
use crate::sim::ego::EGO_REAR_TO_CENTER;
use crate::sim::geometry::EgoFrame;
use crate::sim::network::{Control, LightState};
use crate::sim::world::World;
use drivelm_core::behavior::Behavior;
use drivelm_core::link::{
    LightAhead, LinkRequest, LIGHT_GREEN, LIGHT_RED, LIGHT_STOP_SIGN, LIGHT_YELLOW,
};
use drivelm_core::motion::RouteCommand;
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

/// How far ahead a light or stop line is reported, metres (the expert's stop-sign range
/// is shorter; lights are seen from further away).
const LIGHT_RANGE: f64 = 60.0;

/// The light or stop line of the next junction of the route within [`LIGHT_RANGE`] of the
/// front bumper.
fn light_ahead(world: &World) -> Option<LightAhead> {
    let front = world.ego_s + EGO_REAR_TO_CENTER + 0.5 * EGO_LENGTH;
    let (k, rj) = world
        .route
        .junctions
        .iter()
        .enumerate()
        .find(|(_, rj)| rj.stop_s >= front && rj.stop_s - front < LIGHT_RANGE)?;
    // A stop sign the ego has stood at (where the referee counts a legal stop) is no
    // longer a line to stand before: the behaviour (the expert's right of way) says when
    // to go.
    let stood = world.ego_stop_arrival.is_some_and(|(at, _)| at == k);
    let state = match world.net.junctions[rj.junction].control {
        Control::Stop if stood => return None,
        Control::Stop => LIGHT_STOP_SIGN,
        Control::Lights(_) => match world.net.light_for(rj.from_lane, world.t)? {
            LightState::Green => LIGHT_GREEN,
            LightState::Yellow => LIGHT_YELLOW,
            LightState::Red => LIGHT_RED,
        },
    };
    Some(LightAhead {
        state,
        distance: round(rj.stop_s - front, 2) as f32,
    })
}

/// The request for the world's current state, told `behavior`, as the link carries it
/// (`LinkRequest::motion_request` gives the planner's form: the inline module and a served
/// one read the same fields). Its `seq` is 0: a link client numbers it.
pub fn request(world: &World, history: &SpeedHistory, behavior: Option<Behavior>) -> LinkRequest {
    let ego = &world.ego;
    let frame = EgoFrame::new(ego.rear);
    let c = ego.center();
    let mut near: Vec<_> = world
        .others()
        .map(|a| (a.pose.pos.dist(c), a))
        .filter(|(d, _)| *d < AGENT_RADIUS)
        .collect();
    near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.id.cmp(&b.1.id)));
    let command = world
        .route
        .point_at(world.ego_s + EGO_REAR_TO_CENTER)
        .command;
    let command = RouteCommand::from_name(command.name()).unwrap_or(RouteCommand::Follow);
    let mut out = LinkRequest {
        seq: 0,
        behavior: behavior.map(|b| (b.speed.index() as u8, b.steer.index() as u8)),
        speed: Some(round(ego.speed, 3).clamp(0.0, 69.0) as f32),
        acceleration: Some(round(ego.acceleration, 3).clamp(-19.0, 19.0) as f32),
        yaw_rate: Some(round(ego.yaw_rate, 4).clamp(-2.9, 2.9) as f32),
        command: command as u8,
        agents: Default::default(),
        light: light_ahead(world),
    };
    for (_, a) in near {
        let p = frame.point(a.pose.pos);
        let v = frame.vector(a.velocity());
        let raw = raw_agent(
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
        );
        // The nearest MAX_AGENTS, as the generator keeps them.
        if let Some(raw) = raw {
            if out.agents.push(raw).is_err() {
                break;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::episode::{build_world, SceneKind};
    use crate::sim::seeds::{scene_seed, SeedSpace};

    #[test]
    fn a_stop_sign_is_reported_until_the_ego_has_stood_at_it() {
        // The first route of the evaluation seeds with a stop sign on it.
        let (mut world, k) = (0..50)
            .find_map(|i| {
                let w = build_world(
                    scene_seed(SeedSpace::Eval, 0, i),
                    SceneKind {
                        crossing_pedestrians: false,
                    },
                );
                let k =
                    w.route.junctions.iter().position(|rj| {
                        matches!(w.net.junctions[rj.junction].control, Control::Stop)
                    })?;
                Some((w, k))
            })
            .expect("a route with a stop sign");
        let stop_s = world.route.junctions[k].stop_s;
        // The front bumper 2 m before the line.
        world.ego_s = stop_s - 2.0 - EGO_REAR_TO_CENTER - 0.5 * EGO_LENGTH;
        world.ego_stop_arrival = None;
        let light = light_ahead(&world).expect("the stop sign ahead");
        assert_eq!(light.state, LIGHT_STOP_SIGN);
        assert!((light.distance - 2.0).abs() < 0.01, "{light:?}");
        assert_eq!(light.stop_line(), Some(light.distance));
        // Once the ego has stood there, the behaviour says when to go.
        world.ego_stop_arrival = Some((k, world.t));
        assert_eq!(light_ahead(&world), None);
    }
}
