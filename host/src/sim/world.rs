//! The world: network, traffic, parked cars, static objects, pedestrians and the ego,
//! advanced in fixed steps of 1/20 s. Controls of every actor are computed from the state
//! at the start of a step, then everything moves together.

use super::actor::{ActorClass, ActorState, Controls, PAINTS};
use super::ego::{Ego, EGO_LENGTH, EGO_REAR_TO_CENTER};
use super::geometry::{Pose, P2};
use super::network::{Control, LaneKind, Network, StaticKind};
use super::referee::{STOP_SPEED, STOP_ZONE};
use super::route::Route;
use super::traffic::{npc_accel, JunctionTraffic, Npc, TrafficContext};
use super::walker::Walker;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

/// Simulation rate, Hz.
pub const SIM_HZ: u32 = 20;
/// Step length, seconds.
pub const DT: f64 = 1.0 / SIM_HZ as f64;

/// Settings of a world.
#[derive(Clone, Debug)]
pub struct WorldParams {
    /// Traffic vehicles per metre of lane at the start.
    pub density: f64,
    /// Chance per second that a vehicle enters at each map-edge lane.
    pub inflow: f64,
}

/// The simulated world.
#[derive(Clone)]
pub struct World {
    /// The town.
    pub net: Network,
    /// Time, seconds.
    pub t: f64,
    /// Step counter.
    pub tick: u64,
    /// Traffic.
    pub npcs: Vec<Npc>,
    /// Parked cars.
    pub parked: Vec<ActorState>,
    /// Cones and signs as actors.
    pub statics: Vec<ActorState>,
    /// Pedestrians.
    pub walkers: Vec<Walker>,
    /// The ego.
    pub ego: Ego,
    /// The ego's route.
    pub route: Route,
    /// Route arc length of the ego's rear axle.
    pub ego_s: f64,
    /// When the ego came to rest at the stop line of a route junction (index into
    /// `route.junctions`, time).
    pub ego_stop_arrival: Option<(usize, f64)>,
    rng: Pcg64,
    caps: Vec<Vec<f64>>,
    next_id: u32,
    params: WorldParams,
}

/// Whether the ego, its front bumper `to_line` metres before a stop line at `speed`, has
/// arrived there for the right of way at an all-way stop: standing where the referee
/// counts a legal stop (its speed and zone), where the expert clears the sign too. With
/// the traffic's narrower 3 m (the ego's too until 2026-12-22), a stack that stopped
/// legally but short of it (at 3.6 m, where its model stood) never arrived, and yielded
/// to everyone who came after it until the junction was empty: the timeouts at stop
/// signs of the closed loop. Traffic keeps its 3 m, so the generated data is unchanged.
fn arrived_at_stop(speed: f64, to_line: f64) -> bool {
    speed < STOP_SPEED && to_line < STOP_ZONE
}

fn pick_class(rng: &mut Pcg64) -> ActorClass {
    match rng.random_range(0..100) {
        0..=59 => ActorClass::Car,
        60..=71 => ActorClass::Van,
        72..=79 => ActorClass::Truck,
        80..=89 => ActorClass::Motorcycle,
        _ => ActorClass::Bicycle,
    }
}

impl World {
    /// A world on `net` with the ego standing at the start of `route`.
    pub fn new(net: Network, route: Route, seed: u64, params: WorldParams) -> World {
        let mut rng = Pcg64::seed_from_u64(seed ^ 0x7772_6c64);
        let start = Pose {
            pos: route.path.point_at(0.0),
            yaw: route.path.yaw_at(0.0),
        };
        let ego = Ego::new(start);
        let mut next_id = 1;
        let parked = net
            .parking
            .iter()
            .map(|p| {
                let class = if rng.random_bool(0.8) {
                    ActorClass::Car
                } else {
                    ActorClass::Van
                };
                let (l, w, wb) = class.dimensions();
                let id = next_id;
                next_id += 1;
                ActorState {
                    id,
                    class,
                    paint: rng.random_range(0..PAINTS.len()) as u8,
                    pose: p.pose,
                    length: l,
                    width: w,
                    wheelbase: wb,
                    speed: 0.0,
                    controls: Controls {
                        brake: 1.0,
                        ..Controls::default()
                    },
                    parked: true,
                }
            })
            .collect();
        let statics = net
            .statics
            .iter()
            .map(|o| ActorState {
                id: o.id,
                class: match o.kind {
                    StaticKind::Cone => ActorClass::TrafficCone,
                    StaticKind::ConstructionWarning => ActorClass::ConstructionWarning,
                },
                paint: 0,
                pose: Pose {
                    pos: o.footprint.center,
                    yaw: o.footprint.yaw,
                },
                length: o.footprint.length,
                width: o.footprint.width,
                wheelbase: 0.0,
                speed: 0.0,
                controls: Controls::default(),
                parked: true,
            })
            .collect();
        let caps = super::traffic::curve_caps(&net);
        let mut w = World {
            net,
            t: 0.0,
            tick: 0,
            npcs: Vec::new(),
            parked,
            statics,
            walkers: Vec::new(),
            ego,
            route,
            ego_s: 0.0,
            ego_stop_arrival: None,
            caps,
            rng,
            next_id: next_id.max(100),
            params,
        };
        w.populate();
        w
    }

