//! Planning (P3): what the ego should do and why.

use super::facts::{affecting_light, Intent, ObjectAction, STANDING_SPEED};
use super::{command_clause, node, ObjectFacts, Relation};
use crate::dataset::Stage;
use crate::gvqa_gen::graph::Node;
use crate::gvqa_gen::objects::{Object, ObjectKind};
use crate::gvqa_gen::view::FrameView;
use crate::sim::actor::ActorClass;
use crate::sim::expert::Cause;
use crate::sim::network::LightState;

const P: Stage = Stage::Planning;

pub(super) fn add(v: &FrameView, objects: &[Object], facts: &[ObjectFacts], out: &mut Vec<Node>) {
    let d = &v.frame.decision;
    let speed = v.frame.ego.speed;
    let intent = Intent::of(v);
    let lead = objects
        .iter()
        .zip(facts)
        .find(|(_, f)| f.is_leading && matches!(f.relation, Relation::SameDirection(0)));
    if let Some((_, cleared, _)) = v.stop_sign {
        let tags = objects
            .iter()
            .filter(|o| matches!(o.kind, ObjectKind::StopSign(_)))
            .map(|o| o.tag.clone())
            .collect();
        let a = if cleared {
            "The ego vehicle can accelerate and continue driving if the intersection is clear because it has already stopped at the stop sign."
        } else if lead.is_some() {
            "The ego vehicle should stay behind the vehicle in front and then stop at the stop sign."
        } else if speed > 5.0 {
            "The ego vehicle should slow down and stop at the stop sign."
        } else {
            "The ego vehicle should stop at the stop sign and wait until it may go."
        };
        out.push(node(
            P,
            1,
            1,
            "What should the ego vehicle do based on the stop sign?",
            a,
            tags,
        ));
    }
    if let Some(state) = affecting_light(v, objects) {
        let tags = objects
            .iter()
            .filter(|o| matches!(o.kind, ObjectKind::Light(_)))
            .map(|o| o.tag.clone())
            .collect();
        // What the ego does at the light is what it does in its future (`intent`): a red
        // light it does not brake for yet is still too far away to act on.
        let a = match (state, intent) {
            (LightState::Green, _) => match lead {
                Some(_) => "The ego vehicle can continue driving but should pay attention to the vehicle in front.",
                None => "The ego vehicle can continue driving because the light is green.",
            },
            (LightState::Yellow, i) if !i.brakes() => "The ego vehicle should continue through the junction because it is too close to the stop line to stop safely.",
            (LightState::Yellow, _) => "The ego vehicle should slow down and prepare to stop at the traffic light.",
            // DriveLM-CARLA's answer for a light it does not act on yet
            // (`carla_vqa_generator.py` line 1338, branch DriveLM-CARLA).
            (LightState::Red, i) if !i.brakes() => "The traffic light is too far away to affect the ego vehicle.",
            (LightState::Red, _) if lead.is_some() => "The ego vehicle should stop and stay behind other vehicles that are standing at the red light.",
            (LightState::Red, Intent::Standing) => "The ego vehicle should remain stopped at the traffic light.",
            (LightState::Red, _) => "The ego vehicle should slow down and stop at the traffic light.",
        };
        out.push(node(
            P,
            2,
            2,
            "What should the ego vehicle do based on the traffic light?",
            a,
            tags,
        ));
    }
    let a = match v.lane.and_then(|l| l.changing_to.map(|t| (t, l.index))) {
        Some((t, i)) => format!(
            "The ego vehicle is changing to the {} lane to follow its route; no obstruction blocks its own lane.",
            if t < i { "left" } else { "right" }
        ),
        None => "No, the ego vehicle can stay on its current lane.".to_string(),
    };
    out.push(node(P, 3, 8, "Does the ego vehicle need to change lanes or deviate from the lane center due to an upcoming obstruction?", a, vec![]));
    for (o, f) in objects.iter().zip(facts) {
        let tag = vec![o.tag.clone()];
        let dsc = o.description.trim_end_matches('.').to_lowercase();
        if let ObjectKind::Actor(a) = &o.kind {
            // "Right to the front" only for the ego's own lane; anything else in the path
            // crosses it.
            let crossing = if !f.in_path {
                format!("No, the {dsc} is not crossing paths with the ego vehicle.")
            } else if f.crossing || f.relation != Relation::SameDirection(0) {
                format!("Yes, the {dsc} is crossing the path of the ego vehicle.")
            } else {
                format!("Yes, the {dsc} is right to the front of the ego vehicle, so the ego vehicle should pay attention to not crash into it.")
            };
            out.push(node(
                P,
                4,
                3,
                format!(
                    "The ego vehicle {}. Is {} potentially crossing the path of the ego vehicle?",
                    command_clause(v),
                    o.phrase
                ),
                crossing,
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
    // "stop", or "remain stopped" for an ego that already stands.
    let stop = if intent == Intent::Standing {
        "remain stopped"
    } else {
        "stop"
    };
    // The expert's active constraint names the cause. Where it names the road ahead (or
    // nothing) while the ego brakes before a light that is not green or an uncleared
    // stop sign, that is what holds the ego.
    let mut cause = d.reduced_by.map(|r| r.0);
    if matches!(cause, Some(Cause::RoadAhead) | None) {
        if matches!(
            affecting_light(v, objects),
            Some(LightState::Red | LightState::Yellow)
        ) {
            cause = Some(Cause::TrafficLight);
        } else if v.stop_sign.is_some_and(|(_, cleared, _)| !cleared) {
            cause = Some(Cause::StopSign);
        }
    }
    let brake = if !intent.brakes() {
        "There is no reason for the ego vehicle to brake.".to_string()
    } else {
        match cause {
            Some(Cause::TrafficLight) => {
                format!(
                    "The ego vehicle should {stop} because of the traffic light that is not green."
                )
            }
            Some(Cause::StopSign) => {
                format!("The ego vehicle should {stop} because of the stop sign.")
            }
            Some(Cause::Pedestrian) => {
                let near = d.reduced_by.is_some_and(|r| r.2 < 10.0);
                format!("The ego vehicle should {} because of the pedestrian that is crossing the road.", if near || stops { stop } else { "slow down" })
            }
            Some(Cause::LeadingVehicle) => match cause_obj {
                Some(o) if stops || o.actor().is_some_and(|a| a.speed < STANDING_SPEED) => {
                    format!("The ego vehicle should {stop} because of {}.", o.phrase)
                }
                Some(o) => format!(
                    "The ego vehicle should adjust its speed to the speed of {}.",
                    o.phrase
                ),
                None => {
                    "The ego vehicle should adjust its speed to the vehicle in front.".to_string()
                }
            },
            Some(Cause::CrossingVehicle) | Some(Cause::RightOfWay) => match cause_obj {
                Some(o) => format!(
                    "The ego vehicle should {} because of {}, which could cross its path.",
                    if stops { stop } else { "brake" },
                    o.phrase
                ),
                None => {
                    "The ego vehicle should yield because of a vehicle that could cross its path."
                        .to_string()
                }
            },
            Some(Cause::StaticObject) => {
                "The ego vehicle should slow down because of an obstacle on its path.".to_string()
            }
            Some(Cause::RoadAhead) | None if intent == Intent::Standing => {
                "The ego vehicle should remain stopped.".to_string()
            }
            Some(Cause::RoadAhead) | None => {
                if v.next_turn.is_some_and(|(_, dist)| dist < 40.0)
                    && !matches!(
                        v.command,
                        crate::sim::route::Command::Straight | crate::sim::route::Command::Follow
                    )
                {
                    "The ego vehicle should slow down for the turn ahead.".to_string()
                } else {
                    "The ego vehicle should brake because it is too fast for the road ahead."
                        .to_string()
                }
            }
        }
    };
    let brake_tags = cause_obj.map(|o| vec![o.tag.clone()]).unwrap_or_default();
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
