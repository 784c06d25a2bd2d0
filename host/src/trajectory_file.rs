//! The trajectory file read by `drivelm analyze`: plans in the ego frame, optional ground
//! truth, and the agents around them.
//!
//! ```json
//! {
//!   "config": { "thresholds": {...}, "tokenizer": {...}, "footprint": {...}, "uniad_footprint": {...} },
//!   "trajectories": [
//!     { "id": "cruise",
//!       "plan": [[0.0, 3.4], [0.0, 6.8], [0.0, 10.2], [0.0, 13.6], [0.0, 17.0], [0.0, 20.4]],
//!       "truth": [[...6 points...]],
//!       "agents": [
//!         { "id": "van", "length": 5.2, "width": 2.0, "now": [0.2, 30.0, 1.5708], "velocity": [0.0, 0.0] },
//!         { "id": "bike", "class": "bicycle", "length": 1.8, "width": 0.7, "forecast": [[x, y, yaw], ... 6 boxes] }
//!       ] }
//!   ]
//! }
//! ```
//! Coordinates are metres in the ego frame (+x right, +y forward, origin = ego now),
//! waypoints every 0.5 s; `yaw` is radians counter-clockwise from +x (pi/2 faces forward);
//! `velocity` is metres per second. Every section of `config` is optional.

use drivelm_core::collision::{AgentForecast, EgoFootprint, OrientedBox};
use drivelm_core::{
    BehaviorThresholds, Trajectory, TrajectoryTokenizer, Vec2, HORIZON, STEP_SECONDS,
};
use serde::Deserialize;

/// Top level of a trajectory file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectoryFile {
    /// Replacements for the built-in tables.
    #[serde(default)]
    pub config: AnalysisConfig,
    /// The cases.
    pub trajectories: Vec<TrajectoryCase>,
}

/// Tables a file may override.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisConfig {
    /// Behaviour bin thresholds.
    #[serde(default)]
    pub thresholds: Option<BehaviorThresholds>,
    /// Trajectory tokenizer.
    #[serde(default)]
    pub tokenizer: Option<TrajectoryTokenizer>,
    /// Ego footprint for the oriented-box check (default: nuScenes').
    #[serde(default)]
    pub footprint: Option<EgoFootprint>,
    /// Ego box of UniAD's grid collision (default: UniAD's own, 4.084 m x 1.85 m, 0.5 m
    /// ahead, whatever `footprint` says).
    #[serde(default)]
    pub uniad_footprint: Option<EgoFootprint>,
}

/// One plan with its context.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectoryCase {
    /// Name shown in reports.
    pub id: String,
    /// The planned trajectory.
    pub plan: Trajectory<HORIZON>,
    /// The ground-truth trajectory, for planning metrics.
    #[serde(default)]
    pub truth: Option<Trajectory<HORIZON>>,
    /// Other agents.
    #[serde(default)]
    pub agents: Vec<AgentSpec>,
}

/// An agent: its size and either an explicit forecast or a state to extrapolate.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentSpec {
    /// Name shown in reports.
    pub id: String,
    /// Length along its heading, metres.
    pub length: f32,
    /// Width, metres.
    pub width: f32,
    /// nuScenes-style class (`car`, `pedestrian`, `traffic_cone`, ...). UniAD's occupancy
    /// holds vehicle classes only; an agent without a class counts as a vehicle.
    #[serde(default)]
    pub class: Option<String>,
    /// Box `[x, y, yaw]` at each of the 6 future steps.
    #[serde(default)]
    pub forecast: Option<[[f32; 3]; HORIZON]>,
    /// Box `[x, y, yaw]` now, extrapolated at constant `velocity`.
    #[serde(default)]
    pub now: Option<[f32; 3]>,
    /// Velocity `[vx, vy]` in metres per second, with `now`.
    #[serde(default)]
    pub velocity: Option<[f32; 2]>,
}

impl AgentSpec {
    /// The agent's box at every future step.
    pub fn forecast(&self) -> Result<AgentForecast<HORIZON>, String> {
        let make = |[x, y, yaw]: [f32; 3]| {
            OrientedBox::from_yaw(Vec2::new(x, y), yaw, self.length, self.width)
        };
        match (&self.forecast, &self.now, &self.velocity) {
            (Some(steps), None, None) => {
                let mut boxes = Vec::with_capacity(HORIZON);
                for (i, s) in steps.iter().enumerate() {
                    boxes.push(make(*s).map_err(|e| format!("forecast[{i}]: {e}"))?);
                }
                let boxes: [OrientedBox; HORIZON] = boxes
                    .try_into()
                    .map_err(|_| "forecast needs 6 boxes".to_string())?;
                Ok(AgentForecast { boxes })
            }
            (None, Some(now), Some([vx, vy])) => {
                let b = make(*now).map_err(|e| format!("now: {e}"))?;
                let per_step = Vec2::new(vx * STEP_SECONDS, vy * STEP_SECONDS);
                AgentForecast::constant_velocity(&b, per_step).map_err(|e| format!("velocity: {e}"))
            }
            _ => Err("give either `forecast`, or both `now` and `velocity`".to_string()),
        }
    }
}
