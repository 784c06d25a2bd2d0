//! One scene: a route driven by the expert, its key frames turned into DriveLM key frames
//! (objects, QA graph, bird's-eye image, motion extension).

use super::bev::{encode_png, render};
use super::graph::link;
use super::keyframes::{select, FUTURE_FRAMES, WARM_UP_FRAMES};
use super::objects::important_objects;
use super::qa::{nodes, STANDING_SPEED};
use super::sensor::Sensor;
use super::splits::Split;
use super::view::FrameView;
use crate::dataset::motion::MOTION_KEY;
use crate::dataset::{KeyFrame, ObjectInfo, QaSet, Scene, Stage};
use crate::sim::actor::ActorClass;
use crate::sim::ego::{EGO_LENGTH, EGO_REAR_TO_CENTER};
use crate::sim::episode::{build_world, run, Episode, SceneKind};
use drivelm_core::behavior::{Behavior, SpeedBin, SteerBin};
use indexmap::IndexMap;
use serde_json::{json, Map};

/// The six camera keys of DriveLM-nuScenes, in file order; only `CAM_FRONT` (the
/// bird's-eye image) is set.
pub const CAMERAS: [&str; 6] = [
    "CAM_FRONT",
    "CAM_FRONT_LEFT",
    "CAM_FRONT_RIGHT",
    "CAM_BACK",
    "CAM_BACK_LEFT",
    "CAM_BACK_RIGHT",
];

/// A 32-hex token from a seed (like nuScenes tokens).
pub fn token(seed: u64, salt: u64) -> String {
    let mix = |mut z: u64| {
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    };
    let a = mix(seed ^ salt.wrapping_mul(0x9e37_79b9_7f4a_7c15));
    let b = mix(a ^ 0x5851_f42d_4c95_7f2d);
    format!("{a:016x}{b:016x}")
}

/// Whether a behaviour is one of the 21 options of the official `convert_data.py`
/// (steering while "not moving" is not among them).
pub fn in_official_list(b: Behavior) -> bool {
    !(b.speed == SpeedBin::Slow2 && b.steer != SteerBin::Straight)
}

/// A generated scene.
pub struct SceneOutput {
    /// Scene token.
    pub token: String,
    /// The scene in DriveLM form.
    pub scene: Scene,
    /// `(relative image path, PNG bytes)` per key frame.
    pub images: Vec<(String, Vec<u8>)>,
    /// Key frames dropped because their behaviour is not in the official option list.
    pub dropped_behaviours: usize,
    /// The referee's verdict on the drive.
    pub outcome: crate::sim::referee::RouteOutcome,
}

/// Frames of a `ped` scene: a pedestrian in the crossing phase is on the ego's route ahead
/// (now or within 3 s, ground truth) and the expert is standing 3 s later.
pub fn is_ped_frame(ep: &Episode, i: usize) -> bool {
    let f = &ep.frames[i];
    let route = &ep.world.route;
    let s_front = f.ego_s + EGO_REAR_TO_CENTER + 0.5 * EGO_LENGTH;
    let v = FrameView::new(ep, i);
    let crossing = f.crossing.iter().any(|id| {
        (0..=6).any(|k| {
            v.actor_at(*id, k).is_some_and(|w| {
                let (s, lat) = route.path.project(
                    w.pose.pos,
                    s_front.min(route.length()),
                    (s_front + 40.0).min(route.length()),
                );
                s > s_front && s < s_front + 40.0 && lat.abs() < 2.8
            })
        })
    });
    let stops =
        (f.ego.speed < 0.1 || v.future_speeds.iter().any(|s| *s < 0.1)) && v.future_speeds[5] < 0.5;
    crossing && stops
}

