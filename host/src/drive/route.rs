//! One route driven by the stack, and a set of seeded routes driven in parallel with their
//! totals, beside the expert on the same routes.

use super::agent::{AgentCounts, AgentSource};
use super::behaviour::expert_behaviour;
use super::follow::{follow, Tracking};
use super::module::{Module, Session};
use super::observe::{request, SpeedHistory};
use crate::agent::backend::Backend;
use crate::agent::prompt::ContextMode;
use crate::onboard::client::LinkCounts;
use crate::sim::driving_score::{score, RouteScore};
use crate::sim::episode::{build_world, time_limit, SceneKind};
use crate::sim::expert::lateral::LateralPid;
use crate::sim::expert::Expert;
use crate::sim::referee::{Referee, RouteOutcome};
use crate::sim::seeds::{scene_seed, SeedSpace};
use anyhow::{Context, Result};
use drivelm_core::behavior::Behavior;
use drivelm_core::motion::MotionPlanner;
use drivelm_core::quant::Kernel;
use drivelm_core::{Trajectory, HORIZON};
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;

/// Simulation steps between behaviour updates (2 Hz at 20 Hz).
pub const BEHAVIOUR_EVERY: u64 = 10;

/// Where the steering comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Steering {
    /// Lane keeping along the route (the expert's lateral controller); the plan sets the
    /// speed. The default: the module's request holds no map, so its paths cannot know
    /// where the road bends.
    Route,
    /// Pure pursuit on the plan's own path.
    Plan,
}

/// Where the behaviour comes from, every 0.5 s.
#[derive(Clone, Copy)]
pub enum Source<'a> {
    /// The bins of the expert's own plan (the privileged upper bound).
    Expert,
    /// An agent backend answering the live frame's graph.
    Agent {
        /// The backend.
        backend: &'a dyn Backend,
        /// Its context mode.
        context: ContextMode,
        /// Where rendered images go (for backends that look at them).
        images: &'a Path,
    },
}

/// How the stack drives.
#[derive(Clone, Copy, Debug)]
pub struct DriveOptions {
    /// Drive the guard's trajectory (else the model's own).
    pub guard: bool,
    /// Routes with pedestrians crossing ahead.
    pub pedestrians: bool,
    /// Where the steering comes from.
    pub steering: Steering,
    /// Stop a route after this many simulated seconds (before its own time limit).
    pub max_seconds: Option<f64>,
    /// The behaviour lock (a served module is told; the inline planner must be built with
    /// the same setting).
    pub lock: bool,
}

impl DriveOptions {
    /// The stack as `drivelm drive --lock` runs it: guard and lock on, steering along the
    /// route, no pedestrians, routes ended at `max_seconds` if given.
    pub fn locked(max_seconds: Option<f64>) -> DriveOptions {
        DriveOptions {
            guard: true,
            pedestrians: false,
            steering: Steering::Route,
            max_seconds,
            lock: true,
        }
    }
}

/// The planner of the shipped Q4_0 container (`models/motion-q4_0.dlmc` under `root`) on
/// the host's fastest kernel, with the behaviour lock; `pack` holds its repacked weights.
pub fn shipped_planner<'p>(
    root: &Path,
    bytes: &'p mut Vec<u8>,
    pack: &'p mut Vec<u8>,
) -> Result<MotionPlanner<'p>> {
    let path = root.join("models/motion-q4_0.dlmc");
    *bytes = std::fs::read(&path).with_context(|| format!("{}: cannot read", path.display()))?;
    Ok(crate::motion::runtime::planner(bytes, Kernel::best(), pack)?.with_behavior_lock(true))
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
    /// Plans the guard replaced by its braking fallback.
    pub guard_interventions: u64,
    /// Requests, plans and fallbacks of the module (the host then braked).
    pub link: LinkCounts,
    /// What the agent source did (with `--behaviour agent`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub agent: Option<AgentCounts>,
    /// FNV-1a over the bits of every trajectory driven, in order: two modules that drove
    /// the same plans have the same digest.
    pub plans_digest: u64,
}

