//! Training and evaluation samples of the motion stage: what the planner is asked (a
//! [`MotionRequest`] built exactly as onboard) and the ground-truth future, plus what the
//! metrics need (agents' true future boxes).

use drivelm_core::collision::uniad::OccupancyForecast;
use drivelm_core::collision::{AgentForecast, EgoFootprint, OrientedBox};
use drivelm_core::motion::prefix::prefix;
use drivelm_core::motion::{vocab, MotionConfig, MotionRequest, RawAgent, RouteCommand};
use drivelm_core::tokenizer::{AxisBins, TrajectoryTokenizer, DEFAULT_BINS};
use drivelm_core::{Behavior, Trajectory, HORIZON};

/// One frame for the motion stage.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionSample {
    /// Where the sample comes from (scene/frame), for reports.
    pub id: String,
    /// Behaviour of the ground-truth future (the paper's B*).
    pub behavior: Behavior,
    /// Ego speed now, m/s.
    pub ego_speed: f32,
    /// Ego longitudinal acceleration now, m/s^2.
    pub ego_acceleration: f32,
    /// Ego yaw rate now, rad/s (left positive).
    pub ego_yaw_rate: f32,
    /// Route command.
    pub command: RouteCommand,
    /// Agents now (validated into the request).
    pub agents: Vec<RawAgent>,
    /// Ground-truth future of the ego.
    pub future: Trajectory<HORIZON>,
    /// Ground-truth future boxes of the agents (for the oriented-box collision check).
    pub agent_futures: Vec<AgentForecast<HORIZON>>,
    /// Every agent as annotated: its class and its box at the future steps where it is
    /// present (UniAD's occupancy is drawn from these).
    pub annotated: Vec<AnnotatedAgent>,
    /// The ego's footprint.
    pub footprint: EgoFootprint,
    /// Whether a pedestrian crosses the ego's path (the `ped` split).
    pub pedestrian_crossing: bool,
}

/// An agent's class and annotated future boxes.
#[derive(Debug, Clone, PartialEq)]
pub struct AnnotatedAgent {
    /// nuScenes-style class name.
    pub class: String,
    /// Box at each future step, `None` where the agent is absent.
    pub boxes: OccupancyForecast<HORIZON>,
}

/// With or without the behaviour as context.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BehaviorContext {
    /// The ground-truth behaviour (the paper's B*).
    GroundTruth,
    /// No behaviour (the BLIP-RT-2 analogue).
    None,
}

impl MotionSample {
    /// The request the planner gets for this sample.
    pub fn request(
        &self,
        ctx: BehaviorContext,
    ) -> Result<MotionRequest, drivelm_core::motion::RequestError> {
        self.request_with(match ctx {
            BehaviorContext::GroundTruth => Some(self.behavior),
            BehaviorContext::None => None,
        })
    }

    /// The request the planner gets for this sample when told `behavior` (the agent's B
    /// answer, or none).
    pub fn request_with(
        &self,
        behavior: Option<Behavior>,
    ) -> Result<MotionRequest, drivelm_core::motion::RequestError> {
        planner_request(
            behavior,
            [self.ego_speed, self.ego_acceleration, self.ego_yaw_rate],
            self.command,
            &self.agents,
        )
    }

    /// Agents' true future boxes, for the oriented-box check (boxes that left the scene
    /// are held at their last known position).
    pub fn truth_boxes(&self) -> &[AgentForecast<HORIZON>] {
        &self.agent_futures
    }

    /// UniAD's occupancy agents: vehicle classes only, each only where annotated.
    pub fn uniad_occupancy(&self) -> impl Iterator<Item = OccupancyForecast<HORIZON>> + '_ {
        self.annotated
            .iter()
            .filter(|a| uniad_vehicle(&a.class))
            .map(|a| a.boxes)
    }
}

/// A training sequence: `positions()` input tokens and the 12 target bins (alternating x,
/// y) predicted from the last 12 inputs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Sequence {
    /// Input token ids: prefix, SOT, x0, y0, ..., x5 (the last bin is never an input).
    pub inputs: Vec<u32>,
    /// Target bins: x0, y0, ..., x5, y5.
    pub targets: [u16; 2 * HORIZON],
}

/// Builds the training sequence of `req` with target `future`.
pub fn sequence(
    cfg: &MotionConfig,
    tok: &TrajectoryTokenizer,
    req: &MotionRequest,
    future: &Trajectory<HORIZON>,
) -> Sequence {
    let enc = tok.encode(future);
    let layout = tok.layout();
    let mut inputs: Vec<u32> = prefix(cfg, req).iter().copied().collect();
    inputs.push(layout.sot());
    let mut targets = [0u16; 2 * HORIZON];
    for (i, [bx, by]) in enc.bins.iter().enumerate() {
        targets[2 * i] = *bx;
        targets[2 * i + 1] = *by;
        inputs.push(layout.x_token(*bx));
        if i + 1 < HORIZON {
            inputs.push(layout.y_token(*by));
        }
    }
    debug_assert_eq!(inputs.len(), cfg.positions());
    Sequence { inputs, targets }
}

