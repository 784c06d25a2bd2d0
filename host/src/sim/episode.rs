//! One route driven by the expert: the world is built from a scene seed, the expert drives
//! at 20 Hz, every fifth step (4 Hz) is logged, and an independent referee checks what
//! actually happened.

use super::actor::ActorState;
use super::ego::Ego;
use super::expert::{Decision, Expert};
use super::network::{LaneId, Network, NetworkParams, CROSSWALK_WIDTH, STOP_LINE_GAP};
use super::referee::{Referee, RouteOutcome};
use super::route::{Command, Route};
use super::world::{World, WorldParams, DT};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

/// Simulation steps per logged frame (20 Hz / 5 = 4 Hz, as DriveLM-CARLA saves frames).
pub const LOG_EVERY: u64 = 5;

/// What a scene contains.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SceneKind {
    /// Pedestrians step into the road in front of the ego.
    pub crossing_pedestrians: bool,
}

/// A logged frame (4 Hz).
#[derive(Clone, Debug)]
pub struct FrameLog {
    /// Simulation step.
    pub tick: u64,
    /// Time, seconds.
    pub t: f64,
    /// The ego.
    pub ego: Ego,
    /// Route arc length of the ego's rear axle.
    pub ego_s: f64,
    /// The expert's decision at this step.
    pub decision: Decision,
    /// Every other actor within 120 m (traffic, parked cars, statics, pedestrians).
    pub actors: Vec<ActorState>,
    /// Lane and arc length of traffic vehicles (by actor id).
    pub lanes: Vec<(u32, LaneId, f64)>,
    /// Navigation command.
    pub command: Command,
    /// Pedestrians currently crossing (ids).
    pub crossing: Vec<u32>,
}

/// A driven route.
pub struct Episode {
    /// The world at the end (network, route, final state).
    pub world: World,
    /// The 4 Hz log.
    pub frames: Vec<FrameLog>,
    /// What the referee saw.
    pub outcome: RouteOutcome,
}

/// Builds the world of a scene seed: a town, a route of 3-5 junctions, traffic, and for
/// pedestrian scenes 2-3 crossings ahead of the ego.
pub fn build_world(seed: u64, kind: SceneKind) -> World {
    let mut rng = Pcg64::seed_from_u64(seed);
    let params = NetworkParams { rows: 3, cols: 3 };
    let net = Network::generate(rng.random(), &params);
    let mut route = None;
    for _ in 0..50 {
        let n = rng.random_range(3..=5);
        if let Some(r) = Route::random(&net, &mut rng, n) {
            route = Some(r);
            break;
        }
    }
    let route = route.expect("a 3x3 grid always has a route");
    let density = rng.random_range(1.0 / 90.0..1.0 / 40.0);
    let world_seed = rng.random();
    let mut world = World::new(
        net,
        route,
        world_seed,
        WorldParams {
            density,
            inflow: 0.08,
        },
    );
    if kind.crossing_pedestrians {
        place_crossings(&mut world, &mut rng);
    }
    world
}

