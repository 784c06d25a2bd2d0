//! Perception (P1): what is there.

use super::{count, node, ObjectFacts, Relation};
use crate::dataset::Stage;
use crate::gvqa_gen::graph::Node;
use crate::gvqa_gen::objects::{position_words, Object, ObjectKind};
use crate::gvqa_gen::view::{FrameView, JunctionPlace};
use crate::sim::actor::ActorClass;

const P: Stage = Stage::Perception;

fn with_article(desc: &str) -> String {
    let d = desc.trim_end_matches('.').to_lowercase();
    let vowel = d.starts_with(['a', 'e', 'i', 'o', 'u']);
    format!("{} {d}", if vowel { "an" } else { "a" })
}

pub(super) fn add(v: &FrameView, objects: &[Object], facts: &[ObjectFacts], out: &mut Vec<Node>) {
    let tags: Vec<String> = objects.iter().map(|o| o.tag.clone()).collect();
    let a = if objects.is_empty() {
        "There are no important objects in the scene.".to_string()
    } else {
        let parts: Vec<String> = objects
            .iter()
            .map(|o| {
                format!(
                    "{} {} of the ego vehicle",
                    with_article(&o.description),
                    position_words(o.pos)
                )
            })
            .collect();
        let ids = match tags.len() {
            1 => format!("The ID of this object is {}.", tags[0]),
            _ => format!("The IDs of these objects are {}.", tags.join(", ")),
        };
        format!(
            "There {} {}. {ids}",
            if objects.len() == 1 { "is" } else { "are" },
            parts.join(", ")
        )
    };
    out.push(node(
        P,
        0,
        0,
        "What are the important objects in the current scene? Those objects will be considered for the future reasoning and driving decision.",
        a,
        tags,
    ));
    // Road layout.
    let junction = match v.junction {
        JunctionPlace::Inside => "The ego vehicle is in a junction.",
        JunctionPlace::Before(_) => "The ego vehicle is right before a junction.",
        JunctionPlace::Away => "No, the ego vehicle is not at a junction.",
    };
    out.push(node(
        P,
        3,
        0,
        "Is the ego vehicle at a junction?",
        junction,
        vec![],
    ));
    let in_junction = "It is not possible to tell since the ego vehicle is in a junction.";
    let (same, opp, lane) = match v.lane {
        Some(l) => (
            format!(
                "There {} {} in the same direction.",
                if l.same == 1 { "is" } else { "are" },
                count(l.same, "lane", "lanes")
            ),
            format!(
                "There {} {} in the opposite direction.",
                if l.opposite == 1 { "is" } else { "are" },
                count(l.opposite, "lane", "lanes")
            ),
            format!("The ego vehicle is on lane {}.", l.index),
        ),
        None => (
            in_junction.to_string(),
            in_junction.to_string(),
            in_junction.to_string(),
        ),
    };
    out.push(node(
        P,
        3,
        2,
        "How many lanes are there in the same direction as the ego car?",
        same,
        vec![],
    ));
    out.push(node(
        P,
        3,
        10,
        "How many lanes are there in the opposite direction to the ego car?",
        opp,
        vec![],
    ));
    out.push(node(
        P,
        3,
        3,
        "On which lane is the ego vehicle (left most lane of the lanes going in the same direction is indicated with 0)?",
        lane,
        vec![],
    ));
    for (layer, side) in [(4u8, "left"), (11u8, "right")] {
        let a = match v.lane {
            Some(l) => {
                let kind = match (side, l.index, l.same) {
                    ("left", 0, _) => "yellow double solid",
                    ("right", i, n) if i + 1 == n => "white solid",
                    _ => "white broken",
                };
                format!("The lane marking on the {side} side of the ego car is a {kind} lane.")
            }
            None => {
                "There are no lane markings since the ego vehicle is in a junction.".to_string()
            }
        };
        out.push(node(
            P,
            3,
            layer,
            format!("What lane marking is on the {side} side of the ego car?"),
            a,
            vec![],
        ));
    }
    out.push(node(
        P,
        3,
        7,
        "What is the current speed limit?",
        format!(
            "The current speed limit is {} km/h.",
            (v.speed_limit * 3.6).round() as i64
        ),
        vec![],
    ));
    let obstacle = if v.obstacles.is_empty() {
        "No, there is no obstacle on the current road.".to_string()
    } else {
        "Yes, there is a construction site closing a lane on the current road.".to_string()
    };
    let obstacle_tags = objects
        .iter()
        .filter(|o| matches!(o.kind, ObjectKind::Construction(_)))
        .map(|o| o.tag.clone())
        .collect();
    out.push(node(
        P,
        3,
        9,
        "Is there an obstacle on the current road?",
        obstacle,
        obstacle_tags,
    ));
    let light_tags: Vec<String> = objects
        .iter()
        .filter(|o| matches!(o.kind, ObjectKind::Light(_)))
        .map(|o| o.tag.clone())
        .collect();
    let affected = if super::facts::affecting_light(v, objects).is_some() {
        "Yes, the ego vehicle is affected by a traffic light."
    } else {
        "No, the ego vehicle is not affected by a traffic light."
    };
    out.push(node(
        P,
        2,
        0,
        "Is the ego vehicle affected by a traffic light?",
        affected,
        light_tags,
    ));
    let peds: Vec<String> = objects
        .iter()
        .filter(|o| matches!(o.kind, ObjectKind::Actor(a) if a.class == ActorClass::Pedestrian))
        .map(|o| o.tag.clone())
        .collect();
    let a = match peds.len() {
        0 => "There are no pedestrians.".to_string(),
        1 => "There is one pedestrian.".to_string(),
        n => format!("There are {n} pedestrians."),
    };
    out.push(node(P, 5, 0, "How many pedestrians are there?", a, peds));
    // Per object.
    for (o, f) in objects.iter().zip(facts) {
        let tag = vec![o.tag.clone()];
        if let ObjectKind::Actor(actor) = &o.kind {
            out.push(node(
                P,
                4,
                4,
                format!("What is the moving status of object {}?", o.tag),
                f.moving_status,
                tag.clone(),
            ));
            out.push(node(
                P,
                4,
                5,
                format!("What is the visual description of {}?", o.tag),
                o.description.clone(),
                tag.clone(),
            ));
            let d = o.description.trim_end_matches('.').to_lowercase();
            let a = if actor.class == ActorClass::Pedestrian {
                let on_road = v.ep.world.net.roads.iter().any(|r| {
                    let (s, lat) = r.center.project(actor.pose.pos, 0.0, r.center.length());
                    s > 0.0
                        && s < r.center.length()
                        && lat.abs() < r.lanes_per_dir as f64 * crate::sim::network::LANE_WIDTH
                });
                format!(
                    "The pedestrian is {} {} of the ego vehicle.",
                    if on_road {
                        "on the road"
                    } else {
                        "on the sidewalk"
                    },
                    position_words(o.pos)
                )
            } else {
                // One notion of standing for every answer (see `STANDING_SPEED`).
                let verb = if f.standing { "standing" } else { "driving" };
                match f.relation {
                    Relation::SameDirection(0) => format!("The {d} is on the same road {verb} on the lane of the ego vehicle."),
                    Relation::SameDirection(k) => format!(
                        "The {d} is on the same road {verb} in the same direction. It is {} to the {} of the ego vehicle.",
                        count(k.unsigned_abs() as usize, "lane", "lanes").replace("1 lane", "one lane").replace("2 lanes", "two lanes"),
                        if k > 0 { "right" } else { "left" }
                    ),
                    Relation::Opposite => format!("The {d} is on the same road {verb} in the opposite direction."),
                    Relation::InJunction => format!("The {d} is inside the junction."),
                    _ => format!("The {d} is on another road {} of the ego vehicle.", position_words(o.pos)),
                }
            };
            out.push(node(
                P,
                4,
                0,
                format!("Where on the road is {} located?", o.phrase),
                a,
                tag,
            ));
        } else {
            out.push(node(
                P,
                4,
                5,
                format!("What is the visual description of {}?", o.tag),
                o.description.clone(),
                tag,
            ));
        }
    }
}
