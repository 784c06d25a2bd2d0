//! Facts about each important object, computed once from ground truth and shared by the
//! templates of all stages.

use super::super::objects::{Object, ObjectKind};
use super::super::view::FrameView;
use crate::sim::actor::{ActorClass, ActorState};
use crate::sim::ego::{EGO_LENGTH, EGO_WIDTH};
use crate::sim::geometry::{wrap_angle, WorldBox};
use crate::sim::network::{LaneKind, LightState};
use drivelm_core::behavior::SpeedBin;

/// What (3,8) and (3,9) call our closures, after DriveLM-CARLA's ConstructionObstacle
/// (`carla_vqa_generator.py` lines 1508-1519).
pub const CONSTRUCTION_NAME: &str = "construction warning";

/// Below this speed (m/s) a vehicle is standing: DriveLM-CARLA's generator calls an
/// object "standing" under 0.5 m/s. Every answer about moving or standing uses it.
pub const STANDING_SPEED: f64 = 0.5;
/// A change of the ego's speed over its 3 s future (m/s) that counts as speeding up or
/// slowing down rather than keeping the speed.
const SPEED_CHANGE: f64 = 1.0;
/// How far ahead (m) a leading vehicle in the ego's lane counts as in its path:
/// DriveLM-CARLA's `hazard_detected_20` (`carla_vqa_generator.py` lines 1831-1857).
const LEADING_DISTANCE: f64 = 20.0;
/// Steering (CARLA's [-1, 1], negative to the left) beyond which a vehicle turns, and
/// beyond which it turns slightly: DriveLM-CARLA's (4,1) thresholds
/// (`carla_vqa_generator.py` lines 2089-2097, branch DriveLM-CARLA).
const TURN_STEER: f64 = 0.1;
const SLIGHT_STEER: f64 = 0.03;

/// What the ego does over its future, read from the same 3 s window as its behaviour:
/// the braking, safe-action and light answers all derive from it, so they cannot
/// disagree with each other or with the behaviour.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Intent {
    /// The behaviour is "not moving".
    Standing,
    /// It comes to a stop.
    Stopping,
    /// It slows down.
    Slowing,
    /// It speeds up.
    Accelerating,
    /// It keeps its speed.
    Keeping,
}

impl Intent {
    /// The ego's intent in frame `v`.
    pub fn of(v: &FrameView) -> Intent {
        let now = v.frame.ego.speed;
        let end = v.future_speeds[5];
        if v.behavior.speed == SpeedBin::Slow2 {
            Intent::Standing
        } else if end < STANDING_SPEED {
            Intent::Stopping
        } else if end < now - SPEED_CHANGE {
            Intent::Slowing
        } else if end > now + SPEED_CHANGE {
            Intent::Accelerating
        } else {
            Intent::Keeping
        }
    }

    /// Whether the ego brakes, stops or stays stopped.
    pub fn brakes(self) -> bool {
        matches!(self, Intent::Standing | Intent::Stopping | Intent::Slowing)
    }

    /// Whether the ego ends up standing.
    pub fn stops(self) -> bool {
        matches!(self, Intent::Standing | Intent::Stopping)
    }
}

/// Which way an object goes, by its steering now (the (4,1) and (4,4) answers share it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Heading {
    /// Straight on.
    Straight,
    /// Slightly to the left.
    SlightLeft,
    /// To the left.
    Left,
    /// Slightly to the right.
    SlightRight,
    /// To the right.
    Right,
}

impl Heading {
    fn of_steer(steer: f64) -> Heading {
        if steer < -TURN_STEER {
            Heading::Left
        } else if steer < -SLIGHT_STEER {
            Heading::SlightLeft
        } else if steer > TURN_STEER {
            Heading::Right
        } else if steer > SLIGHT_STEER {
            Heading::SlightRight
        } else {
            Heading::Straight
        }
    }

    /// "turning left", "going straight", ...
    pub fn words(self) -> &'static str {
        match self {
            Heading::Straight => "going straight",
            Heading::SlightLeft => "turning slightly left",
            Heading::Left => "turning left",
            Heading::SlightRight => "turning slightly right",
            Heading::Right => "turning right",
        }
    }
}

/// What the ego should do because of one object; the notice list (0,1) and the action
/// question (4,7) both say it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObjectAction {
    /// Stop (or stay stopped).
    Stop,
    /// Slow down and stop (a yellow light).
    SlowDownAndStop,
    /// Slow down.
    SlowDown,
    /// Keep going while watching it (it is in the path but does not brake the ego yet).
    KeepWatching,
    /// Keep going at the same speed.
    Keep,
}

