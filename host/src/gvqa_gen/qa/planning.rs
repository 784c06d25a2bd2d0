//! Planning (P3): what the ego should do and why.

use super::carla::{self, BrakeReason, Crossing, LaneChange, Signal, SIGNAL_BUCKETS};
use super::facts::{
    affecting_light, affecting_stop_sign, Intent, ObjectAction, CONSTRUCTION_NAME, STANDING_SPEED,
};
use super::{lane_setting, node, route_command, ObjectFacts, Relation};
use crate::dataset::Stage;
use crate::gvqa_gen::graph::Node;
use crate::gvqa_gen::objects::{Object, ObjectKind};
use crate::gvqa_gen::view::{FrameView, JunctionPlace};
use crate::sim::actor::ActorClass;
use crate::sim::expert::Cause;
use crate::sim::network::LightState;

const P: Stage = Stage::Planning;

/// Closer than this (m) to its junction the braking answer places a vehicle on another
/// road by the side of the junction (`carla_vqa_generator.py` line 1030).
const BRAKE_AT_JUNCTION: f64 = 10.0;
/// Closer than this (m) a crossing pedestrian makes the ego stop rather than slow down
/// (`carla_vqa_generator.py` lines 850-856).
const PEDESTRIAN_STOP_DISTANCE: f64 = 10.0;