    /// Places the initial traffic on every open road lane, away from the ego.
    fn populate(&mut self) {
        let ego_pos = self.ego.center();
        let ego_lane = self.route.points.first().map(|p| p.lane);
        for lane_id in 0..self.net.lanes.len() {
            if self.net.lanes[lane_id].is_connector() {
                continue;
            }
            let len = self.net.lanes[lane_id].path.length();
            let mut s = self.net.lanes[lane_id].closed_until + self.rng.random_range(5.0..25.0);
            while s < len - 6.0 {
                let gap = self.rng.random_range(0.5..1.5) / self.params.density;
                let p = self.net.lanes[lane_id].path.point_at(s);
                let behind_ego = Some(lane_id) == ego_lane && {
                    let d = (p - ego_pos).dot(self.ego.rear.dir());
                    d > -45.0 && d < 25.0
                };
                if p.dist(ego_pos) > 12.0 && !behind_ego {
                    let class = pick_class(&mut self.rng);
                    // Two-wheelers ride in the rightmost lane.
                    let rightmost = self.net.neighbour(lane_id, 1).is_none();
                    if !class.is_two_wheeler() || rightmost {
                        self.spawn(class, lane_id, s);
                    }
                }
                s += gap.max(9.0);
            }
        }
    }

    fn spawn(&mut self, class: ActorClass, lane_id: usize, s: f64) {
        let id = self.next_id;
        self.next_id += 1;
        let lane = &self.net.lanes[lane_id];
        let mut npc = Npc::new(id, class, &mut self.rng, lane_id, s, 0.0);
        // Start at a speed from which the next stop line can be reached comfortably.
        let to_line = (lane.path.length() - s - 10.0).max(0.0);
        let v = npc
            .desired_speed(lane.speed_limit)
            .min((2.0 * 2.0 * to_line).sqrt());
        npc.state.speed = v;
        npc.extend_plan(&self.net, &mut self.rng);
        npc.update_pose(&self.net);
        self.npcs.push(npc);
    }

    /// Every actor except the ego: traffic, parked cars, statics, pedestrians.
    pub fn others(&self) -> impl Iterator<Item = &ActorState> {
        self.npcs
            .iter()
            .map(|n| &n.state)
            .chain(self.parked.iter())
            .chain(self.statics.iter())
            .chain(self.walkers.iter().map(|w| &w.state))
    }

    /// Route arc length of the ego's front bumper.
    pub fn ego_front_s(&self) -> f64 {
        self.ego_s + EGO_REAR_TO_CENTER + 0.5 * EGO_LENGTH
    }

    /// Junction occupancy and stop-line queues, including the ego.
    pub fn junction_traffic(&self) -> JunctionTraffic {
        let mut jt = JunctionTraffic::default();
        for n in &self.npcs {
            if let LaneKind::Connector { junction, .. } = self.net.lanes[n.lane].kind {
                jt.occupied
                    .push((junction, n.lane, n.state.id, n.entered_at));
            } else if let (Some(t0), Some(next)) = (n.stopped_at, n.plan.first()) {
                if let Some(j) = self.net.lanes[n.lane].end_junction {
                    jt.waiting.push((j, *next, n.state.id, t0));
                }
            }
        }
        let front = self.ego_front_s();
        let rear = self.ego_s + EGO_REAR_TO_CENTER - 0.5 * EGO_LENGTH;
        for (k, rj) in self.route.junctions.iter().enumerate() {
            if front >= rj.stop_s + 0.2 && rear <= rj.exit_s {
                jt.occupied.push((rj.junction, rj.connector, 0, rj.stop_s));
            }
            if let Some((kk, t0)) = self.ego_stop_arrival {
                if kk == k && front < rj.stop_s {
                    jt.waiting.push((rj.junction, rj.connector, 0, t0));
                }
            }
        }
        jt
    }

