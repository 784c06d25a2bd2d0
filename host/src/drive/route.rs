//! One route driven by the stack, and a set of seeded routes driven in parallel with their
//! totals, beside the expert on the same routes.

use super::behaviour::expert_behaviour;
use super::follow::follow;
use super::observe::{request, SpeedHistory};
use crate::sim::driving_score::{score, RouteScore};
use crate::sim::episode::{build_world, SceneKind};
use crate::sim::expert::Expert;
use crate::sim::referee::{Referee, RouteOutcome};
use crate::sim::seeds::{scene_seed, SeedSpace};
use drivelm_core::behavior::Behavior;
use drivelm_core::motion::{Arena, MotionPlanner};
use rayon::prelude::*;
use serde::Serialize;

/// Simulation steps between behaviour updates (2 Hz at 20 Hz).
pub const BEHAVIOUR_EVERY: u64 = 10;

/// How the stack drives.
#[derive(Clone, Copy, Debug)]
pub struct DriveOptions {
    /// Drive the guard's trajectory (else the model's own).
    pub guard: bool,
    /// Routes with pedestrians crossing ahead.
    pub pedestrians: bool,
}

/// What the stack did on one route.
#[derive(Clone, Debug, Serialize)]
pub struct DrivenRoute {
    /// Route index.
    pub index: u64,
    /// Scene seed.
    pub scene_seed: u64,
    /// What the referee saw.
    pub outcome: RouteOutcome,
    /// The leaderboard score.
    pub score: RouteScore,
    /// Plans the guard changed.
    pub guard_interventions: u64,
    /// Plans made.
    pub plans: u64,
    /// Requests the planner refused (out of range): the ego then braked.
    pub refused: u64,
}

/// Drives the route of scene `scene_seed` with `planner`.
pub fn drive_route(
    planner: &MotionPlanner<'_>,
    index: u64,
    scene_seed: u64,
    options: DriveOptions,
) -> DrivenRoute {
    let mut world = build_world(
        scene_seed,
        SceneKind {
            crossing_pedestrians: options.pedestrians,
        },
    );
    let mut referee = Referee::new(&world);
    let mut expert = Expert::new();
    let mut history = SpeedHistory::default();
    let mut lateral = crate::sim::expert::lateral::LateralPid::default();
    let (fl, bl) = planner.model().arena_len();
    let (mut f, mut b) = (vec![0.0f32; fl], vec![0u8; bl]);
    // The same time limit as the expert's episodes.
    let limit = 90.0 + world.route.length() / 2.0;
    let mut behaviour: Option<Behavior> = None;
    let (mut plans, mut interventions, mut refused) = (0u64, 0u64, 0u64);
    loop {
        if world.tick.is_multiple_of(BEHAVIOUR_EVERY) {
            behaviour = expert_behaviour(&world, &expert);
        }
        // The expert watches the real world every step, so that its state (stop signs
        // cleared, lane changes) is the one its plan would start from.
        let ed = expert.decide(&world);
        if std::env::var_os("DRIVE_DEBUG").is_some() && world.tick % 200 == 0 {
            eprintln!(
                "route {index} t {:.1} s {:.1}/{:.1} v {:.2} beh {:?} expert target {:.2} by {:?}",
                world.t,
                world.ego_s,
                world.route.length(),
                world.ego.speed,
                behaviour.map(|b| (b.speed.index(), b.steer.index())),
                ed.target_speed,
                ed.reduced_by
            );
        }
        let controls = match request(&world, &history, behaviour) {
            Ok(req) => match planner.plan(&req, &mut Arena::new(&mut f, &mut b)) {
                Ok(p) => {
                    plans += 1;
                    if std::env::var_os("DRIVE_DEBUG").is_some() && world.tick % 200 == 0 {
                        eprintln!(
                            "   plan end {:?} flags {:#x} agents {}",
                            p.model_trajectory.points()[5],
                            p.flags.0,
                            req.agents.len()
                        );
                    }
                    interventions += u64::from(p.flags.intervened());
                    let t = if options.guard {
                        p.trajectory
                    } else {
                        p.model_trajectory
                    };
                    follow(&t, &world.ego)
                }
                Err(_) => {
                    refused += 1;
                    brake()
                }
            },
            Err(_) => {
                refused += 1;
                brake()
            }
        };
        let mut controls = controls;
        if std::env::var_os("DRIVE_ROUTE_STEER").is_some() {
            controls.steer =
                lateral.step(&world.route, world.ego.rear, world.ego_s, world.ego.speed);
        }
        world.step(controls);
        history.record(&world);
        referee.observe(&world);
        if referee.finished(&world) || world.t > limit {
            break;
        }
    }
    let outcome = referee.outcome(&world);
    DrivenRoute {
        index,
        scene_seed,
        score: score(&outcome),
        outcome,
        guard_interventions: interventions,
        plans,
        refused,
    }
}