pub(super) fn add(v: &FrameView, objects: &[Object], facts: &[ObjectFacts], out: &mut Vec<Node>) {
    let d = &v.frame.decision;
    let speed = v.frame.ego.speed;
    let intent = Intent::of(v);
    let lead = objects
        .iter()
        .zip(facts)
        .find(|(_, f)| f.is_leading && matches!(f.relation, Relation::SameDirection(0)));
    let signal = |distance: f64| Signal {
        distance,
        leading: lead.map(|(o, _)| o.pos[1]),
        ego_stands: intent == Intent::Standing,
        ego_speed: speed,
    };
    let tags_of = |sign: bool| -> Vec<String> {
        objects
            .iter()
            .filter(|o| match o.kind {
                ObjectKind::StopSign(_) => sign,
                ObjectKind::Light(_) => !sign,
                _ => false,
            })
            .map(|o| o.tag.clone())
            .collect()
    };
    let sign = affecting_stop_sign(v).map(|(dist, cleared)| (cleared, signal(dist)));
    out.push(node(
        P,
        1,
        1,
        "What should the ego vehicle do based on the stop sign?",
        carla::stop_sign_action(sign),
        if sign.is_some() {
            tags_of(true)
        } else {
            vec![]
        },
    ));
    let light = affecting_light(v, objects);
    // What the ego does at the light is what it does in its future (`intent`): a red or
    // yellow light it does not brake for yet is too far away to act on, or (yellow) too
    // close to stop for.
    let a = match (light, v.light) {
        (Some(LightState::Red), _) if !intent.brakes() => carla::LIGHT_TOO_FAR.to_string(),
        (Some(LightState::Yellow), Some((_, dist, _))) if !intent.brakes() => {
            if dist < SIGNAL_BUCKETS[SIGNAL_BUCKETS.len() - 1] {
                carla::LIGHT_PASS.to_string()
            } else {
                carla::LIGHT_TOO_FAR.to_string()
            }
        }
        (Some(state), Some((_, dist, _))) => {
            let acts = state != LightState::Green && intent.brakes();
            carla::light_action(Some((state, signal(dist))), acts)
        }
        _ => carla::light_action(None, false),
    };
    out.push(node(
        P,
        2,
        2,
        "What should the ego vehicle do based on the traffic light?",
        a,
        if light.is_some() {
            tags_of(false)
        } else {
            vec![]
        },
    ));
    // Our routes never enter a closed lane (they change lanes before or after it), so
    // the obstruction stands beside the ego's lane and it stays on its own.
    let obstruction = v.lane.filter(|_| !v.obstacles.is_empty()).map(|l| {
        let in_ego_lane = v.obstacles.iter().any(|o| {
            v.ep.world.net.statics.iter().any(|s| {
                s.id == o.id && v.ep.world.net.road_of(s.lane) == Some((l.road, l.forward, l.index))
            })
        });
        carla::Obstruction {
            name: CONSTRUCTION_NAME,
            in_ego_lane,
            circumventing: l.changing_to.map(|_| false),
            change: lane_setting(v).map_or(
                LaneChange {
                    left: false,
                    right: false,
                },
                |s| s.change,
            ),
        }
    });
    out.push(node(P, 3, 8, "Does the ego vehicle need to change lanes or deviate from the lane center due to an upcoming obstruction?", carla::obstruction_lane_change(obstruction), vec![]));
    let in_junction = v.junction == JunctionPlace::Inside;
    let clause = carla::command_clause(route_command(v), in_junction);
    for (o, f) in objects.iter().zip(facts) {
        let tag = vec![o.tag.clone()];
        let dsc = o.description.trim_end_matches('.').to_lowercase();
        if let ObjectKind::Actor(a) = &o.kind {
            // "Right to the front" only for the ego's own lane; anything else in the path
            // crosses it.
            let crossing = if !f.in_path {
                Crossing::No
            } else if f.crossing || f.relation != Relation::SameDirection(0) {
                Crossing::Crosses
            } else {
                Crossing::InFront
            };
            out.push(node(
                P,
                4,
                3,
                format!(
                    "The ego vehicle {clause}. Is {} potentially crossing the path of the ego vehicle?",
                    o.phrase
                ),
                carla::vehicle_crossing(&dsc, crossing),
                tag.clone(),
            ));
            let p = o.pos;
            let collide = if p[1] > 0.0 && p[0].abs() < 2.5 {
                "Accelerating and driving straight ahead."
            } else if p[1] < 0.0 && p[0].abs() < 2.5 {
                "Braking suddenly."
            } else if p[0] <= -2.5 && p[0] > -6.0 && p[1].abs() < 15.0 {
                "Changing to the left lane."
            } else if p[0] >= 2.5 && p[0] < 6.0 && p[1].abs() < 15.0 {
                "Changing to the right lane."
            } else if f.in_path {
                "Accelerating and driving on without yielding."
            } else {
                "No such action will lead to a collision."
            };
            out.push(node(
                P,
                4,
                8,
                format!(
                    "What actions taken by the ego vehicle can lead to a collision with {}?",
                    o.tag
                ),
                collide,
                tag.clone(),
            ));
            let _ = a;
        }
        let rules = "The reason is to follow the traffic rules, which has a high probability.";
        let noun = o.noun();
        let traffic_sign = matches!(o.kind, ObjectKind::Light(_) | ObjectKind::StopSign(_));
        let action = match f.action {
            ObjectAction::Stop | ObjectAction::SlowDownAndStop if traffic_sign => {
                format!("The action is to {}. {rules}", f.action.verb())
            }
            ObjectAction::Stop | ObjectAction::SlowDownAndStop => format!("The action is to stop. The reason is to avoid a collision with the {noun}, which has a high probability."),
            ObjectAction::SlowDown => format!("The action is to slow down. The reason is to keep a safe distance from the {noun}, which has a high probability."),
            ObjectAction::KeepWatching => format!("The action is to keep going while watching the {noun}. The reason is that it does not force the ego vehicle to brake yet, which has a high probability."),
            ObjectAction::Keep => "The action is to keep going at the same speed. The reason is there is no safety issue, which has a high probability.".to_string(),
        };
        out.push(node(P, 4, 7, format!("What actions could the ego vehicle take based on {}? Why take this action and what's the probability?", o.tag), action, tag));
    }
    if !objects.is_empty() {
        let tags: Vec<String> = objects.iter().map(|o| o.tag.clone()).collect();
        out.push(node(P, 0, 2, "What is the priority of the objects that the ego vehicle should consider?(in descending order)", format!("{}.", tags.join(", ")), tags));
    }
    // The braking question, after DriveLM-CARLA's (6,0).
    let cause_obj = d.reduced_by.and_then(|(_, id, _)| {
        objects
            .iter()
            .find(|o| o.actor().is_some_and(|a| a.id == id && id != 0))
    });
    let stops = intent.stops();
    // The expert's active constraint names the cause. Where it names the road ahead (or
    // nothing) while the ego brakes before a light that is not green or an uncleared
    // stop sign, that is what holds the ego.
    let mut cause = d.reduced_by.map(|r| r.0);
    if matches!(cause, Some(Cause::RoadAhead) | None) {
        if matches!(light, Some(LightState::Red | LightState::Yellow)) {
            cause = Some(Cause::TrafficLight);
        } else if v.stop_sign.is_some_and(|(_, cleared, _)| !cleared) {
            cause = Some(Cause::StopSign);
        }
    }
    let at_junction = match v.junction {
        JunctionPlace::Inside => true,
        JunctionPlace::Before(dist) => dist < BRAKE_AT_JUNCTION,
        JunctionPlace::Away => false,
    };
    // A leading vehicle is placed by its rough position; another one on another road by
    // its side of the junction the ego is at (lines 1007-1054).
    let vehicle = |o: &Object, verb: Option<&str>, leading: bool| {
        let f = objects
            .iter()
            .position(|x| std::ptr::eq(x, o))
            .map(|i| &facts[i]);
        let other_road = f.is_some_and(|f| {
            !matches!(
                f.relation,
                Relation::SameDirection(_) | Relation::Opposite(_)
            )
        });
        let desc = o.description.trim_end_matches('.').to_lowercase();
        let by_junction = at_junction && other_road && !leading;
        let place = carla::brake_vehicle_place(o.pos[0], by_junction);
        carla::brake(BrakeReason::Vehicle {
            desc: &desc,
            place,
            verb,
        })
    };
    let brake = if !intent.brakes() {
        carla::brake(BrakeReason::None)
    } else {
        match cause {
            Some(Cause::TrafficLight) => carla::brake(BrakeReason::Light(
                light.or(v.light.map(|l| l.0)).unwrap_or(LightState::Red),
            )),
            Some(Cause::StopSign) => carla::brake(BrakeReason::StopSign),
            Some(Cause::Pedestrian) => {
                // Officially "stop" within 10 m (lines 850-863); also when the ego stops.
                let near = d.reduced_by.is_some_and(|r| r.2 < PEDESTRIAN_STOP_DISTANCE);
                let several = objects
                    .iter()
                    .filter(|o| o.actor().is_some_and(|a| a.class == ActorClass::Pedestrian))
                    .count()
                    > 1;
                carla::brake(BrakeReason::Pedestrian {
                    stop: near || stops,
                    several,
                })
            }
            Some(Cause::LeadingVehicle) => match cause_obj {
                Some(o) if stops || o.actor().is_some_and(|a| a.speed < STANDING_SPEED) => {
                    vehicle(o, Some("stop"), true)
                }
                Some(o) => vehicle(o, None, true),
                None => {
                    "The ego vehicle should adjust its speed to the vehicle in front.".to_string()
                }
            },
            Some(Cause::CrossingVehicle) | Some(Cause::RightOfWay) => match cause_obj {
                Some(o) => vehicle(o, Some(if stops { "stop" } else { "brake" }), false),
                None => {
                    "The ego vehicle should yield because of a vehicle that could cross its path."
                        .to_string()
                }
            },
            Some(Cause::StaticObject) => {
                "The ego vehicle should slow down because of an obstacle on its path.".to_string()
            }
            // The official generator leaves a standing ego without a reason to brake,
            // which contradicts its standing behaviour.
            Some(Cause::RoadAhead) | None if intent == Intent::Standing => {
                "The ego vehicle should remain stopped.".to_string()
            }
            Some(Cause::RoadAhead) | None => carla::brake(BrakeReason::TooFast),
        }
    };
    let brake_tags = match (cause_obj, cause) {
        (Some(o), _) => vec![o.tag.clone()],
        (None, Some(Cause::TrafficLight)) if intent.brakes() => tags_of(false),
        (None, Some(Cause::StopSign)) if intent.brakes() => tags_of(true),
        _ => vec![],
    };
    out.push(node(
        P,
        6,
        0,
        "Does the ego vehicle need to brake? Why?",
        brake,
        brake_tags,
    ));
    // Safe and dangerous actions from the expert's actual future.
    let b = v.behavior;
    use drivelm_core::behavior::{SpeedBin, SteerBin};
    let turning = match b.steer {
        SteerBin::Left2 | SteerBin::Left1 => Some("turn left"),
        SteerBin::Right2 | SteerBin::Right1 => Some("turn right"),
        SteerBin::Straight => None,
    };
    // The safe speed action is what the ego does (`intent`), like the braking answer.
    let mut safe: Vec<String> = vec![match intent {
        Intent::Standing => "remain stopped",
        Intent::Stopping => "slow down and stop",
        Intent::Slowing => "decelerate gradually",
        Intent::Accelerating => "accelerate",
        Intent::Keeping => "keep going at the same speed",
    }
    .into()];
    if let Some(t) = turning {
        safe.push(format!("{t} along the route"));
    } else if b.speed != SpeedBin::Slow2 {
        safe.push("keep the lane".into());
    }
    let mut danger: Vec<String> = Vec::new();
    if stops || facts.iter().any(|f| f.is_cause) {
        danger.push("accelerate".into());
        danger.push("go ahead without stopping".into());
    } else {
        danger.push("brake suddenly".into());
    }
    match turning {
        Some("turn left") => danger.push("turn right".into()),
        Some(_) => danger.push("turn left".into()),
        None => danger.push("back up".into()),
    }
    let cap = |v: Vec<String>| {
        let s = v.join(", ");
        let mut c = s.chars();
        match c.next() {
            Some(f) => format!("{}{}.", f.to_uppercase(), c.as_str()),
            None => String::new(),
        }
    };
    out.push(node(
        P,
        6,
        1,
        "In this scenario, what are safe actions to take for the ego vehicle?",
        cap(safe),
        vec![],
    ));
    out.push(node(
        P,
        6,
        2,
        "In this scenario, what are dangerous actions to take for the ego vehicle?",
        cap(danger),
        vec![],
    ));
    let _ = ActorClass::Car;
}
