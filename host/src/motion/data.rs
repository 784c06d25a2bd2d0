//! Reading motion samples from a generated DriveLM split (`DIR/<split>.json`) without
//! loading its QA graphs: the file is streamed scene by scene and only each key frame's
//! `motion` extension is deserialised, so memory stays bounded by one scene.

use super::sample::{future_boxes, occupancy_boxes, raw_agent, AnnotatedAgent, MotionSample};
use crate::dataset::motion::{MotionFrame, MOTION_KEY};
use drivelm_core::motion::RouteCommand;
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
    let command = RouteCommand::from_name(&m.ego.command)
        .ok_or_else(|| anyhow::anyhow!("{id}: unknown route command `{}`", m.ego.command))?;
    let mut agents = Vec::with_capacity(m.agents.len());
    let mut agent_futures = Vec::with_capacity(m.agents.len());
    let mut annotated = Vec::with_capacity(m.agents.len());
    let mut pedestrian_crossing = false;
    for a in &m.agents {
        if let Some(r) = raw_agent(
            &a.class,
            a.current,
            a.velocity,
            a.acceleration,
            a.length,
            a.width,
        ) {
            agents.push(r);
        }
        if let Some(f) = future_boxes(a.current, &a.future, a.length, a.width) {
            agent_futures.push(f);
        }
        annotated.push(AnnotatedAgent {
            class: a.class.clone(),
            boxes: occupancy_boxes(&a.future, a.length, a.width),
        });
        pedestrian_crossing |= a.class == "pedestrian";
    }
    // The planner sees the nearest agents only (the request's capacity); all of them count
    // for the collision metrics.
    agents.truncate(drivelm_core::motion::MAX_AGENTS);
    Ok(MotionSample {
        id,
        behavior: m.ego.behavior,
        ego_speed: m.ego.speed.clamp(0.0, 69.0) as f32,
        ego_acceleration: m.ego.acceleration.clamp(-19.0, 19.0) as f32,
        ego_yaw_rate: m.ego.yaw_rate.clamp(-2.9, 2.9) as f32,
        command,
        agents,
        future: m.ego.future,
        agent_futures,
        annotated,
        footprint: m.ego.footprint(),
        pedestrian_crossing,
    })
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
