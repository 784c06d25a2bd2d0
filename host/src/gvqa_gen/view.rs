//! The privileged view of one key frame: the ego frame, the ego's ground-truth future and
//! behaviour, every agent with its future boxes, and the road context the templates ask
//! about. Everything comes from the simulation log, not from the expert's forecasts.

use super::sensor::Sensor;
use crate::dataset::motion::{AgentMotion, EgoMotion, Footprint, MotionFrame, MOTION_VERSION};
use crate::sim::actor::{ActorClass, ActorState};
use crate::sim::ego::{EGO_LENGTH, EGO_REAR_TO_CENTER, EGO_WIDTH};
use crate::sim::episode::{Episode, FrameLog};
use crate::sim::geometry::{EgoFrame, P2};
use crate::sim::network::{Control, LaneKind, LightState, Turn};
use crate::sim::route::Command;
use drivelm_core::behavior::{Behavior, BehaviorThresholds};
use drivelm_core::{Trajectory, Vec2};

/// How far ahead (m) a lane change of the route counts as the current command.
const LANE_CHANGE_LOOKAHEAD: f64 = 30.0;

/// Radius of the agents exported to the motion extension, metres.
pub const AGENT_RADIUS: f64 = 50.0;

/// Where the ego is relative to junctions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JunctionPlace {
    /// Inside a junction.
    Inside,
    /// The next stop line is within 25 m.
    Before(f64),
    /// Neither.
    Away,
}

/// The ego's lane and road.
#[derive(Clone, Copy, Debug)]
pub struct LaneContext {
    /// Lanes in the ego's direction.
    pub same: usize,
    /// Lanes in the opposite direction.
    pub opposite: usize,
    /// The ego's lane, 0 = leftmost.
    pub index: usize,
    /// The lane index the route changes into nearby (a lane change in progress or ahead).
    pub changing_to: Option<usize>,
    /// How far ahead (m) the route leaves the ego's lane, with `changing_to`.
    pub changing_in: Option<f64>,
    /// Parking strip on the ego's right.
    pub parking_right: bool,
    /// Road id.
    pub road: usize,
    /// Direction on the road.
    pub forward: bool,
}

/// A key frame seen with privileged knowledge.
pub struct FrameView<'a> {
    /// The episode.
    pub ep: &'a Episode,
    /// Index of the frame in the log.
    pub index: usize,
    /// The logged frame.
    pub frame: &'a FrameLog,
    /// The ego frame.
    pub ego_frame: EgoFrame,
    /// The ego's future (rear axle, ego frame).
    pub future: Trajectory<6>,
    /// Its behaviour.
    pub behavior: Behavior,
    /// Ego speed at each future step.
    pub future_speeds: [f64; 6],
    /// Where the ego is.
    pub junction: JunctionPlace,
    /// The ego's lane (None inside a junction).
    pub lane: Option<LaneContext>,
    /// Speed limit, m/s.
    pub speed_limit: f64,
    /// The command, and the turn and stop-line distance of the next junction.
    pub command: Command,
    /// Next junction manoeuvre and distance from the ego's front to its stop line.
    pub next_turn: Option<(Turn, f64)>,
    /// The light the ego approaches, state and its position (world).
    pub light: Option<(LightState, f64, P2)>,
    /// Stop sign ahead: distance, cleared, position.
    pub stop_sign: Option<(f64, bool, P2)>,
    /// Static obstacles on the ego's road ahead within 40 m.
    pub obstacles: Vec<ActorState>,
    /// Inside a junction: the road its route enters after it.
    pub entering_road: Option<usize>,
    /// The junction the ego is in or right before (see `junction`).
    pub junction_at: Option<usize>,
    /// The bird's-eye camera setup the frame is pictured in (its image and c-tags).
    pub sensor: Sensor,
}

/// An ego-frame `[x, y]` pair as f32 for the core.
fn v2(p: [f64; 2]) -> Vec2 {
    Vec2::new(p[0] as f32, p[1] as f32)
}

