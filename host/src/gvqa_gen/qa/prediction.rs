//! Prediction (P2): what will happen: the signals, the lanes, the order to notice the
//! objects in, and where each object goes.

use super::carla::{self, RoadSetting};
use super::facts::{affecting_light, affecting_stop_sign};
use super::{lane_setting, node, route_command, ObjectFacts};
use crate::dataset::Stage;
use crate::gvqa_gen::graph::Node;
use crate::gvqa_gen::objects::{Object, ObjectKind};
use crate::gvqa_gen::view::FrameView;
use crate::sim::actor::ActorClass;

const P: Stage = Stage::Prediction;

/// Below this speed (m/s) a moving vehicle goes "slowly" (`carla_vqa_generator.py`
/// lines 2038-2046).
const SLOW_SPEED: f64 = 5.0;

/// The ordinals of the notice list (0,1), after DriveLM-nuScenes' answers.
const ORDINALS: [&str; 6] = [
    "Firstly", "Secondly", "Thirdly", "Fourthly", "Fifthly", "Sixthly",
];

pub(super) fn add(v: &FrameView, objects: &[Object], facts: &[ObjectFacts], out: &mut Vec<Node>) {
    signals(v, objects, out);
    road(v, out);
    notice_order(objects, facts, out);
    per_object(objects, facts, out);
}

/// (1,0) and (2,1), always asked.
fn signals(v: &FrameView, objects: &[Object], out: &mut Vec<Node>) {
    let sign_tags: Vec<String> = objects
        .iter()
        .filter(|o| matches!(o.kind, ObjectKind::StopSign(_)))
        .map(|o| o.tag.clone())
        .collect();
    let a = carla::stop_sign_affects(affecting_stop_sign(v).map(|(_, cleared)| cleared));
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
    let a = carla::light_state(affecting_light(v, objects));
    out.push(node(
        P,
        2,
        1,
        "What is the state of the traffic light?",
        a,
        light_tags,
    ));
}

/// (3,1), (3,5) and (3,6): the lanes to watch and the lane changes.
fn road(v: &FrameView, out: &mut Vec<Node>) {
    let command = route_command(v);
    let road = v.lane.map(|l| RoadSetting {
        same: l.same,
        opposite: l.opposite,
        index: l.index,
        parking: l.parking_right,
    });
    out.push(node(
        P,
        3,
        1,
        format!(
            "The ego vehicle wants to {}. Which lanes are important to watch out for?",
            carla::command_description(command)
        ),
        carla::lanes_to_watch(command, road),
        vec![],
    ));
    out.push(node(
        P,
        3,
        5,
        "In which direction is the ego car allowed to change lanes?",
        carla::ego_lane_change(lane_setting(v)),
        vec![],
    ));
    out.push(node(
        P,
        3,
        6,
        "From which side are other vehicles allowed to change lanes into the ego lane?",
        carla::others_lane_change(lane_setting(v)),
        vec![],
    ));
}

/// (0,1): the attention order over all important objects (names every c-tag).
fn notice_order(objects: &[Object], facts: &[ObjectFacts], out: &mut Vec<Node>) {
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
                    ObjectKind::Junction => "a junction".to_string(),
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
}

/// (4,1), (4,2) and (4,6) per object.
fn per_object(objects: &[Object], facts: &[ObjectFacts], out: &mut Vec<Node>) {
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
            carla::vehicle_heading(&d, f.heading.words())
        };
        out.push(node(
            P,
            4,
            1,
            format!("Where is {} going?", o.phrase),
            going,
            tag.clone(),
        ));
        // Two-wheelers and pedestrians "move", cars "drive" (lines 2039-2046).
        let moves = !a.class.is_vehicle() || a.class.is_two_wheeler();
        out.push(node(
            P,
            4,
            2,
            format!("What is the moving status of {}?", o.phrase),
            carla::vehicle_moving(&d, f.standing, f.speed < SLOW_SPEED, moves),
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
