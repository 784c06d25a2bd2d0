//! The foundation workload: generated trajectories through behaviour bins and sentences,
//! the tokenizer round trip, the collision checks, the UniAD grid and the metrics.

use super::{below, generator, uniform, Clock, CRC32};
use crate::behavior::{Behavior, BehaviorAccuracy, BehaviorThresholds};
use crate::collision::uniad::{rasterize_forecasts, uniad_collisions, BevOccupancy, UniadEgoBox};
use crate::collision::{check_collisions, AgentForecast, EgoFootprint, OrientedBox};
use crate::geom::Vec2;
use crate::metrics::{PlanningAccumulator, PlanningFrame, PlanningReport};
use crate::tokenizer::{EncodedTrajectory, TrajectoryTokenizer};
use crate::trajectory::{Trajectory, HORIZON, STEP_SECONDS};
use rand_pcg::Pcg32;

/// Most agents a generated case has.
pub const MAX_WORKLOAD_AGENTS: usize = 6;
/// Seed of the reference run that firmware and host compare.
pub const REFERENCE_SEED: u64 = 0x0D21_7E1A;
/// Cases in the reference run.
pub const REFERENCE_CASES: u32 = 1000;

/// One generated case: a ground-truth trajectory and the agents around it.
#[derive(Clone, Debug, PartialEq)]
pub struct WorkloadCase {
    /// The ego's future.
    pub truth: Trajectory<HORIZON>,
    /// Other agents' forecasts.
    pub agents: heapless::Vec<AgentForecast<HORIZON>, MAX_WORKLOAD_AGENTS>,
}

/// Stages whose cost the workload measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Stage {
    /// Behaviour bins, sentence formatting and parsing.
    Behavior = 0,
    /// Tokenizer encode, token write-out and validated decode.
    Tokenizer = 1,
    /// Oriented-box collision check along the plan.
    Collision = 2,
    /// UniAD grid rasterisation and check.
    UniadGrid = 3,
    /// Metric accumulation.
    Metrics = 4,
}

impl Stage {
    /// All stages in order.
    pub const ALL: [Stage; 5] = [
        Stage::Behavior,
        Stage::Tokenizer,
        Stage::Collision,
        Stage::UniadGrid,
        Stage::Metrics,
    ];

    /// Short name for reports.
    pub const fn name(self) -> &'static str {
        match self {
            Stage::Behavior => "behavior",
            Stage::Tokenizer => "tokenizer",
            Stage::Collision => "collision",
            Stage::UniadGrid => "uniad_grid",
            Stage::Metrics => "metrics",
        }
    }
}

/// What a workload run produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorkloadSummary {
    /// Cases run.
    pub cases: u32,
    /// CRC-32 over every output of every case, then the final metrics.
    pub digest: u32,
    /// Cases whose decoded plan collides with an agent (oriented boxes).
    pub collisions: u32,
    /// Cases the tokenizer had to clamp.
    pub clamped: u32,
    /// Sentences that failed to parse back (must be 0).
    pub parse_failures: u32,
    /// Clock counts spent per [`Stage`], summed over cases.
    pub stage_counts: [u64; 5],
    /// Planning metrics of the decoded plans against the generated truths.
    pub planning: Option<PlanningReport>,
    /// Behaviour of decoded plans against the truth's behaviour.
    pub behavior: BehaviorAccuracy,
}

/// A straight line whose mean step lies exactly on, or one ulp beside, a behaviour
/// threshold: the cases where a platform difference would show first.
fn threshold_line(rng: &mut Pcg32) -> Trajectory<HORIZON> {
    let t = BehaviorThresholds::DRIVELM;
    let pick = |rng: &mut Pcg32, table: &[f32; 4]| -> f32 {
        let v = table.get(below(rng, 4) as usize).copied().unwrap_or(0.0);
        match below(rng, 3) {
            0 => v,
            1 => f32::from_bits(v.to_bits().wrapping_add(1)),
            _ => f32::from_bits(v.to_bits().wrapping_sub(1)),
        }
    };
    let dx = pick(rng, &t.steer);
    let dy = pick(rng, &t.speed);
    let points = core::array::from_fn(|i| {
        let k = i as f32 + 1.0;
        Vec2::new(dx * k, dy * k)
    });
    Trajectory::new(points).unwrap_or_else(|_| stationary())
}

fn stationary() -> Trajectory<HORIZON> {
    Trajectory::from_valid_points([Vec2::ZERO; HORIZON])
}

/// A kinematic rollout: speed, acceleration and yaw rate drawn at random, integrated at
/// 0.1 s (heading measured from +y toward +x, so positive yaw rate turns right).
fn rollout(rng: &mut Pcg32) -> Trajectory<HORIZON> {
    let mut v = uniform(rng, 0.0, 22.0);
    let accel = uniform(rng, -5.0, 3.0);
    let yaw_rate = if below(rng, 5) == 0 {
        uniform(rng, -1.2, 1.2)
    } else {
        uniform(rng, -0.25, 0.25)
    };
    let mut heading = uniform(rng, -0.05, 0.05);
    let mut pos = Vec2::ZERO;
    let mut points = [Vec2::ZERO; HORIZON];
    let sub = 5;
    let dt = STEP_SECONDS / sub as f32;
    for p in points.iter_mut() {
        for _ in 0..sub {
            v = (v + accel * dt).max(0.0);
            heading += yaw_rate * dt;
            let (s, c) = libm::sincosf(heading);
            pos = pos + Vec2::new(s, c) * (v * dt);
        }
        *p = pos;
    }
    Trajectory::new(points).unwrap_or_else(|_| stationary())
}

