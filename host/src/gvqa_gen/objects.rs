//! The important objects of a key frame (after DriveLM-CARLA's `should_consider_vehicle`):
//! moving vehicles ahead of the ego and visible in the image, pedestrians 1-46 m ahead (the ped frames look 40 m past the bumper), the
//! light and stop sign that affect the ego, construction warnings on its road; each with a
//! c-tag `<cN,CAM_FRONT,x,y>` at its projected centre in the bird's-eye image.

use super::bev::IMAGE_SIZE;
use super::view::FrameView;
use crate::sim::actor::{ActorClass, ActorState, PAINTS};
use crate::sim::geometry::P2;
use crate::sim::network::LightState;

/// Most objects per frame.
pub const MAX_OBJECTS: usize = 6;

/// What an important object is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ObjectKind {
    /// A vehicle or pedestrian.
    Actor(ActorState),
    /// The light facing the ego.
    Light(LightState),
    /// The stop sign facing the ego (cleared or not).
    StopSign(bool),
    /// A construction warning.
    Construction(ActorState),
    /// The junction the ego is in or right before: DriveLM-CARLA's important object "a
    /// junction" (`carla_vqa_generator.py` lines 3344-3366).
    Junction,
}

/// An important object.
#[derive(Clone, Debug)]
pub struct Object {
    /// The c-tag.
    pub tag: String,
    /// What it is.
    pub kind: ObjectKind,
    /// Ego-frame position of its centre.
    pub pos: [f64; 2],
    /// Pixel box `[x_min, y_min, x_max, y_max]` in the image.
    pub bbox: [f64; 4],
    /// e.g. "Red car." (the `Visual_description`).
    pub description: String,
    /// e.g. "the red car that is to the front left of the ego vehicle".
    pub phrase: String,
}

impl Object {
    /// The actor behind the object, if any.
    pub fn actor(&self) -> Option<&ActorState> {
        match &self.kind {
            ObjectKind::Actor(a) | ObjectKind::Construction(a) => Some(a),
            _ => None,
        }
    }
    /// The noun ("car", "traffic light", ...).
    pub fn noun(&self) -> &'static str {
        match &self.kind {
            ObjectKind::Actor(a) | ObjectKind::Construction(a) => a.class.noun(),
            ObjectKind::Light(_) => "traffic light",
            ObjectKind::StopSign(_) => "stop sign",
            ObjectKind::Junction => "junction",
        }
    }
}

/// "to the front", "to the front left", ... of an ego-frame position (CARLA's +-2 m rule;
/// "back" behind the ego).
pub fn position_words(p: [f64; 2]) -> &'static str {
    let side = if p[0] > 2.0 {
        1
    } else if p[0] < -2.0 {
        -1
    } else {
        0
    };
    match (p[1] >= 0.0, side) {
        (true, 0) => "to the front",
        (true, 1) => "to the front right",
        (true, _) => "to the front left",
        (false, 0) => "to the back",
        (false, 1) => "to the back right",
        (false, _) => "to the back left",
    }
}

fn capitalised(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().collect::<String>() + c.as_str(),
        None => String::new(),
    }
}

fn colour(a: &ActorState) -> &'static str {
    PAINTS
        .get(a.paint as usize)
        .map(|p| p.name)
        .unwrap_or("grey")
}