/// A tokenizer whose ranges cover the training futures (plus a 5 % margin), 256 bins per
/// axis with 0 at a bin centre, ids at the motion vocabulary's trajectory offset.
pub fn fit_tokenizer(samples: &[MotionSample]) -> anyhow::Result<TrajectoryTokenizer> {
    let xs = samples
        .iter()
        .flat_map(|s| s.future.points().iter().map(|p| p.x));
    let ys = samples
        .iter()
        .flat_map(|s| s.future.points().iter().map(|p| p.y));
    let x =
        AxisBins::fit(xs, DEFAULT_BINS, 0.05).map_err(|e| anyhow::anyhow!("lateral range: {e}"))?;
    let y = AxisBins::fit_zero_centred(ys, DEFAULT_BINS, 0.05)
        .map_err(|e| anyhow::anyhow!("longitudinal range: {e}"))?;
    TrajectoryTokenizer::new(x, y, vocab::TRAJECTORY_OFFSET).map_err(|e| anyhow::anyhow!("{e}"))
}

/// An agent of a sample from its class name and box, in the core's terms.
pub fn raw_agent(
    class: &str,
    current: [f64; 3],
    velocity: [f64; 2],
    acceleration: Option<f64>,
    length: f64,
    width: f64,
) -> Option<RawAgent> {
    use drivelm_core::motion::AgentClass;
    let class = match class {
        "car" | "van" | "truck" => AgentClass::Vehicle,
        "bicycle" | "motorcycle" => AgentClass::Cyclist,
        "pedestrian" => AgentClass::Pedestrian,
        _ => AgentClass::Static,
    };
    Some(RawAgent {
        class: class as u8,
        x: current[0] as f32,
        y: current[1] as f32,
        yaw: current[2] as f32,
        vx: velocity[0] as f32,
        vy: velocity[1] as f32,
        accel: acceleration.unwrap_or(0.0).clamp(-19.0, 19.0) as f32,
        length: length as f32,
        width: width as f32,
    })
}

/// The request the planner gets: the behaviour it is told (or none), the ego's speed,
/// acceleration and yaw rate, the route command and the agents, validated as onboard.
pub fn planner_request(
    behavior: Option<Behavior>,
    [speed, acceleration, yaw_rate]: [f32; 3],
    command: RouteCommand,
    agents: &[RawAgent],
) -> Result<MotionRequest, drivelm_core::motion::RequestError> {
    MotionRequest::from_raw(
        behavior.map(|b| (b.speed.index() as u8, b.steer.index() as u8)),
        Some(speed),
        command as u8,
        agents,
    )?
    .with_dynamics(Some(acceleration), Some(yaw_rate))
}

/// Whether a class counts in UniAD's occupancy labels (`occflow_label.py`,
/// `vehicle_classes`: car, bus, construction_vehicle, bicycle, motorcycle, truck, trailer;
/// nuScenes files vans under car).
pub fn uniad_vehicle(class: &str) -> bool {
    matches!(
        class,
        "car"
            | "van"
            | "truck"
            | "bus"
            | "trailer"
            | "construction_vehicle"
            | "bicycle"
            | "motorcycle"
    )
}

/// An agent's annotated future boxes for UniAD's occupancy (absent steps stay absent).
pub fn occupancy_boxes(
    future: &[Option<[f64; 3]>],
    length: f64,
    width: f64,
) -> OccupancyForecast<HORIZON> {
    let mut boxes = [None; HORIZON];
    for (slot, p) in boxes.iter_mut().zip(future) {
        *slot = p.and_then(|p| pose_box(p, length, width));
    }
    OccupancyForecast { boxes }
}

/// The box of an agent of `length` x `width` at pose `[x, y, yaw]` (none if degenerate).
fn pose_box(p: [f64; 3], length: f64, width: f64) -> Option<OrientedBox> {
    OrientedBox::from_yaw(
        drivelm_core::Vec2::new(p[0] as f32, p[1] as f32),
        p[2] as f32,
        length as f32,
        width as f32,
    )
    .ok()
}

/// An agent's true future as boxes (steps it is absent repeat the last known box).
pub fn future_boxes(
    current: [f64; 3],
    future: &[Option<[f64; 3]>],
    length: f64,
    width: f64,
) -> Option<AgentForecast<HORIZON>> {
    let mk = |p: [f64; 3]| pose_box(p, length, width);
    let mut last = mk(current)?;
    let mut boxes = [last; HORIZON];
    for (slot, f) in boxes
        .iter_mut()
        .zip(future.iter().chain(std::iter::repeat(&None)))
    {
        if let Some(p) = f {
            if let Some(b) = mk(*p) {
                last = b;
            }
        }
        *slot = last;
    }
    Some(AgentForecast { boxes })
}