impl<'a> FrameView<'a> {
    /// The view of frame `index` (which needs [`super::keyframes::FUTURE_FRAMES`] of future).
    pub fn new(ep: &'a Episode, index: usize) -> FrameView<'a> {
        let frame = &ep.frames[index];
        let ego_frame = EgoFrame::new(frame.ego.rear);
        let mut pts = [Vec2::ZERO; 6];
        let mut speeds = [0.0; 6];
        for k in 0..6 {
            let f = &ep.frames[index + 2 * (k + 1)];
            pts[k] = v2(ego_frame.point(f.ego.rear.pos));
            speeds[k] = f.ego.speed;
        }
        let future = Trajectory::new(pts)
            .unwrap_or_else(|_| Trajectory::new([Vec2::ZERO; 6]).expect("zeros are valid"));
        let behavior = BehaviorThresholds::DRIVELM.classify(&future);
        let world = &ep.world;
        let route = &world.route;
        let net = &world.net;
        let s_c = frame.ego_s + EGO_REAR_TO_CENTER;
        let s_front = s_c + 0.5 * EGO_LENGTH;
        let rp = route.point_at(s_c);
        let next = route.junctions.iter().find(|rj| rj.exit_s > s_c);
        let junction = match (rp.junction, next) {
            (Some(_), _) => JunctionPlace::Inside,
            (None, Some(rj)) if rj.stop_s - s_front < 25.0 => {
                JunctionPlace::Before(rj.stop_s - s_front)
            }
            _ => JunctionPlace::Away,
        };
        let lane = match net.lanes[rp.lane].kind {
            LaneKind::Road {
                road,
                forward,
                index,
            } => {
                let r = &net.roads[road];
                // A lane change nearby: the lane the route is in 30 m ahead.
                let ahead = route.point_at(s_c + LANE_CHANGE_LOOKAHEAD);
                let changing_to = match net.road_of(ahead.lane) {
                    Some((r2, f2, i2)) if r2 == road && f2 == forward && i2 != index => Some(i2),
                    _ => None,
                };
                let changing_in = changing_to.and_then(|_| {
                    (0..=LANE_CHANGE_LOOKAHEAD as usize)
                        .map(|k| k as f64)
                        .find(|&k| route.point_at(s_c + k).lane != rp.lane)
                });
                Some(LaneContext {
                    same: r.lanes_per_dir,
                    opposite: r.lanes_per_dir,
                    index,
                    changing_to,
                    changing_in,
                    parking_right: r.parking[usize::from(!forward)],
                    road,
                    forward,
                })
            }
            LaneKind::Connector { .. } => None,
        };
        let next_turn = next.map(|rj| (rj.turn, rj.stop_s - s_front));
        let d = &frame.decision;
        let light = match (d.light, next) {
            (Some(state), Some(rj)) => {
                let from = &net.lanes[rj.from_lane];
                Some((state, d.light_distance, light_position(from)))
            }
            _ => None,
        };
        let stop_sign = match (d.stop_sign_distance, next) {
            (Some(dist), Some(rj))
                if matches!(net.junctions[rj.junction].control, Control::Stop) =>
            {
                Some((
                    dist,
                    d.stop_sign_cleared,
                    light_position(&net.lanes[rj.from_lane]),
                ))
            }
            _ => None,
        };
        let obstacles = match lane {
            Some(lc) => frame
                .actors
                .iter()
                .filter(|a| a.class == ActorClass::ConstructionWarning)
                .filter(|a| {
                    let p = ego_frame.point(a.pose.pos);
                    p[1] > 0.0
                        && p[1] < 40.0
                        && net
                            .statics
                            .iter()
                            .any(|o| o.id == a.id && o.road == lc.road)
                })
                .copied()
                .collect(),
            None => Vec::new(),
        };
        let junction_at = match (junction, next) {
            (JunctionPlace::Inside, _) => rp.junction,
            (JunctionPlace::Before(_), Some(rj)) => Some(rj.junction),
            _ => None,
        };
        let entering_road = match (junction, next) {
            (JunctionPlace::Inside, Some(rj)) => net
                .road_of(route.point_at(rj.exit_s + 1.0).lane)
                .map(|(road, _, _)| road),
            _ => None,
        };
        FrameView {
            sensor: Sensor::DEFAULT,
            ep,
            index,
            frame,
            ego_frame,
            future,
            behavior,
            future_speeds: speeds,
            junction,
            lane,
            speed_limit: rp.speed_limit,
            command: frame.command,
            next_turn,
            light,
            stop_sign,
            obstacles,
            entering_road,
            junction_at,
        }
    }

    /// An actor's state `k` future steps ahead (0.5 s each), if it still exists.
    pub fn actor_at(&self, id: u32, k: usize) -> Option<&ActorState> {
        self.ep
            .frames
            .get(self.index + 2 * k)?
            .actors
            .iter()
            .find(|a| a.id == id)
    }

    /// An actor's speed change since the previous logged frame, m/s^2 (0 in the first
    /// frame or when it was not there): what a tracker differencing two frames estimates.
    pub fn acceleration_of(&self, a: &ActorState) -> f64 {
        let before = self
            .index
            .checked_sub(1)
            .and_then(|i| self.ep.frames.get(i))
            .and_then(|f| f.actors.iter().find(|b| b.id == a.id));
        before.map_or(0.0, |b| (a.speed - b.speed) / crate::sim::episode::LOG_DT)
    }

    /// `[x, y, yaw]` of a box in the ego frame.
    pub fn ego_box(&self, a: &ActorState) -> [f64; 3] {
        let p = self.ego_frame.point(a.pose.pos);
        [p[0], p[1], self.ego_frame.yaw(a.pose.yaw)]
    }

    /// The motion extension of the frame.
    pub fn motion(&self) -> MotionFrame {
        let f = self.frame;
        let c = f.ego.center();
        let mut agents: Vec<(f64, &ActorState)> = f
            .actors
            .iter()
            .map(|a| (a.pose.pos.dist(c), a))
            .filter(|(d, _)| *d < AGENT_RADIUS)
            .collect();
        agents.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.id.cmp(&b.1.id)));
        let agents = agents
            .into_iter()
            .map(|(_, a)| AgentMotion {
                id: a.id,
                class: class_name(a.class).to_string(),
                parked: a.parked,
                length: round(a.length, 3),
                width: round(a.width, 3),
                current: round3(self.ego_box(a)),
                velocity: {
                    let v = self.ego_frame.vector(a.velocity());
                    [round(v[0], 3), round(v[1], 3)]
                },
                acceleration: Some(round(self.acceleration_of(a), 3)),
                future: (1..=6)
                    .map(|k| self.actor_at(a.id, k).map(|b| round3(self.ego_box(b))))
                    .collect(),
            })
            .collect();
        MotionFrame {
            version: MOTION_VERSION,
            timestamp: round(f.t, 3),
            ego: EgoMotion {
                reference_point: "rear_axle_center".to_string(),
                footprint: Footprint {
                    length: EGO_LENGTH as f32,
                    width: EGO_WIDTH as f32,
                    center_offset: EGO_REAR_TO_CENTER as f32,
                },
                speed: round(f.ego.speed, 3),
                acceleration: round(f.ego.acceleration, 3),
                yaw_rate: round(f.ego.yaw_rate, 4),
                steer: f.decision.controls.steer,
                command: self.command.name().to_string(),
                future: self.future,
                behavior: self.behavior,
            },
            agents,
        }
    }
}

/// Where the light (or stop sign) of an approach stands: on the right edge of the lane at
/// its stop line.
pub fn light_position(lane: &crate::sim::network::Lane) -> P2 {
    let end = lane.path.length();
    let p = lane.path.point_at(end);
    let dir = P2::from_angle(lane.path.yaw_at(end));
    p - dir.left() * 2.6
}

/// Snake-case class name.
pub fn class_name(c: ActorClass) -> &'static str {
    match c {
        ActorClass::Car => "car",
        ActorClass::Van => "van",
        ActorClass::Truck => "truck",
        ActorClass::Bicycle => "bicycle",
        ActorClass::Motorcycle => "motorcycle",
        ActorClass::Pedestrian => "pedestrian",
        ActorClass::TrafficCone => "traffic_cone",
        ActorClass::ConstructionWarning => "construction_warning",
    }
}

/// Rounds to `d` decimals (keeps the files small and stable).
pub fn round(v: f64, d: i32) -> f64 {
    let k = 10f64.powi(d);
    (v * k).round() / k
}

fn round3(b: [f64; 3]) -> [f64; 3] {
    [round(b[0], 3), round(b[1], 3), round(b[2], 4)]
}
