//! The motion workload: seeded planning requests (behaviour or none, speed, command, up to
//! eight agents, some in the ego's way) through a model container and the guard; the
//! digest covers every token, waypoint and flag, the clock counts the whole plan.

use super::{below, generator, uniform, Clock, CRC32};
use crate::container::{Container, ContainerError};
use crate::motion::{Arena, ModelError, MotionModel, MotionPlanner, MotionRequest, RawAgent};
use rand_pcg::Pcg32;

/// Seed of the reference run.
pub const MOTION_SEED: u64 = 0x4D4F_5449;
/// Requests of the reference run.
pub const MOTION_REQUESTS: u32 = 200;
/// Most agents a generated request has.
const MAX_GENERATED_AGENTS: u32 = 8;

/// What a motion run produced.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MotionSummary {
    /// Requests planned.
    pub requests: u32,
    /// CRC-32 over tokens, model and final waypoints, and flags of every plan.
    pub digest: u32,
    /// Plans the guard replaced.
    pub interventions: u32,
    /// Plans whose behaviour differs from the commanded one.
    pub mismatches: u32,
    /// Clock counts over all plans (request validation included).
    pub counts: u64,
    /// The plans' counts by stage (their sum is `counts` less validation and set-up).
    pub stages: crate::motion::StageCosts,
}

/// Why a motion run could not start.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum MotionRunError {
    /// The container.
    Container(ContainerError),
    /// The model or arena.
    Model(ModelError),
}

/// A generated request in raw form (what a link would carry).
pub struct RawRequest {
    /// Behaviour bin indices (speed, steer).
    pub behavior: Option<(u8, u8)>,
    /// Ego speed, m/s.
    pub speed: Option<f32>,
    /// Ego acceleration, m/s^2.
    pub acceleration: Option<f32>,
    /// Ego yaw rate, rad/s.
    pub yaw_rate: Option<f32>,
    /// Route command index.
    pub command: u8,
    /// Agents.
    pub agents: heapless::Vec<RawAgent, 8>,
}

impl RawRequest {
    /// Validates the request.
    pub fn validate(&self) -> Result<MotionRequest, crate::motion::RequestError> {
        MotionRequest::from_raw(self.behavior, self.speed, self.command, &self.agents)?
            .with_dynamics(self.acceleration, self.yaw_rate)
    }
}

#[cfg(feature = "link")]
impl RawRequest {
    /// The request as the link carries it, numbered `seq` (no light ahead: the workload
    /// has no map).
    pub fn to_link(&self, seq: u32) -> crate::link::LinkRequest {
        crate::link::LinkRequest {
            seq,
            behavior: self.behavior,
            speed: self.speed,
            acceleration: self.acceleration,
            yaw_rate: self.yaw_rate,
            command: self.command,
            agents: self.agents.iter().copied().collect(),
            light: None,
        }
    }
}

/// The next generated request.
pub fn generate_request(rng: &mut Pcg32) -> RawRequest {
    let behavior = (below(rng, 5) != 0).then(|| (below(rng, 5) as u8, below(rng, 5) as u8));
    let speed = (below(rng, 10) != 0).then(|| uniform(rng, 0.0, 18.0));
    let acceleration = (below(rng, 10) != 0).then(|| uniform(rng, -6.0, 3.0));
    let yaw_rate = (below(rng, 10) != 0).then(|| uniform(rng, -0.5, 0.5));
    let command = below(rng, 4) as u8;
    let mut agents = heapless::Vec::new();
    for _ in 0..below(rng, MAX_GENERATED_AGENTS + 1) {
        let on_path = below(rng, 4) == 0;
        let x = if on_path {
            uniform(rng, -1.0, 1.0)
        } else {
            uniform(rng, -15.0, 15.0)
        };
        let class = below(rng, 4) as u8;
        let (length, width) = match class {
            0 => (uniform(rng, 4.0, 9.0), uniform(rng, 1.7, 2.5)),
            1 => (1.8, 0.7),
            2 => (0.6, 0.6),
            _ => (0.5, 0.5),
        };
        let a = RawAgent {
            class,
            x,
            y: uniform(rng, -10.0, 45.0),
            yaw: uniform(rng, -core::f32::consts::PI, core::f32::consts::PI),
            vx: uniform(rng, -3.0, 3.0),
            vy: uniform(rng, -12.0, 12.0),
            accel: uniform(rng, -6.0, 3.0),
            length,
            width,
        };
        let _ = agents.push(a);
    }
    RawRequest {
        behavior,
        speed,
        acceleration,
        yaw_rate,
        command,
        agents,
    }
}

/// Plans `requests` generated requests with the model in `container`, in `arena`.
pub fn run_motion_workload<C: Clock>(
    container: &[u8],
    seed: u64,
    requests: u32,
    arena: &mut Arena<'_>,
    clock: &mut C,
) -> Result<MotionSummary, MotionRunError> {
    let c = Container::parse(container).map_err(MotionRunError::Container)?;
    let planner =
        MotionPlanner::new(MotionModel::from_container(&c).map_err(MotionRunError::Model)?);
    Ok(run_planner_workload(&planner, seed, requests, arena, clock))
}

/// [`run_motion_workload`] through a planner already loaded (a host's repacked model, a
/// pinned kernel): the same digest whenever the plans are the same.
pub fn run_planner_workload<C: Clock>(
    planner: &MotionPlanner<'_>,
    seed: u64,
    requests: u32,
    arena: &mut Arena<'_>,
    clock: &mut C,
) -> MotionSummary {
    let mut rng = generator(seed);
    let mut d = CRC32.digest();
    let (mut interventions, mut mismatches, mut counts) = (0u32, 0u32, 0u64);
    let mut stages = crate::motion::StageCosts::default();
    for _ in 0..requests {
        let raw = generate_request(&mut rng);
        let t0 = clock.now();
        let plan = raw
            .validate()
            .map_err(|_| ())
            .and_then(|req| planner.plan_timed(&req, arena, clock).map_err(|_| ()));
        counts += clock.now().saturating_sub(t0);
        let plan = plan.map(|(p, costs)| {
            stages.add(&costs);
            p
        });
        match plan {
            Ok(p) => {
                for t in p.tokens {
                    d.update(&t.to_le_bytes());
                }
                for traj in [p.model_trajectory, p.trajectory] {
                    for pt in traj.points() {
                        d.update(&pt.x.to_bits().to_le_bytes());
                        d.update(&pt.y.to_bits().to_le_bytes());
                    }
                }
                d.update(&[p.flags.0, p.behavior.index() as u8]);
                interventions += u32::from(p.flags.intervened());
                mismatches += u32::from(p.flags.behavior_mismatch());
            }
            Err(()) => d.update(&[0xEE]),
        }
    }
    MotionSummary {
        requests,
        digest: d.finalize(),
        interventions,
        mismatches,
        counts,
        stages,
    }
}
