//! Facts about each important object, computed once from ground truth and shared by the
//! templates of all stages.

use super::super::objects::{Object, ObjectKind};
use super::super::view::FrameView;
use crate::sim::actor::{ActorClass, ActorState};
use crate::sim::ego::{EGO_LENGTH, EGO_WIDTH};
use crate::sim::geometry::{wrap_angle, WorldBox};
use crate::sim::network::LaneKind;

/// Where a vehicle is relative to the ego's lane.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Relation {
    /// Same road and direction, `delta` lanes to the right (negative: left).
    SameDirection(i64),
    /// Same road, opposite direction.
    Opposite,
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
    /// The nuScenes moving-status answer ("Going ahead.", "Turn left.", ...).
    pub moving_status: &'static str,
    /// Its current or future box (3 s) overlaps the ego's future swept path.
    pub in_path: bool,
    /// It moves across the ego's heading (more than 45 degrees off).
    pub crossing: bool,
    /// The expert slows down because of it.
    pub is_cause: bool,
    /// It is one of the expert's leading vehicles.
    pub is_leading: bool,
    /// Lane relation.
    pub relation: Relation,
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
                let first = future.first().copied().unwrap_or(*a);
                let last = future.last().copied().unwrap_or(*a);
                let turn = wrap_angle(last.pose.yaw - first.pose.yaw);
                let moved = last.pose.pos.dist(first.pose.pos);
                let moving_status = if moved < 1.0 {
                    "Stopped."
                } else if turn > 0.5 && a.class != ActorClass::Pedestrian {
                    "Turn left."
                } else if turn < -0.5 && a.class != ActorClass::Pedestrian {
                    "Turn right."
                } else {
                    "Going ahead."
                };
                let crossing = wrap_angle(a.pose.yaw - v.frame.ego.rear.yaw).abs()
                    > std::f64::consts::FRAC_PI_4
                    && a.speed > 0.3;
                ObjectFacts {
                    speed: a.speed,
                    moving_status,
                    in_path,
                    crossing,
                    is_cause: cause_id == Some(a.id),
                    is_leading: d.leading.contains(&a.id),
                    relation: relation(v, a),
                }
            }
            ObjectKind::Light(_) => ObjectFacts {
                speed: 0.0,
                moving_status: "Stopped.",
                in_path: true,
                crossing: false,
                is_cause: d.light_hazard,
                is_leading: false,
                relation: Relation::None,
            },
            ObjectKind::StopSign(_) => ObjectFacts {
                speed: 0.0,
                moving_status: "Stopped.",
                in_path: true,
                crossing: false,
                is_cause: d.stop_sign_hazard,
                is_leading: false,
                relation: Relation::None,
            },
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
                Relation::Opposite
            }
        }
        _ => Relation::OtherRoad,
    }
}