    /// Advances the world by one step with the ego's controls.
    pub fn step(&mut self, ego_controls: Controls) {
        // Decisions on the state at the start of the step.
        let mut by_lane: Vec<Vec<usize>> = vec![Vec::new(); self.net.lanes.len()];
        for (i, n) in self.npcs.iter().enumerate() {
            by_lane[n.lane].push(i);
        }
        for list in by_lane.iter_mut() {
            list.sort_by(|a, b| self.npcs[*a].s.total_cmp(&self.npcs[*b].s));
        }
        let jt = self.junction_traffic();
        let ego_state = self.ego.state();
        let walkers: Vec<ActorState> = self.walkers.iter().map(|w| w.state).collect();
        let decisions: Vec<(f64, bool)> = {
            let ctx = TrafficContext {
                net: &self.net,
                t: self.t,
                npcs: &self.npcs,
                by_lane: &by_lane,
                ego: &ego_state,
                walkers: &walkers,
                junctions: &jt,
                curve_caps: &self.caps,
            };
            (0..self.npcs.len()).map(|i| npc_accel(&ctx, i)).collect()
        };
        // Move traffic.
        let mut gone = Vec::new();
        for (i, (a, may_enter)) in decisions.into_iter().enumerate() {
            let t_next = self.t + DT;
            let n = &mut self.npcs[i];
            if may_enter {
                n.committed = true;
            }
            let v_new = (n.state.speed + a * DT).max(0.0);
            n.s += 0.5 * (n.state.speed + v_new) * DT;
            n.state.speed = v_new;
            loop {
                let len = self.net.lanes[n.lane].path.length();
                if n.s <= len {
                    break;
                }
                if n.plan.is_empty() {
                    gone.push(i);
                    break;
                }
                n.s -= len;
                n.lane = n.plan.remove(0);
                n.committed = false;
                n.stopped_at = None;
                n.entered_at = t_next;
            }
            n.extend_plan(&self.net, &mut self.rng);
            n.update_pose(&self.net);
            let steer = n.lane_steer(&self.net);
            n.state.controls = Controls {
                steer,
                throttle: if a > 0.0 {
                    (a / n.idm.accel).min(1.0)
                } else {
                    0.0
                },
                brake: if a < -0.5 { (-a / 8.0).min(1.0) } else { 0.0 },
                accel: a,
            };
            // Stop-sign arrival.
            let lane = &self.net.lanes[n.lane];
            if n.stopped_at.is_none() && !lane.is_connector() && self.net.stop_sign_for(n.lane) {
                let d_line = lane.path.length() - n.s - 0.5 * n.state.length;
                if n.state.speed < 0.1 && d_line < 3.0 {
                    n.stopped_at = Some(t_next);
                }
            }
        }
        for i in gone.into_iter().rev() {
            self.npcs.remove(i);
        }
        // Pedestrians.
        let progress = self.ego_front_s();
        for w in self.walkers.iter_mut() {
            w.step(DT, progress);
        }
        // The ego.
        self.ego.step(
            ego_controls.steer,
            ego_controls.throttle,
            ego_controls.brake,
            DT,
        );
        let window = (self.ego_s - 2.0, self.ego_s + 6.0);
        self.ego_s = self
            .route
            .path
            .project(self.ego.rear.pos, window.0.max(0.0), window.1)
            .0;
        self.t += DT;
        self.tick += 1;
        // Ego arrival at a stop line.
        let front = self.ego_front_s();
        let k = self
            .route
            .junctions
            .iter()
            .position(|rj| rj.exit_s > self.ego_s);
        if let Some(k) = k {
            let rj = self.route.junctions[k];
            let stop = matches!(self.net.junctions[rj.junction].control, Control::Stop);
            if stop
                && front < rj.stop_s
                && arrived_at_stop(self.ego.speed, rj.stop_s - front)
                && self.ego_stop_arrival.is_none_or(|(kk, _)| kk != k)
            {
                self.ego_stop_arrival = Some((k, self.t));
            }
        }
        // Inflow at the map edge.
        self.inflow();
    }

    fn inflow(&mut self) {
        let p = self.params.inflow * DT;
        for lane_id in 0..self.net.lanes.len() {
            let lane = &self.net.lanes[lane_id];
            let LaneKind::Road { road, forward, .. } = lane.kind else {
                continue;
            };
            let r = &self.net.roads[road];
            // Stub lanes pointing into the town start at the edge (backward direction).
            if !r.stub || forward {
                continue;
            }
            if !self.rng.random_bool(p.min(1.0)) {
                continue;
            }
            let start = lane.path.point_at(5.0);
            let free = self
                .npcs
                .iter()
                .all(|n| n.state.pose.pos.dist(start) > 18.0);
            if free {
                let class = pick_class(&mut self.rng);
                let rightmost = self.net.neighbour(lane_id, 1).is_none();
                if !class.is_two_wheeler() || rightmost {
                    self.spawn(class, lane_id, 5.0);
                }
            }
        }
    }

    /// Adds a pedestrian.
    pub fn add_walker(
        &mut self,
        from: P2,
        to: P2,
        speed: f64,
        trigger_s: f64,
        on_crosswalk: bool,
    ) -> u32 {
        let id = self.next_id;
        self.next_id += 1;
        self.walkers
            .push(Walker::new(id, from, to, speed, trigger_s, on_crosswalk));
        id
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_legal_stop_anywhere_in_the_zone_is_an_arrival() {
        // Where the stack stood at an all-way stop (3.6 m), and near the line.
        assert!(arrived_at_stop(0.0, 3.65));
        assert!(arrived_at_stop(0.05, 0.2));
        // Still rolling, or short of the zone.
        assert!(!arrived_at_stop(0.5, 1.0));
        assert!(!arrived_at_stop(0.0, STOP_ZONE + 0.1));
    }
}