fn brake() -> crate::sim::actor::Controls {
    crate::sim::actor::Controls {
        steer: 0.0,
        throttle: 0.0,
        brake: 1.0,
        accel: 0.0,
    }
}

/// Totals over routes.
#[derive(Clone, Debug, Default, Serialize)]
pub struct DriveTotals {
    /// Routes driven.
    pub routes: usize,
    /// Routes completed in full.
    pub completed: usize,
    /// Mean route completion, 0..1.
    pub completion: f64,
    /// Mean driving score, 0..1.
    pub driving_score: f64,
    /// Collisions with vehicles, pedestrians and static objects.
    pub vehicle_collisions: u32,
    /// See `vehicle_collisions`.
    pub pedestrian_collisions: u32,
    /// See `vehicle_collisions`.
    pub static_collisions: u32,
    /// Red lights run, of lights passed.
    pub red_lights: u32,
    /// Lights passed.
    pub lights_passed: u32,
    /// Stop signs run, of stop signs passed.
    pub stop_signs: u32,
    /// Stop signs passed.
    pub stop_signs_passed: u32,
    /// Routes that timed out.
    pub timeouts: usize,
    /// Guard interventions per plan.
    pub guard_rate: f64,
    /// Simulated seconds.
    pub simulated_seconds: f64,
}

/// Sums routes' outcomes (`interventions` and `plans` where the stack drove).
pub fn totals<'a>(
    routes: impl Iterator<Item = (&'a RouteOutcome, RouteScore, u64, u64)>,
) -> DriveTotals {
    let mut t = DriveTotals::default();
    let (mut interventions, mut plans) = (0u64, 0u64);
    for (o, s, i, p) in routes {
        t.routes += 1;
        t.completed += usize::from(o.completion >= 1.0);
        t.completion += o.completion;
        t.driving_score += s.driving_score;
        t.vehicle_collisions += o.vehicle_collisions;
        t.pedestrian_collisions += o.pedestrian_collisions;
        t.static_collisions += o.static_collisions;
        t.red_lights += o.red_light_violations;
        t.lights_passed += o.lights_passed;
        t.stop_signs += o.stop_sign_violations;
        t.stop_signs_passed += o.stop_signs_passed;
        t.timeouts += usize::from(o.timed_out);
        t.simulated_seconds += o.seconds;
        interventions += i;
        plans += p;
    }
    if t.routes > 0 {
        t.completion /= t.routes as f64;
        t.driving_score /= t.routes as f64;
    }
    if plans > 0 {
        t.guard_rate = interventions as f64 / plans as f64;
    }
    t
}

/// Drives `routes` seeded routes (the seeds of `sim-eval`) with `planner`, in parallel.
pub fn drive_routes(
    planner: &MotionPlanner<'_>,
    seed: u64,
    routes: u64,
    options: DriveOptions,
    progress: impl Fn() + Sync,
) -> Vec<DrivenRoute> {
    (0..routes)
        .into_par_iter()
        .map(|i| {
            let r = drive_route(planner, i, scene_seed(SeedSpace::Eval, seed, i), options);
            progress();
            r
        })
        .collect()
}
