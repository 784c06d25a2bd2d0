//! Prediction (P2): what will happen.

use super::{node, ObjectFacts};
use crate::dataset::Stage;
use crate::gvqa_gen::graph::Node;
use crate::gvqa_gen::objects::{Object, ObjectKind};
use crate::gvqa_gen::view::FrameView;
use crate::sim::actor::ActorClass;
use crate::sim::route::Command;

const P: Stage = Stage::Prediction;

const ORDINALS: [&str; 6] = [
    "Firstly", "Secondly", "Thirdly", "Fourthly", "Fifthly", "Sixthly",
];

pub(super) fn add(v: &FrameView, objects: &[Object], facts: &[ObjectFacts], out: &mut Vec<Node>) {
    let sign_tags: Vec<String> = objects
        .iter()
        .filter(|o| matches!(o.kind, ObjectKind::StopSign(_)))
        .map(|o| o.tag.clone())
        .collect();
    let a = match v.stop_sign {
        Some((_, false, _)) => {
            "Yes, the ego vehicle is affected by a stop sign, which has not been cleared yet."
        }
        Some((_, true, _)) => {
            "Yes, the ego vehicle was affected by a stop sign, which has already been cleared."
        }
        None => "No, the ego vehicle is not affected by a stop sign.",
    };
    out.push(node(
        P,
        1,
        0,
        "Is the ego vehicle affected by a stop sign?",
        a,
        sign_tags,
    ));
    let light_tags: Vec<String> = objects
        .iter()
        .filter(|o| matches!(o.kind, ObjectKind::Light(_)))
        .map(|o| o.tag.clone())
        .collect();
    let a = match super::facts::affecting_light(v, objects) {
        Some(s) => format!("The traffic light is {}.", s.name()),
        None => "There is no traffic light affecting the ego vehicle.".to_string(),
    };
    out.push(node(
        P,
        2,
        1,
        "What is the state of the traffic light?",
        a,
        light_tags,
    ));
    let (wants, watch) = match v.command {
        Command::Left => (
            "go left at the next intersection",
            "The ego vehicle should pay particular attention to oncoming traffic and to traffic coming from the left and the right side of the intersection.",
        ),
        Command::Right => (
            "go right at the next intersection",
            "The ego vehicle should pay particular attention to traffic coming straight ahead from the left side of the intersection and to oncoming traffic turning left.",
        ),
        Command::Straight => (
            "go straight at the next intersection",
            "The ego vehicle should pay particular attention to traffic coming from the left and the right side of the intersection.",
        ),
        Command::Follow => match v.lane.and_then(|l| l.changing_to.map(|t| t < l.index)) {
            Some(true) => ("do a lane change to the left", "The ego vehicle should pay particular attention to the lane on the left, including traffic coming from behind."),
            Some(false) => ("do a lane change to the right", "The ego vehicle should pay particular attention to the lane on the right, including traffic coming from behind."),
            None => ("follow the road", "The ego vehicle should pay particular attention to its own lane and to vehicles changing into it."),
        },
    };
    out.push(node(
        P,
        3,
        1,
        format!("The ego vehicle wants to {wants}. Which lanes are important to watch out for?"),
        watch,
        vec![],
    ));
    let a = match v.lane {
        None => "The ego vehicle can not change lanes since it is in a junction.".to_string(),
        Some(l) => {
            let left = l.index > 0;
            let right = l.index + 1 < l.same;
            match (left, right) {
                (true, true) => "The ego vehicle can change lanes to the left and to the right.".to_string(),
                (true, false) => "The ego vehicle can only change to the left lane.".to_string(),
                (false, true) => "The ego vehicle can only change to the right lane.".to_string(),
                (false, false) => "The ego vehicle can not change lanes since there is only one lane in its direction.".to_string(),
            }
        }
    };
    out.push(node(
        P,
        3,
        5,
        "In which direction is the ego car allowed to change lanes?",
        a,
        vec![],
    ));
    // The attention order over all important objects (names every c-tag).
    if !objects.is_empty() {
        let parts: Vec<String> = objects
            .iter()
            .zip(facts)
            .enumerate()
            .map(|(i, (o, f))| {
                let state = match &o.kind {
                    ObjectKind::Light(s) => format!("a {} traffic light", s.name()),
                    ObjectKind::StopSign(_) => "a stop sign".to_string(),
                    ObjectKind::Construction(_) => "a construction warning".to_string(),
                    ObjectKind::Actor(_) => match f.moving_status {
                        "Stopped." => format!("a {} that is not moving", o.noun()),
                        "Turn left." => format!("a {} that is turning left", o.noun()),
                        "Turn right." => format!("a {} that is turning right", o.noun()),
                        _ => format!("a {} that is going ahead", o.noun()),
                    },
                };
                let action = f.action.verb();
                format!(
                    "{} notice that {}. The object is {state}, so the ego vehicle should {action}.",
                    ORDINALS[i.min(5)],
                    o.tag
                )
            })
            .collect();
        out.push(node(
            P,
            0,
            1,
            "Which objects should the ego vehicle notice, in which order, when it is getting to the next possible location? What is the state of each and what action should the ego vehicle take?",
            parts.join(" "),
            objects.iter().map(|o| o.tag.clone()).collect(),
        ));
    }
    for (o, f) in objects.iter().zip(facts) {
        let tag = vec![o.tag.clone()];
        let ObjectKind::Actor(a) = &o.kind else {
            let yes = if f.in_path { "Yes." } else { "No." };
            out.push(node(
                P,
                4,
                6,
                format!(
                    "Would {} be in the moving direction of the ego vehicle?",
                    o.tag
                ),
                yes,
                tag,
            ));
            continue;
        };
        let d = o.description.trim_end_matches('.').to_lowercase();
        let going = if a.class == ActorClass::Pedestrian {
            if !f.standing {
                "The pedestrian is walking across the road.".to_string()
            } else {
                "The pedestrian is standing still.".to_string()
            }
        } else {
            let w = f.heading.words();
            format!("The {d} is {w}.")
        };
        out.push(node(
            P,
            4,
            1,
            format!("Where is {} going?", o.phrase),
            going,
            tag.clone(),
        ));
        let status = if f.standing {
            "not moving"
        } else if f.speed < 5.0 {
            if a.class.is_vehicle() && !a.class.is_two_wheeler() {
                "driving slowly"
            } else {
                "moving slowly"
            }
        } else if a.class.is_two_wheeler() {
            "moving"
        } else {
            "driving"
        };
        out.push(node(
            P,
            4,
            2,
            format!("What is the moving status of {}?", o.phrase),
            format!("The {d} is {status}."),
            tag.clone(),
        ));
        let yes = if f.in_path { "Yes." } else { "No." };
        out.push(node(
            P,
            4,
            6,
            format!(
                "Would {} be in the moving direction of the ego vehicle?",
                o.tag
            ),
            yes,
            tag,
        ));
    }
}