fn place_crossings(world: &mut World, rng: &mut Pcg64) {
    let route_len = world.route.length();
    let mut s = rng.random_range(40.0..60.0);
    let mut placed = 0;
    while s < route_len - 40.0 && placed < 3 {
        let on_crosswalk = rng.random_bool(0.35);
        let cross_s = if on_crosswalk {
            match world.route.junctions.iter().find(|rj| rj.stop_s > s) {
                Some(rj) => rj.stop_s + STOP_LINE_GAP + 0.5 * CROSSWALK_WIDTH,
                None => break,
            }
        } else {
            s
        };
        let p = world.route.point_at(cross_s);
        let straight =
            (-15..=15).all(|k| world.route.path.curvature_at(cross_s + k as f64).abs() < 0.02);
        let clear_of_junction =
            on_crosswalk
                || world.route.junctions.iter().all(|rj| {
                    (rj.stop_s - cross_s).abs() > 25.0 && (cross_s - rj.exit_s).abs() > 20.0
                });
        let lane = if on_crosswalk {
            world
                .route
                .junctions
                .iter()
                .find(|rj| rj.stop_s > s)
                .map(|rj| rj.from_lane)
        } else {
            Some(p.lane)
        };
        let road = lane.and_then(|l| world.net.road_of(l));
        if !(straight && clear_of_junction) || road.is_none() || p.lane_change {
            s += 8.0;
            continue;
        }
        let (road, _, _) = road.unwrap_or((0, true, 0));
        let r = &world.net.roads[road];
        let at = world.route.path.point_at(cross_s);
        let dir = super::geometry::P2::from_angle(world.route.path.yaw_at(cross_s));
        // Road centre and half width around the crossing line.
        let (cs, lat) = r.center.project(at, 0.0, r.center.length());
        let centre = r.center.point_at(cs);
        let _ = lat;
        let half = r.lanes_per_dir as f64 * super::network::LANE_WIDTH + 2.5 + 1.2;
        let right = super::geometry::P2::new(dir.y, -dir.x);
        let from_right = rng.random_bool(0.6);
        let (from, to) = if from_right {
            (centre + right * half, centre - right * half)
        } else {
            (centre - right * half, centre + right * half)
        };
        let trigger = cross_s - rng.random_range(24.0..42.0);
        let speed = rng.random_range(1.1..1.8);
        let id = world.add_walker(from, to, speed, trigger, on_crosswalk);
        // Waiting pedestrians face along the kerb, not into the road.
        if let Some(w) = world.walkers.iter_mut().find(|w| w.state.id == id) {
            w.state.pose.yaw = dir.angle();
        }
        placed += 1;
        s = cross_s + rng.random_range(80.0..130.0);
    }
}

/// A route's time limit, seconds: 90 s plus half a second per metre (every driver of a
/// route, the expert or the stack, gets this long).
pub fn time_limit(world: &World) -> f64 {
    90.0 + world.route.length() / 2.0
}

/// Drives the route of `world` with the expert until it ends, times out or gets stuck.
pub fn run(mut world: World) -> Episode {
    let mut expert = Expert::new();
    let mut referee = Referee::new(&world);
    let mut frames = Vec::new();
    let limit = time_limit(&world);
    loop {
        let decision = expert.decide(&world);
        if world.tick.is_multiple_of(LOG_EVERY) {
            frames.push(log_frame(&world, &decision));
        }
        world.step(decision.controls);
        referee.observe(&world);
        if referee.finished(&world) || world.t > limit {
            break;
        }
    }
    let outcome = referee.outcome(&world);
    Episode {
        world,
        frames,
        outcome,
    }
}

/// The 4 Hz log's frame of the world's current state and the expert's decision there.
pub fn log_frame(world: &World, decision: &Decision) -> FrameLog {
    let c = world.ego.center();
    let actors: Vec<ActorState> = world
        .others()
        .filter(|a| a.pose.pos.dist(c) < 120.0)
        .copied()
        .collect();
    let lanes = world
        .npcs
        .iter()
        .filter(|n| n.state.pose.pos.dist(c) < 120.0)
        .map(|n| (n.state.id, n.lane, n.s))
        .collect();
    let crossing = world
        .walkers
        .iter()
        .filter(|w| w.phase == super::walker::WalkerPhase::Crossing)
        .map(|w| w.state.id)
        .collect();
    let command = world
        .route
        .point_at(world.ego_s + super::ego::EGO_REAR_TO_CENTER)
        .command;
    FrameLog {
        tick: world.tick,
        t: world.t,
        ego: world.ego,
        ego_s: world.ego_s,
        decision: decision.clone(),
        actors,
        lanes,
        command,
        crossing,
    }
}

/// Time between logged frames, seconds.
pub const LOG_DT: f64 = DT * LOG_EVERY as f64;