/// FNV-1a, 64 bits (offset basis and prime of the FNV specification).
const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
/// See [`FNV_OFFSET`].
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

fn fnv(mut h: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        h = (h ^ u64::from(b)).wrapping_mul(FNV_PRIME);
    }
    h
}

/// Drives the route of scene `scene_seed` with `module`, told the behaviour of `source`.
pub fn drive_route(
    module: Module<'_>,
    source: Source<'_>,
    index: u64,
    scene_seed: u64,
    options: DriveOptions,
) -> Result<DrivenRoute> {
    let mut world = build_world(
        scene_seed,
        SceneKind {
            crossing_pedestrians: options.pedestrians,
        },
    );
    let mut session = Session::open(
        module,
        &format!("route-{index}"),
        options.guard,
        options.lock,
    )?;
    let mut referee = Referee::new(&world);
    let mut expert = Expert::new();
    let mut history = SpeedHistory::default();
    let mut lateral = LateralPid::default();
    let limit = time_limit(&world).min(options.max_seconds.unwrap_or(f64::INFINITY));
    let mut behaviour: Option<Behavior> = None;
    let mut interventions = 0u64;
    let mut last: Option<Trajectory<HORIZON>> = None;
    let mut digest = FNV_OFFSET;
    let mut agent = match source {
        Source::Expert => None,
        Source::Agent {
            backend,
            context,
            images,
        } => Some(AgentSource::new(backend, context, images.to_path_buf())),
    };
    loop {
        if let Some(a) = agent.as_mut() {
            a.observe(&world, &expert);
        }
        if world.tick.is_multiple_of(BEHAVIOUR_EVERY) {
            behaviour = match agent.as_mut() {
                None => expert_behaviour(&world, &expert),
                Some(a) => {
                    let name = format!("route{index}-{}", world.tick);
                    a.behaviour(&world, &expert, behaviour, &name)?
                }
            };
        }
        // The expert watches the real world every step, so that its state (stop signs
        // cleared, lane changes) is the one its plan would start from.
        expert.decide(&world);
        let step = session.plan(&request(&world, &history, behaviour), last.as_ref());
        interventions += u64::from(step.flags.intervened());
        for p in step.drive.points() {
            digest = fnv(digest, &p.x.to_bits().to_le_bytes());
            digest = fnv(digest, &p.y.to_bits().to_le_bytes());
        }
        // A braking plan (the guard's fallback or stop at a line, or the host's when no plan
        // came) is followed as a bound, the model's own plans by their trend.
        let braking = step.fallback || (options.guard && step.flags.braking());
        let tracking = if braking {
            Tracking::Bound
        } else {
            Tracking::Fit
        };
        let mut controls = follow(&step.drive, &world.ego, tracking);
        // The route controller keeps its state every step, whatever steers.
        let route_steer = lateral.step(&world.route, world.ego.rear, world.ego_s, world.ego.speed);
        if options.steering == Steering::Route {
            controls.steer = route_steer;
        }
        if !step.fallback {
            last = Some(step.drive);
        }
        world.step(controls);
        history.record(&world);
        referee.observe(&world);
        // Complete once the end is reached, as the leaderboard counts it: past the route's
        // end the stack has no route to follow.
        if referee.reached_end(&world) || world.t > limit {
            break;
        }
    }
    let outcome = referee.outcome(&world);
    Ok(DrivenRoute {
        index,
        scene_seed,
        score: score(&outcome),
        outcome,
        guard_interventions: interventions,
        link: session.counts(),
        agent: agent.map(|a| a.counts),
        plans_digest: digest,
    })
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
    /// Steps without a plan from the module (the host braked).
    pub fallbacks: u64,
    /// Simulated seconds.
    pub simulated_seconds: f64,
}

