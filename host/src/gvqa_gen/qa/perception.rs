//! Perception (P1): what is there: the important objects (0,0), the road layout, the
//! light (2,0), the pedestrians (5,0) and the questions about each object.

use super::carla::{self, Direction, Location, Side};
use super::{node, ObjectFacts, Relation};
use crate::dataset::Stage;
use crate::gvqa_gen::graph::Node;
use crate::gvqa_gen::objects::{position_words, Object, ObjectKind};
use crate::gvqa_gen::view::{FrameView, JunctionPlace};
use crate::sim::actor::{ActorClass, ActorState};

const P: Stage = Stage::Perception;

fn with_article(desc: &str) -> String {
    let d = desc.trim_end_matches('.').to_lowercase();
    let vowel = d.starts_with(['a', 'e', 'i', 'o', 'u']);
    format!("{} {d}", if vowel { "an" } else { "a" })
}

/// The c-tags of the objects of one kind.
fn tags_of(objects: &[Object], kind: impl Fn(&ObjectKind) -> bool) -> Vec<String> {
    objects
        .iter()
        .filter(|o| kind(&o.kind))
        .map(|o| o.tag.clone())
        .collect()
}

/// Adds the perception nodes: (0,0) names `all` important objects, the per-object
/// questions ask about `objects` (all but the junction).
pub(super) fn add(
    v: &FrameView,
    all: &[Object],
    objects: &[Object],
    facts: &[ObjectFacts],
    out: &mut Vec<Node>,
) {
    important_objects(all, out);
    road_layout(v, all, objects, out);
    let light_tags = tags_of(objects, |k| matches!(k, ObjectKind::Light(_)));
    let affected = carla::light_affects(super::facts::affecting_light(v, objects).is_some());
    out.push(node(
        P,
        2,
        0,
        "Is the ego vehicle affected by a traffic light?",
        affected,
        light_tags,
    ));
    let peds = tags_of(
        objects,
        |k| matches!(k, ObjectKind::Actor(a) if a.class == ActorClass::Pedestrian),
    );
    let a = carla::pedestrians(peds.len());
    out.push(node(P, 5, 0, "How many pedestrians are there?", a, peds));
    for (o, f) in objects.iter().zip(facts) {
        per_object(v, o, f, out);
    }
}

/// (0,0), DriveLM-nuScenes' form: every important object with its c-tag.
fn important_objects(all: &[Object], out: &mut Vec<Node>) {
    let tags: Vec<String> = all.iter().map(|o| o.tag.clone()).collect();
    let a = if all.is_empty() {
        "There are no important objects in the scene.".to_string()
    } else {
        let parts: Vec<String> = all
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
            if all.len() == 1 { "is" } else { "are" },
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
}

/// The road-layout chain: (3,0), (3,2) twice, (3,3), (3,4) twice, (3,7), (3,9).
fn road_layout(v: &FrameView, all: &[Object], objects: &[Object], out: &mut Vec<Node>) {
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
        tags_of(all, |k| matches!(k, ObjectKind::Junction)),
    ));
    for dir in [Direction::Same, Direction::Opposite] {
        let lanes = v.lane.map(|l| match dir {
            Direction::Same => l.same,
            Direction::Opposite => l.opposite,
        });
        out.push(node(
            P,
            3,
            2,
            carla::lane_count_question(dir),
            carla::lane_count(dir, lanes),
            vec![],
        ));
    }
    let lane = match v.lane {
        Some(l) => format!("The ego vehicle is on lane {}.", l.index),
        None => carla::IN_JUNCTION.to_string(),
    };
    out.push(node(
        P,
        3,
        3,
        "On which lane is the ego vehicle (left most lane of the lanes going in the same direction is indicated with 0)?",
        lane,
        vec![],
    ));
    for side in [Side::Left, Side::Right] {
        // Our markings: the centre line is yellow double solid, the road edge white
        // solid, and white broken lines part the lanes of one direction; a junction has
        // none.
        let marking = v.lane.map(|l| match side {
            Side::Left if l.index == 0 => ("yellow", "double solid"),
            Side::Right if l.index + 1 == l.same => ("white", "solid"),
            _ => ("white", "broken"),
        });
        let word = match side {
            Side::Left => "left",
            Side::Right => "right",
        };
        out.push(node(
            P,
            3,
            4,
            format!("What lane marking is on the {word} side of the ego car?"),
            carla::lane_marking(side, marking),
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
    let obstacle = carla::obstacle_on_road(
        (!v.obstacles.is_empty()).then_some(super::facts::CONSTRUCTION_NAME),
    );
    out.push(node(
        P,
        3,
        9,
        "Is there an obstacle on the current road?",
        obstacle,
        tags_of(objects, |k| matches!(k, ObjectKind::Construction(_))),
    ));
}

/// The perception questions about one object: (4,4), (4,5) and (4,0) for road users,
/// (4,5) for the others.
fn per_object(v: &FrameView, o: &Object, f: &ObjectFacts, out: &mut Vec<Node>) {
    let tag = vec![o.tag.clone()];
    let description = |out: &mut Vec<Node>| {
        out.push(node(
            P,
            4,
            5,
            format!("What is the visual description of {}?", o.tag),
            o.description.clone(),
            tag.clone(),
        ))
    };
    let ObjectKind::Actor(actor) = &o.kind else {
        description(out);
        return;
    };
    out.push(node(
        P,
        4,
        4,
        format!("What is the moving status of object {}?", o.tag),
        f.moving_status,
        tag.clone(),
    ));
    description(out);
    let a = if actor.class == ActorClass::Pedestrian {
        pedestrian_location(v, actor, o.pos)
    } else {
        let d = o.description.trim_end_matches('.').to_lowercase();
        // One notion of standing for every answer (see `STANDING_SPEED`).
        carla::vehicle_location(&d, location(v, o, f), f.carla_yaw, f.standing)
    };
    out.push(node(
        P,
        4,
        0,
        format!("Where on the road is {} located?", o.phrase),
        a,
        tag,
    ));
}

/// Where a vehicle is, in the cases of DriveLM-CARLA's (4,0).
fn location(v: &FrameView, o: &Object, f: &ObjectFacts) -> Location {
    match f.relation {
        Relation::SameDirection(lanes) => Location::SameRoad {
            lanes,
            dir: Direction::Same,
        },
        Relation::Opposite(lanes) => Location::SameRoad {
            lanes,
            dir: Direction::Opposite,
        },
        Relation::InJunction => Location::InJunction,
        _ if f.road.is_some() && f.road == v.entering_road => Location::NextRoad,
        _ => Location::OtherRoad { right: o.pos[0] },
    }
}

/// (4,0) for a pedestrian (our words; DriveLM-CARLA asks it for vehicles only): on the
/// road or the sidewalk, and where.
fn pedestrian_location(v: &FrameView, actor: &ActorState, pos: [f64; 2]) -> String {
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
        position_words(pos)
    )
}
