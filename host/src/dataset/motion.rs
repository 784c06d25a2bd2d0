//! The motion-stage extension of a key frame (`"motion"`, next to `key_object_infos`, `QA`
//! and `image_paths`), written by `drivelm generate`: what a trajectory model needs to be
//! trained and checked on the frame.
//!
//! Frame: the ego frame of the key frame, metres, **+x to the right, +y forward, origin =
//! the centre of the ego's rear axle now**; yaw in radians counter-clockwise from +x, so
//! `pi/2` faces forward (as `OrientedBox::from_yaw`). Future steps are 0.5 s apart, the
//! first 0.5 s ahead (6 steps, 3 s); the origin is not a step.

use drivelm_core::behavior::Behavior;
use drivelm_core::collision::EgoFootprint;
use drivelm_core::Trajectory;
use serde::{Deserialize, Serialize};

/// Version of this extension.
pub const MOTION_VERSION: u32 = 1;
/// The key of the extension in a key frame.
pub const MOTION_KEY: &str = "motion";

/// The extension of one key frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionFrame {
    /// [`MOTION_VERSION`].
    pub version: u32,
    /// Simulation time of the frame, seconds from the start of the scene.
    pub timestamp: f64,
    /// The ego.
    pub ego: EgoMotion,
    /// Every agent within 50 m of the ego (traffic, parked cars, pedestrians, static
    /// objects), nearest first.
    pub agents: Vec<AgentMotion>,
}

/// The ego's state, plan context and ground-truth future.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EgoMotion {
    /// The point the waypoints follow: always `"rear_axle_center"`.
    pub reference_point: String,
    /// Box of the ego relative to the reference point: build the core's
    /// [`EgoFootprint`] from it with [`EgoMotion::footprint`].
    pub footprint: Footprint,
    /// Speed, m/s.
    pub speed: f64,
    /// Longitudinal acceleration over the last simulation step, m/s^2 (positive speeding up;
    /// zero while standing, even on the brake).
    pub acceleration: f64,
    /// Yaw rate, rad/s, counter-clockwise (turning left) positive.
    pub yaw_rate: f64,
    /// Steering command of the expert, -1..1, positive to the right.
    pub steer: f64,
    /// Route command: `left`, `right`, `straight` (the manoeuvre at the next junction,
    /// from 40 m before its stop line to its exit) or `follow`.
    pub command: String,
    /// Ground-truth future of the reference point, 6 waypoints `[x, y]`, metres.
    pub future: Trajectory<6>,
    /// Behaviour bins of `future` (`BehaviorThresholds::DRIVELM`); equals the frame's
    /// behaviour answer.
    pub behavior: Behavior,
}

/// The ego's box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Footprint {
    /// Length, metres.
    pub length: f32,
    /// Width, metres.
    pub width: f32,
    /// Distance from the reference point forward to the box centre, metres.
    pub center_offset: f32,
}

impl EgoMotion {
    /// The core's footprint for this ego.
    pub fn footprint(&self) -> EgoFootprint {
        EgoFootprint {
            length: self.footprint.length,
            width: self.footprint.width,
            center_offset: self.footprint.center_offset,
        }
    }
}

/// One agent: its box now, its velocity and its ground-truth future boxes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentMotion {
    /// Id, stable over the scene.
    pub id: u32,
    /// `car`, `van`, `truck`, `bicycle`, `motorcycle`, `pedestrian`, `traffic_cone`,
    /// `construction_warning`.
    pub class: String,
    /// Parked or static (never moves).
    pub parked: bool,
    /// Length along the heading, metres.
    pub length: f64,
    /// Width, metres.
    pub width: f64,
    /// Box now: `[x, y, yaw]` of its centre.
    pub current: [f64; 3],
    /// Velocity now, `[vx, vy]` in m/s in the ego frame.
    pub velocity: [f64; 2],
    /// Longitudinal acceleration now, m/s^2, as a tracker estimates it: the change of speed
    /// over the last logged frame (0.25 s). Absent in files that do not carry it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub acceleration: Option<f64>,
    /// Box `[x, y, yaw]` at each of the 6 future steps; `null` when the agent has left the
    /// simulation (the map edge) by then.
    pub future: Vec<Option<[f64; 3]>>,
}

/// Reads the extension of a key frame (`None` when the frame has none).
pub fn motion_of(frame: &super::KeyFrame) -> Result<Option<MotionFrame>, serde_json::Error> {
    frame
        .extra
        .get(MOTION_KEY)
        .map(|v| serde_json::from_value(v.clone()))
        .transpose()
}