impl ObjectAction {
    /// The verb phrase after "should".
    pub fn verb(self) -> &'static str {
        match self {
            ObjectAction::Stop => "stop",
            ObjectAction::SlowDownAndStop => "slow down and stop",
            ObjectAction::SlowDown => "slow down",
            ObjectAction::KeepWatching => "keep going while watching it",
            ObjectAction::Keep => "keep going at the same speed",
        }
    }
}

/// The traffic light that affects the ego: the one it approaches, when it is among the
/// important objects (so that the light questions name it).
pub fn affecting_light(v: &FrameView, objects: &[Object]) -> Option<LightState> {
    let (state, _, _) = v.light?;
    objects
        .iter()
        .any(|o| matches!(o.kind, ObjectKind::Light(_)))
        .then_some(state)
}

/// The stop sign that affects the ego, as (distance, cleared): one closer than
/// DriveLM-CARLA's 40 m (`carla_vqa_generator.py` line 533).
pub fn affecting_stop_sign(v: &FrameView) -> Option<(f64, bool)> {
    v.stop_sign
        .filter(|s| s.0 < super::carla::STOP_SIGN_RANGE)
        .map(|(d, cleared, _)| (d, cleared))
}

/// Where a vehicle is relative to the ego's lane.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Relation {
    /// Same road and direction, `delta` lanes to the right (negative: left).
    SameDirection(i64),
    /// Same road, opposite direction, `delta` lanes to the right (always negative: the
    /// opposite lanes lie left of the ego's).
    Opposite(i64),
    /// Inside a junction.
    InJunction,
    /// Another road.
    OtherRoad,
    /// Not a vehicle.
    None,
}

/// Ground-truth facts about an object.
#[derive(Clone, Debug)]
pub struct ObjectFacts {
    /// Speed now, m/s.
    pub speed: f64,
    /// Below [`STANDING_SPEED`] now.
    pub standing: bool,
    /// Where it goes over its 3 s future.
    pub heading: Heading,
    /// The nuScenes moving-status answer ("Going ahead.", "Turn left.", ...), from
    /// `standing` and `heading`.
    pub moving_status: &'static str,
    /// Its current or future box (3 s) overlaps the ego's future swept path, or it is a
    /// leading vehicle in the ego's lane (DriveLM-CARLA counts those as in the path).
    pub in_path: bool,
    /// It moves across the ego's heading (more than 45 degrees off).
    pub crossing: bool,
    /// The expert slows down because of it.
    pub is_cause: bool,
    /// It is one of the expert's leading vehicles.
    pub is_leading: bool,
    /// Lane relation.
    pub relation: Relation,
    /// The road it drives on (`None` in a junction or off the roads).
    pub road: Option<usize>,
    /// Its heading relative to the ego's in CARLA's convention: degrees, clockwise
    /// positive, 0 = the ego's heading.
    pub carla_yaw: f64,
    /// What the ego should do because of it.
    pub action: ObjectAction,
}

fn ego_path_boxes(v: &FrameView) -> Vec<WorldBox> {
    // The ego's box along its real future, in world coordinates, every 0.5 s and now.
    let mut out = Vec::with_capacity(7);
    for k in 0..=6 {
        let f = &v.ep.frames[v.index + 2 * k];
        let c = f.ego.center();
        out.push(WorldBox {
            center: c,
            yaw: f.ego.rear.yaw,
            length: EGO_LENGTH + 0.6,
            width: EGO_WIDTH + 0.4,
        });
    }
    // Fill between the samples so that fast motion leaves no gaps.
    let mut dense = Vec::with_capacity(out.len() * 4);
    for w in out.windows(2) {
        for j in 0..4 {
            let t = j as f64 / 4.0;
            dense.push(WorldBox {
                center: w[0].center.lerp(w[1].center, t),
                yaw: w[0].yaw + wrap_angle(w[1].yaw - w[0].yaw) * t,
                ..w[0]
            });
        }
    }
    dense.push(out[out.len() - 1]);
    dense
}