/// Selects and tags the important objects of a frame.
pub fn important_objects(v: &FrameView) -> Vec<Object> {
    let mut picked: Vec<(f64, ObjectKind, [f64; 2], [P2; 4])> = Vec::new();
    let ef = &v.ego_frame;
    let sensor = v.sensor;
    let inside = |p: [f64; 2]| sensor.sees(p);
    // The reason the expert slows down first (it is the most important object).
    let cause_id = v.frame.decision.reduced_by.map(|r| r.1).unwrap_or(u32::MAX);
    for a in &v.frame.actors {
        let p = ef.point(a.pose.pos);
        let consider = match a.class {
            ActorClass::Pedestrian => p[1] >= 1.0 && p[1] <= 46.0,
            c if c.is_vehicle() => !a.parked && p[1] > -1.5 && p[1] < 45.0 && p[0].abs() < 25.0,
            _ => false,
        };
        if consider && inside(p) {
            // The cause of a slowdown first, then pedestrians (vulnerable), then by distance.
            let rank = if a.id == cause_id {
                -2.0
            } else if a.class == ActorClass::Pedestrian {
                -1.0
            } else {
                (p[0] * p[0] + p[1] * p[1]).sqrt()
            };
            picked.push((rank, ObjectKind::Actor(*a), p, a.footprint().corners()));
        }
    }
    picked.sort_by(|a, b| a.0.total_cmp(&b.0));
    picked.truncate(4);
    let square = |c: P2, h: f64| {
        [
            c + P2::new(-h, -h),
            c + P2::new(h, -h),
            c + P2::new(h, h),
            c + P2::new(-h, h),
        ]
    };
    if let Some((state, dist, pos)) = v.light {
        let p = ef.point(pos);
        if dist < super::qa::carla::LIGHT_RANGE && inside(p) {
            picked.insert(0, (0.0, ObjectKind::Light(state), p, square(pos, 1.0)));
        }
    }
    if let Some((dist, cleared, pos)) = v.stop_sign {
        let p = ef.point(pos);
        if dist < super::qa::carla::STOP_SIGN_RANGE && inside(p) {
            picked.insert(0, (0.0, ObjectKind::StopSign(cleared), p, square(pos, 1.0)));
        }
    }
    // The junction follows the signals that control it, before the actors.
    if let Some(id) = v.junction_at {
        let j = &v.ep.world.net.junctions[id];
        let p = ef.point(j.center);
        if inside(p) {
            let after_signals = picked
                .iter()
                .take_while(|o| matches!(o.1, ObjectKind::Light(_) | ObjectKind::StopSign(_)))
                .count();
            picked.insert(
                after_signals,
                (0.0, ObjectKind::Junction, p, square(j.center, j.half)),
            );
        }
    }
    for o in &v.obstacles {
        let p = ef.point(o.pose.pos);
        if inside(p) {
            picked.push((
                0.0,
                ObjectKind::Construction(*o),
                p,
                o.footprint().corners(),
            ));
        }
    }
    picked.truncate(MAX_OBJECTS);
    picked
        .into_iter()
        .enumerate()
        .map(|(i, (_, kind, p, corners))| {
            let (cx, cy) = sensor.to_pixel(p);
            let mut bbox = [
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            ];
            for c in corners {
                let (x, y) = sensor.to_pixel(ef.point(c));
                bbox = [
                    bbox[0].min(x),
                    bbox[1].min(y),
                    bbox[2].max(x),
                    bbox[3].max(y),
                ];
            }
            let max = IMAGE_SIZE as f64 - 0.1;
            let clamp = |x: f64| (x.clamp(0.0, max) * 10.0).round() / 10.0;
            let bbox = [
                clamp(bbox[0]),
                clamp(bbox[1]),
                clamp(bbox[2]),
                clamp(bbox[3]),
            ];
            let tag = format!("<c{},CAM_FRONT,{:.1},{:.1}>", i + 1, clamp(cx), clamp(cy));
            let (description, phrase) = match &kind {
                ObjectKind::Actor(a) if a.class == ActorClass::Pedestrian => (
                    "Pedestrian.".to_string(),
                    format!(
                        "the pedestrian that is {} of the ego vehicle",
                        position_words(p)
                    ),
                ),
                ObjectKind::Actor(a) => {
                    let d = format!("{} {}", colour(a), a.class.noun());
                    (
                        format!("{}.", capitalised(&d)),
                        format!("the {d} that is {} of the ego vehicle", position_words(p)),
                    )
                }
                ObjectKind::Light(s) => (
                    format!("{} light.", capitalised(s.name())),
                    "the traffic light".to_string(),
                ),
                ObjectKind::StopSign(_) => ("Stop sign.".to_string(), "the stop sign".to_string()),
                ObjectKind::Junction => ("Junction.".to_string(), "the junction".to_string()),
                ObjectKind::Construction(_) => (
                    "Construction warning.".to_string(),
                    "the construction warning".to_string(),
                ),
            };
            Object {
                tag,
                kind,
                pos: p,
                bbox,
                description,
                phrase,
            }
        })
        .collect()
}