/// Agents near the path: some on it (collisions), most beside it, moving at constant
/// velocity with random headings.
fn agents_around(
    rng: &mut Pcg32,
    truth: &Trajectory<HORIZON>,
) -> heapless::Vec<AgentForecast<HORIZON>, MAX_WORKLOAD_AGENTS> {
    let mut agents = heapless::Vec::new();
    let n = below(rng, MAX_WORKLOAD_AGENTS as u32 + 1);
    for _ in 0..n {
        let anchor = truth
            .points()
            .get(below(rng, HORIZON as u32) as usize)
            .copied()
            .unwrap_or(Vec2::ZERO);
        let offset = Vec2::new(uniform(rng, -6.0, 6.0), uniform(rng, -8.0, 8.0));
        let yaw = uniform(rng, -core::f32::consts::PI, core::f32::consts::PI);
        let length = uniform(rng, 0.6, 12.0);
        let width = uniform(rng, 0.6, 2.8);
        let velocity = Vec2::new(uniform(rng, -3.0, 3.0), uniform(rng, -6.0, 6.0));
        let Ok(now) = OrientedBox::from_yaw(anchor + offset, yaw, length, width) else {
            continue;
        };
        if let Ok(f) = AgentForecast::constant_velocity(&now, velocity) {
            let _ = agents.push(f);
        }
    }
    agents
}

/// The next case of the generator.
pub fn generate_case(rng: &mut Pcg32) -> WorkloadCase {
    let truth = if below(rng, 10) == 0 {
        threshold_line(rng)
    } else {
        rollout(rng)
    };
    let agents = agents_around(rng, &truth);
    WorkloadCase { truth, agents }
}

fn feed_points<const N: usize>(d: &mut crc::Digest<'_, u32>, t: &Trajectory<N>) {
    for p in t.points() {
        d.update(&p.x.to_bits().to_le_bytes());
        d.update(&p.y.to_bits().to_le_bytes());
    }
}

fn feed_flags(d: &mut crc::Digest<'_, u32>, flags: &[bool]) {
    for f in flags {
        d.update(&[u8::from(*f)]);
    }
}

fn feed_u64s(d: &mut crc::Digest<'_, u32>, values: &[u64]) {
    for v in values {
        d.update(&v.to_le_bytes());
    }
}

fn feed_f64s(d: &mut crc::Digest<'_, u32>, values: &[f64]) {
    for v in values {
        d.update(&v.to_bits().to_le_bytes());
    }
}

/// Scratch memory of a run: one UniAD grid per step (30 kB), kept outside the stack frame
/// so that small targets can place it statically.
pub struct Scratch {
    grids: [BevOccupancy; HORIZON],
}

impl Scratch {
    /// Zeroed scratch.
    pub const fn new() -> Self {
        Scratch {
            grids: [const { BevOccupancy::new() }; HORIZON],
        }
    }
}

impl Default for Scratch {
    fn default() -> Self {
        Self::new()
    }
}