impl ObjectFacts {
    /// Facts of `o` in frame `v`.
    pub fn of(v: &FrameView, o: &Object) -> ObjectFacts {
        let d = &v.frame.decision;
        let cause_id = d.reduced_by.map(|r| r.1);
        match &o.kind {
            ObjectKind::Actor(a) | ObjectKind::Construction(a) => {
                let future: Vec<ActorState> = (0..=6)
                    .filter_map(|k| v.actor_at(a.id, k).copied())
                    .collect();
                let path = ego_path_boxes(v);
                let origin = v.frame.ego.center();
                let in_path = future.iter().any(|b| {
                    let ob = b.footprint().to_core(origin);
                    path.iter().any(|e| match (e.to_core(origin), ob) {
                        (Some(e), Some(ob)) => e.intersects(&ob),
                        _ => false,
                    })
                });
                let heading = Heading::of_steer(a.controls.steer);
                let standing = a.speed < STANDING_SPEED;
                let turns = a.class != ActorClass::Pedestrian;
                let moving_status = match heading {
                    _ if standing => "Stopped.",
                    Heading::Left if turns => "Turn left.",
                    Heading::Right if turns => "Turn right.",
                    _ => "Going ahead.",
                };
                let crossing = wrap_angle(a.pose.yaw - v.frame.ego.rear.yaw).abs()
                    > std::f64::consts::FRAC_PI_4
                    && a.speed > 0.3;
                let relation = relation(v, a);
                let road = v
                    .frame
                    .lanes
                    .iter()
                    .find(|l| l.0 == a.id)
                    .and_then(|&(_, lane, _)| v.ep.world.net.road_of(lane))
                    .map(|(road, _, _)| road);
                // Our world turns counter-clockwise for a positive yaw; CARLA clockwise.
                let carla_yaw = -wrap_angle(a.pose.yaw - v.frame.ego.rear.yaw).to_degrees();
                let is_leading = d.leading.contains(&a.id);
                // DriveLM-CARLA's leading-vehicle rule: the vehicle that affects the ego
                // within 20 m ahead in its lane is in its path.
                let ahead = o.pos[1];
                let in_front = is_leading
                    && relation == Relation::SameDirection(0)
                    && ahead > 0.0
                    && ahead < LEADING_DISTANCE;
                let in_path = in_path || in_front;
                let is_cause = cause_id == Some(a.id);
                let intent = Intent::of(v);
                let action = match intent {
                    _ if !is_cause => {
                        if in_path {
                            ObjectAction::KeepWatching
                        } else {
                            ObjectAction::Keep
                        }
                    }
                    Intent::Standing | Intent::Stopping => ObjectAction::Stop,
                    Intent::Slowing => ObjectAction::SlowDown,
                    Intent::Accelerating | Intent::Keeping => ObjectAction::KeepWatching,
                };
                ObjectFacts {
                    speed: a.speed,
                    standing,
                    heading,
                    moving_status,
                    in_path,
                    crossing,
                    is_cause,
                    is_leading,
                    relation,
                    road,
                    carla_yaw,
                    action,
                }
            }
            ObjectKind::Light(state) => {
                let brakes = Intent::of(v).brakes();
                let action = match state {
                    LightState::Red if brakes => ObjectAction::Stop,
                    LightState::Yellow if brakes => ObjectAction::SlowDownAndStop,
                    _ => ObjectAction::Keep,
                };
                ObjectFacts::fixed(d.light_hazard, action)
            }
            // A junction asks nothing of the ego by itself (its signals and traffic do).
            ObjectKind::Junction => ObjectFacts::fixed(false, ObjectAction::Keep),
            ObjectKind::StopSign(cleared) => {
                let action = if !cleared && Intent::of(v).brakes() {
                    ObjectAction::Stop
                } else {
                    ObjectAction::Keep
                };
                ObjectFacts::fixed(d.stop_sign_hazard, action)
            }
        }
    }
}

impl ObjectFacts {
    /// The facts of a light or a sign: standing, in the path.
    fn fixed(is_cause: bool, action: ObjectAction) -> ObjectFacts {
        ObjectFacts {
            speed: 0.0,
            standing: true,
            heading: Heading::Straight,
            moving_status: "Stopped.",
            in_path: true,
            crossing: false,
            is_cause,
            is_leading: false,
            relation: Relation::None,
            road: None,
            carla_yaw: 0.0,
            action,
        }
    }
}

fn relation(v: &FrameView, a: &ActorState) -> Relation {
    if !a.class.is_vehicle() {
        return Relation::None;
    }
    let net = &v.ep.world.net;
    let Some(&(_, lane, _)) = v.frame.lanes.iter().find(|l| l.0 == a.id) else {
        return Relation::OtherRoad;
    };
    match (net.lanes[lane].kind, v.lane) {
        (LaneKind::Connector { .. }, _) => Relation::InJunction,
        (
            LaneKind::Road {
                road,
                forward,
                index,
            },
            Some(me),
        ) if road == me.road => {
            if forward == me.forward {
                Relation::SameDirection(index as i64 - me.index as i64)
            } else {
                // Lane 0 of either direction is the one beside the centre line.
                Relation::Opposite(-(me.index as i64 + 1 + index as i64))
            }
        }
        _ => Relation::OtherRoad,
    }
}