/// Generates scene `index` of a split from its scene seed, pictured by `sensor`.
pub fn generate_scene(
    split: Split,
    scene_seed: u64,
    sensor: Sensor,
) -> anyhow::Result<SceneOutput> {
    let ep = run(build_world(
        scene_seed,
        SceneKind {
            crossing_pedestrians: split.pedestrians(),
        },
    ));
    let scene_token = token(scene_seed, 0);
    let candidates: Vec<usize> = if split == Split::Ped {
        (WARM_UP_FRAMES..ep.frames.len().saturating_sub(FUTURE_FRAMES))
            .filter(|i| is_ped_frame(&ep, *i))
            .collect()
    } else {
        select(&ep.frames, scene_seed)
    };
    let mut key_frames = IndexMap::new();
    let mut images = Vec::new();
    let mut dropped = 0;
    for i in candidates {
        let v = FrameView {
            sensor,
            ..FrameView::new(&ep, i)
        };
        if !in_official_list(v.behavior) {
            dropped += 1;
            continue;
        }
        let frame_token = token(scene_seed, 1 + i as u64);
        let path = format!("{}/{scene_token}/{frame_token}.png", split.name());
        images.push((path.clone(), encode_png(&render(&v))?));
        key_frames.insert(frame_token, key_frame(&v, Some(&path))?);
    }
    let _ = Stage::ALL;
    let description = describe(&ep);
    let mut extra = Map::new();
    extra.insert(
        "scene_seed".to_string(),
        json!(format!("{scene_seed:#018x}")),
    );
    Ok(SceneOutput {
        token: scene_token,
        scene: Scene {
            scene_description: Some(description),
            key_frames,
            extra,
        },
        images,
        dropped_behaviours: dropped,
        outcome: ep.outcome,
    })
}

/// The DriveLM key frame of a view: its important objects, the QA graph, the camera paths
/// (`image` as `CAM_FRONT`, the others empty) and the motion extension.
pub fn key_frame(v: &FrameView, image: Option<&str>) -> anyhow::Result<KeyFrame> {
    let objects = important_objects(v);
    let mut qa = QaSet::default();
    for (stage, q) in link(&nodes(v, &objects)) {
        qa.stage_mut(stage).push(q);
    }
    // The status says what (4,2) says: one standing speed for every answer.
    let infos: IndexMap<String, ObjectInfo> = objects
        .iter()
        .map(|o| {
            let (category, status) = match o.actor() {
                Some(a) if a.class == ActorClass::Pedestrian => (
                    "Pedestrian",
                    Some(if a.speed >= STANDING_SPEED {
                        "Moving"
                    } else {
                        "Stationary"
                    }),
                ),
                Some(a) if a.class.is_vehicle() => (
                    "Vehicle",
                    Some(if a.speed >= STANDING_SPEED {
                        "Moving"
                    } else {
                        "Stationary"
                    }),
                ),
                _ => ("Traffic element", None),
            };
            (
                o.tag.clone(),
                ObjectInfo {
                    category: category.to_string(),
                    status: status.map(str::to_string),
                    visual_description: o.description.clone(),
                    bbox_2d: o.bbox.to_vec(),
                    extra: Map::new(),
                },
            )
        })
        .collect();
    let mut cams = IndexMap::new();
    for (k, c) in CAMERAS.iter().enumerate() {
        cams.insert(
            c.to_string(),
            (k == 0).then(|| image.map(str::to_string)).flatten(),
        );
    }
    let mut extra = Map::new();
    extra.insert(MOTION_KEY.to_string(), serde_json::to_value(v.motion())?);
    Ok(KeyFrame {
        key_object_infos: Some(infos),
        qa,
        image_paths: Some(cams),
        extra,
    })
}

fn describe(ep: &Episode) -> String {
    use crate::sim::network::{Control, Turn};
    let turns: Vec<String> = ep
        .world
        .route
        .junctions
        .iter()
        .map(|rj| {
            let what = match rj.turn {
                Turn::Left => "turns left",
                Turn::Right => "turns right",
                Turn::Straight => "goes straight",
            };
            let ctl = match ep.world.net.junctions[rj.junction].control {
                Control::Lights(_) => "a junction with traffic lights",
                Control::Stop => "an all-way stop",
            };
            format!("{what} at {ctl}")
        })
        .collect();
    format!(
        "The ego vehicle drives a {:.0} m route through town: it {}, then follows the road to the end of the route.",
        ep.world.route.length(),
        turns.join(", ")
    )
}
