//! Reading motion samples from a generated DriveLM split (`DIR/<split>.json`) without
//! loading its QA graphs: the file is streamed scene by scene and only each key frame's
//! `motion` extension is deserialised, so memory stays bounded by one scene.

use super::sample::{
    future_boxes, occupancy_boxes, planner_request, raw_agent, AnnotatedAgent, MotionSample,
};
use crate::dataset::motion::{MotionFrame, MOTION_KEY};
use drivelm_core::motion::{MotionRequest, RawAgent, RouteCommand};
use drivelm_core::Behavior;
use indexmap::IndexMap;
use serde::de::{DeserializeSeed, IgnoredAny, MapAccess, Visitor};
use serde::Deserialize;
use std::fmt;
use std::path::Path;

#[derive(Deserialize)]
struct SceneMotion {
    key_frames: IndexMap<String, FrameMotion>,
}

#[derive(Deserialize)]
struct FrameMotion {
    #[serde(rename = "motion")]
    motion: Option<MotionFrame>,
    #[serde(flatten)]
    _rest: IndexMap<String, IgnoredAny>,
}

/// Converts one key frame's extension into a sample.
pub fn sample_of(id: String, m: &MotionFrame) -> anyhow::Result<MotionSample> {
    let command = route_command(m).map_err(|e| anyhow::anyhow!("{id}: {e}"))?;
    let mut agent_futures = Vec::with_capacity(m.agents.len());
    let mut annotated = Vec::with_capacity(m.agents.len());
    let mut pedestrian_crossing = false;
    for a in &m.agents {
        if let Some(f) = future_boxes(a.current, &a.future, a.length, a.width) {
            agent_futures.push(f);
        }
        annotated.push(AnnotatedAgent {
            class: a.class.clone(),
            boxes: occupancy_boxes(&a.future, a.length, a.width),
        });
        pedestrian_crossing |= a.class == "pedestrian";
    }
    let [ego_speed, ego_acceleration, ego_yaw_rate] = ego_inputs(m);
    Ok(MotionSample {
        id,
        behavior: m.ego.behavior,
        ego_speed,
        ego_acceleration,
        ego_yaw_rate,
        command,
        agents: planner_agents(m).collect(),
        future: m.ego.future,
        agent_futures,
        annotated,
        footprint: m.ego.footprint(),
        pedestrian_crossing,
    })
}

/// The planner's request for a frame told `behavior`: exactly what
/// `sample_of(..)?.request_with(behavior)` gives, without building the boxes that only the
/// metrics read (the agent plans every frame; those boxes were most of its planning glue).
pub fn request_of(m: &MotionFrame, behavior: Option<Behavior>) -> anyhow::Result<MotionRequest> {
    let agents: Vec<RawAgent> = planner_agents(m).collect();
    planner_request(behavior, ego_inputs(m), route_command(m)?, &agents)
        .map_err(|e| anyhow::anyhow!("motion request: {e}"))
}

fn route_command(m: &MotionFrame) -> anyhow::Result<RouteCommand> {
    RouteCommand::from_name(&m.ego.command)
        .ok_or_else(|| anyhow::anyhow!("unknown route command `{}`", m.ego.command))
}

/// The ego's speed, acceleration and yaw rate, clamped to the ranges a request takes.
fn ego_inputs(m: &MotionFrame) -> [f32; 3] {
    [
        m.ego.speed.clamp(0.0, 69.0) as f32,
        m.ego.acceleration.clamp(-19.0, 19.0) as f32,
        m.ego.yaw_rate.clamp(-2.9, 2.9) as f32,
    ]
}

/// The agents the planner sees: the nearest ones (the record lists them nearest first), as
/// many as a request holds; all of them count for the collision metrics.
fn planner_agents(m: &MotionFrame) -> impl Iterator<Item = RawAgent> + '_ {
    m.agents
        .iter()
        .filter_map(|a| {
            raw_agent(
                &a.class,
                a.current,
                a.velocity,
                a.acceleration,
                a.length,
                a.width,
            )
        })
        .take(drivelm_core::motion::MAX_AGENTS)
}

struct Scenes<'a> {
    out: &'a mut Vec<MotionSample>,
}

impl<'de> Visitor<'de> for Scenes<'_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a DriveLM file: an object of scenes")
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        while let Some(scene) = map.next_key::<String>()? {
            let s: SceneMotion = map.next_value()?;
            for (frame, f) in s.key_frames {
                let id = format!("{scene}_{frame}");
                let Some(m) = f.motion else {
                    return Err(serde::de::Error::custom(format!(
                        "{id}: key frame has no `{MOTION_KEY}` extension"
                    )));
                };
                let sample = sample_of(id, &m).map_err(serde::de::Error::custom)?;
                self.out.push(sample);
            }
        }
        Ok(())
    }
}

impl<'de> DeserializeSeed<'de> for Scenes<'_> {
    type Value = ();
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_map(self)
    }
}

/// Every key frame of a generated split as a motion sample.
pub fn read_samples(path: &Path) -> anyhow::Result<Vec<MotionSample>> {
    let file = std::fs::File::open(path)
        .map_err(|e| anyhow::anyhow!("{}: cannot read: {e}", path.display()))?;
    let mut de =
        serde_json::Deserializer::from_reader(std::io::BufReader::with_capacity(1 << 20, file));
    let mut out = Vec::new();
    Scenes { out: &mut out }
        .deserialize(&mut de)
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    de.end()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(out)
}

/// The samples of split `split` in folder `dir` (`dir/<split>.json`).
pub fn read_split(dir: &Path, split: &str) -> anyhow::Result<Vec<MotionSample>> {
    read_samples(&dir.join(format!("{split}.json")))
}