/// Runs `cases` generated cases from `seed` through behaviour bins and sentences, the
/// tokenizer round trip, the collision check, the UniAD grid and the metrics, digesting
/// every output.
pub fn run_workload<C: Clock>(
    seed: u64,
    cases: u32,
    clock: &mut C,
    scratch: &mut Scratch,
) -> WorkloadSummary {
    let thresholds = BehaviorThresholds::DRIVELM;
    let tokenizer = TrajectoryTokenizer::DEFAULT;
    let footprint = EgoFootprint::NUSCENES;
    let uniad_box = UniadEgoBox::from_footprint(&footprint);
    let mut rng = generator(seed);
    let mut d = CRC32.digest();
    let mut planning = PlanningAccumulator::new();
    let mut behavior = BehaviorAccuracy::new();
    let mut stage_counts = [0u64; 5];
    let (mut collisions, mut clamped, mut parse_failures) = (0u32, 0u32, 0u32);
    let mut charge = |stage: Stage, start: u64, clock: &mut C| {
        let now = clock.now();
        if let Some(c) = stage_counts.get_mut(stage as usize) {
            *c = c.saturating_add(now.saturating_sub(start));
        }
        now
    };

    for _ in 0..cases {
        let case = generate_case(&mut rng);
        feed_points(&mut d, &case.truth);

        let t0 = clock.now();
        let truth_behavior = thresholds.classify(&case.truth);
        let sentence = truth_behavior.sentence();
        let parsed = Behavior::parse_sentence(&sentence);
        let t1 = charge(Stage::Behavior, t0, clock);
        d.update(&[truth_behavior.index() as u8]);
        d.update(sentence.as_bytes());
        match parsed {
            Ok(b) if b == truth_behavior => d.update(&[b.index() as u8]),
            _ => {
                parse_failures += 1;
                d.update(&[0xFF]);
            }
        }

        let encoded: EncodedTrajectory<HORIZON> = tokenizer.encode(&case.truth);
        let mut tokens = [0u32; EncodedTrajectory::<HORIZON>::TOKEN_COUNT];
        let written = encoded.write_tokens(&mut tokens).unwrap_or(0);
        let decoded = tokenizer.decode::<HORIZON>(tokens.get(..written).unwrap_or(&[]));
        let t2 = charge(Stage::Tokenizer, t1, clock);
        for id in tokens {
            d.update(&id.to_le_bytes());
        }
        d.update(&encoded.clamped.count.to_le_bytes());
        if !encoded.clamped.is_clean() {
            clamped += 1;
        }
        let plan = match decoded {
            Ok(p) => {
                d.update(&[1]);
                p
            }
            Err(_) => {
                d.update(&[0]);
                case.truth
            }
        };
        feed_points(&mut d, &plan);

        let report = check_collisions(&plan, &footprint, &case.agents);
        let t3 = charge(Stage::Collision, t2, clock);
        let box_collision = match report {
            Ok(r) => {
                feed_flags(&mut d, &r.per_step);
                match r.first {
                    Some(c) => {
                        collisions += 1;
                        d.update(&[c.step as u8, c.agent as u8]);
                    }
                    None => d.update(&[0xFF, 0xFF]),
                }
                r.per_step
            }
            Err(_) => {
                d.update(&[0xEE]);
                [false; HORIZON]
            }
        };

        rasterize_forecasts(&case.agents, &mut scratch.grids);
        let uniad = uniad_collisions(&plan, &case.truth, &scratch.grids, &uniad_box);
        let t4 = charge(Stage::UniadGrid, t3, clock);
        for g in &scratch.grids {
            d.update(&g.count().to_le_bytes());
        }
        feed_flags(&mut d, &uniad.point);
        feed_flags(&mut d, &uniad.boxed);
        feed_flags(&mut d, &uniad.excluded);

        planning.record(&PlanningFrame {
            plan: &plan,
            truth: &case.truth,
            box_collision,
            uniad: Some(uniad),
        });
        behavior.record(Some(thresholds.classify(&plan)), truth_behavior);
        charge(Stage::Metrics, t4, clock);
    }

    feed_u64s(&mut d, &planning.l2_nm);
    feed_u64s(&mut d, &planning.box_collisions);
    feed_u64s(&mut d, &planning.uniad_box);
    feed_u64s(&mut d, &planning.uniad_point);
    feed_u64s(&mut d, &planning.uniad_excluded);
    let report = planning.report();
    if let Some(r) = &report {
        feed_f64s(&mut d, &r.l2);
        feed_f64s(&mut d, &[r.avg_l2, r.fde, r.collision_mean]);
    }
    feed_u64s(
        &mut d,
        &[
            behavior.both_correct,
            behavior.speed_correct,
            behavior.steer_correct,
        ],
    );
    WorkloadSummary {
        cases,
        digest: d.finalize(),
        collisions,
        clamped,
        parse_failures,
        stage_counts,
        planning: report,
        behavior,
    }
}

#[cfg(test)]
mod tests {
    use super::super::NoClock;
    use super::*;

    #[test]
    fn generator_is_deterministic_and_varied() {
        let mut a = generator(1);
        let mut b = generator(1);
        for _ in 0..50 {
            assert_eq!(generate_case(&mut a), generate_case(&mut b));
        }
        let mut rng = generator(REFERENCE_SEED);
        let mut speeds = [0u32; 5];
        let mut steers = [0u32; 5];
        for _ in 0..1000 {
            let c = generate_case(&mut rng);
            let b = BehaviorThresholds::DRIVELM.classify(&c.truth);
            speeds[b.speed.index()] += 1;
            steers[b.steer.index()] += 1;
        }
        assert!(speeds.iter().all(|&n| n > 10), "{speeds:?}");
        assert!(steers.iter().all(|&n| n > 10), "{steers:?}");
    }

    #[test]
    fn workload_exercises_every_path() {
        let mut scratch = Scratch::new();
        let s = run_workload(REFERENCE_SEED, 300, &mut NoClock, &mut scratch);
        assert_eq!(s.parse_failures, 0);
        assert!(s.collisions > 20 && s.collisions < 280, "{}", s.collisions);
        assert!(s.clamped > 0, "some rollouts leave the tokenizer range");
        let p = s.planning.unwrap();
        assert!(p.uniad_box.unwrap()[2] > 0.0);
        let again = run_workload(REFERENCE_SEED, 300, &mut NoClock, &mut scratch);
        assert_eq!(s.digest, again.digest);
        let other = run_workload(REFERENCE_SEED + 1, 300, &mut NoClock, &mut scratch);
        assert_ne!(s.digest, other.digest);
    }
}
