//! The referee: an independent check of what actually happened, on the simulated states
//! (not on anybody's forecast). Every step it tests the ego's real box against every other
//! actor's real box with the core's oriented-box test, watches the ego's front bumper cross
//! stop lines against the actual light state, checks that it stood still before crossing
//! a stop line with a stop sign, and measures route completion.

use super::actor::ActorClass;
use super::ego::{EGO_LENGTH, EGO_REAR_TO_CENTER};
use super::network::{Control, LightState};
use super::world::World;
use std::collections::BTreeSet;

/// Speed that counts as standing still at a stop sign (CARLA's `RunningStopTest`), m/s.
pub const STOP_SPEED: f64 = 0.1;
/// Length of the zone before a stop line where the ego must stand still, metres.
pub const STOP_ZONE: f64 = 4.0;
/// How close to its route's end the ego's centre must come for the route to count as
/// complete, metres.
pub const END_ZONE: f64 = 6.0;

/// Infractions and progress of one route.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct RouteOutcome {
    /// Route length, metres.
    pub route_length: f64,
    /// Fraction of the route driven, 0..1.
    pub completion: f64,
    /// Distinct actors the ego touched.
    pub collisions: u32,
    /// Ids of the actors touched.
    pub collided_with: Vec<u32>,
    /// Of the collisions: with vehicles (moving or parked, bicycles and motorcycles too).
    pub vehicle_collisions: u32,
    /// Of the collisions: with pedestrians.
    pub pedestrian_collisions: u32,
    /// Of the collisions: with static props (cones, construction warnings).
    pub static_collisions: u32,
    /// Stop lines crossed on red.
    pub red_light_violations: u32,
    /// Stop lines crossed at a stop sign without standing still.
    pub stop_sign_violations: u32,
    /// Lights passed (stop lines crossed at light-controlled junctions).
    pub lights_passed: u32,
    /// Stop signs passed.
    pub stop_signs_passed: u32,
    /// Simulated seconds.
    pub seconds: f64,
    /// The route ended because the time limit ran out.
    pub timed_out: bool,
    /// Largest distance of the rear axle from the route, metres.
    pub max_route_deviation: f64,
}

/// The referee's running state.
pub struct Referee {
    prev_front: f64,
    min_speed_in_zone: Vec<f64>,
    touched: BTreeSet<u32>,
    out: RouteOutcome,
    progress: f64,
}

impl Referee {
    /// A referee for the route of `world`.
    pub fn new(world: &World) -> Referee {
        Referee {
            prev_front: world.ego_front_s(),
            min_speed_in_zone: vec![f64::INFINITY; world.route.junctions.len()],
            touched: BTreeSet::new(),
            out: RouteOutcome {
                route_length: world.route.length(),
                ..RouteOutcome::default()
            },
            progress: 0.0,
        }
    }

    /// Checks the state after a step.
    pub fn observe(&mut self, world: &World) {
        let ego = world.ego.state();
        let origin = ego.pose.pos;
        if let Some(eb) = ego.footprint().to_core(origin) {
            for a in world.others() {
                if a.pose.pos.dist(origin) > 15.0 {
                    continue;
                }
                if let Some(ob) = a.footprint().to_core(origin) {
                    if eb.intersects(&ob) && self.touched.insert(a.id) {
                        self.out.collisions += 1;
                        self.out.collided_with.push(a.id);
                        // CARLA's leaderboard classes: a parked car is a vehicle.
                        match a.class {
                            ActorClass::Pedestrian => self.out.pedestrian_collisions += 1,
                            ActorClass::TrafficCone | ActorClass::ConstructionWarning => {
                                self.out.static_collisions += 1
                            }
                            _ => self.out.vehicle_collisions += 1,
                        }
                    }
                }
            }
        }
        // The front bumper's route position, from the real pose.
        let front = world.ego_s + EGO_REAR_TO_CENTER + 0.5 * EGO_LENGTH;
        for (k, rj) in world.route.junctions.iter().enumerate() {
            let control = &world.net.junctions[rj.junction].control;
            if front >= rj.stop_s - STOP_ZONE && front < rj.stop_s {
                self.min_speed_in_zone[k] = self.min_speed_in_zone[k].min(world.ego.speed);
            }
            if self.prev_front < rj.stop_s && front >= rj.stop_s {
                match control {
                    Control::Lights(_) => {
                        self.out.lights_passed += 1;
                        if world.net.light_for(rj.from_lane, world.t) == Some(LightState::Red) {
                            self.out.red_light_violations += 1;
                        }
                    }
                    Control::Stop => {
                        self.out.stop_signs_passed += 1;
                        if self.min_speed_in_zone[k] >= STOP_SPEED {
                            self.out.stop_sign_violations += 1;
                        }
                    }
                }
            }
        }
        self.prev_front = front;
        self.progress = self.progress.max(world.ego_s);
        let dev = world
            .route
            .path
            .point_at(world.ego_s)
            .dist(world.ego.rear.pos);
        self.out.max_route_deviation = self.out.max_route_deviation.max(dev);
    }

    /// The ego reached the end of its route (and stopped there): where the expert's
    /// episodes end, so that the data's last frames show it stopping.
    pub fn finished(&self, world: &World) -> bool {
        world.ego_s + EGO_REAR_TO_CENTER >= world.route.length() - END_ZONE && world.ego.speed < 0.2
    }

    /// The ego's centre has come within `END_ZONE` of the route's end: the route is complete
    /// (CARLA's `RouteCompletionTest` asks no more; a driver need not stop there).
    pub fn reached_end(&self, world: &World) -> bool {
        self.progress + EGO_REAR_TO_CENTER >= world.route.length() - END_ZONE
    }

    /// The outcome so far.
    pub fn outcome(&self, world: &World) -> RouteOutcome {
        let mut out = self.out.clone();
        let reached = (self.progress + EGO_REAR_TO_CENTER + END_ZONE).min(out.route_length);
        out.completion = if self.finished(world) {
            1.0
        } else {
            reached / out.route_length
        };
        out.seconds = world.t;
        out.timed_out = !self.reached_end(world);
        out
    }
}