/// Sums routes' outcomes, with the guard's interventions and the link's counts where the
/// stack drove.
pub fn totals<'a>(
    routes: impl Iterator<Item = (&'a RouteOutcome, RouteScore, Option<(u64, LinkCounts)>)>,
) -> DriveTotals {
    let mut t = DriveTotals::default();
    let (mut interventions, mut plans) = (0u64, 0u64);
    for (o, s, stack) in routes {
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
        if let Some((i, link)) = stack {
            interventions += i;
            plans += link.planned;
            t.fallbacks += link.fallbacks();
        }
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

/// Drives `routes` seeded routes (the seeds of `sim-eval`) with `module` and `source`, in
/// parallel.
pub fn drive_routes(
    module: Module<'_>,
    source: Source<'_>,
    seed: u64,
    routes: u64,
    options: DriveOptions,
    progress: impl Fn() + Sync,
) -> Result<Vec<DrivenRoute>> {
    (0..routes)
        .into_par_iter()
        .map(|i| {
            let r = drive_route(
                module,
                source,
                i,
                scene_seed(SeedSpace::Eval, seed, i),
                options,
            );
            progress();
            r
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn root() -> &'static Path {
        Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
    }

    /// Simulated seconds of the oracle's drive: ten behaviour answers.
    const ORACLE_SECONDS: f64 = 5.0;

    /// Simulated seconds of the smoke drive: long enough to start from standstill and
    /// follow the lane, short enough for a debug build.
    const SMOKE_SECONDS: f64 = 15.0;

    #[test]
    fn the_stack_starts_from_standstill_and_keeps_its_lane() {
        let (mut bytes, mut pack) = (Vec::new(), Vec::new());
        let planner = shipped_planner(root(), &mut bytes, &mut pack).expect("planner");
        let options = DriveOptions::locked(Some(SMOKE_SECONDS));
        let module = Module::Inline(&planner);
        let seed = scene_seed(SeedSpace::Eval, 0, 0);
        let r = drive_route(module, Source::Expert, 0, seed, options).unwrap();
        let steps = (SMOKE_SECONDS / crate::sim::world::DT).round() as u64;
        assert!(r.link.requests >= steps, "{r:?}");
        assert_eq!(r.link.planned, r.link.requests, "{r:?}");
        assert_eq!(r.outcome.collisions, 0, "{r:?}");
        // Expert-like progress from standstill (about 105 m on this route; a stack that
        // crawls, as the model does at standstill without the lock, makes a few metres).
        let progress = r.outcome.completion * r.outcome.route_length;
        assert!(progress > 50.0, "moved {progress:.1} m: {r:?}");
        assert!(r.outcome.max_route_deviation < 1.0, "{r:?}");
    }

    #[test]
    fn the_oracle_answering_the_live_graph_drives_as_the_expert_does() {
        let (mut bytes, mut pack) = (Vec::new(), Vec::new());
        let planner = shipped_planner(root(), &mut bytes, &mut pack).expect("planner");
        let options = DriveOptions::locked(Some(ORACLE_SECONDS));
        let seed = scene_seed(SeedSpace::Eval, 0, 1);
        let module = Module::Inline(&planner);
        let expert = drive_route(module, Source::Expert, 1, seed, options).unwrap();
        let images = tempfile::tempdir().unwrap();
        let oracle = crate::agent::backend::oracle::Oracle;
        let source = Source::Agent {
            backend: &oracle,
            context: ContextMode::Graph,
            images: images.path(),
        };
        let agent = drive_route(module, source, 1, seed, options).unwrap();
        let counts = agent.agent.expect("agent counts");
        assert_eq!(
            counts.frames,
            (ORACLE_SECONDS * 2.0) as u64 + 1,
            "{counts:?}"
        );
        assert_eq!((counts.unread, counts.off_expert), (0, 0), "{counts:?}");
        assert_eq!(agent.plans_digest, expert.plans_digest);
    }
}
