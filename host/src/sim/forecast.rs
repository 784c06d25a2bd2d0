//! PDM-Lite's forecast of other actors: vehicles roll out a kinematic bicycle model with
//! their last controls held, pedestrians walk on at constant velocity; boxes are inflated
//! as PDM-Lite inflates them (`autopilot.py: predict_other_actors_bounding_boxes`,
//! `forecast_walkers`).

use super::actor::ActorState;
use super::ego::bicycle_step;
use super::geometry::{Pose, WorldBox};

/// Forecast horizon, seconds (`default_forecast_length`).
pub const FORECAST_SECONDS: f64 = 2.0;
/// Forecast rate, Hz (`bicycle_frame_rate`).
pub const FORECAST_HZ: u32 = 20;
/// Forecast steps.
pub const FORECAST_STEPS: usize = (FORECAST_SECONDS * FORECAST_HZ as f64) as usize;
/// Slowest walking speed assumed for a pedestrian (`min_walker_speed`).
pub const MIN_WALKER_SPEED: f64 = 0.5;
/// Smallest half extent of a pedestrian box (`pedestrian_minimum_extent`).
pub const MIN_WALKER_HALF_EXTENT: f64 = 1.5;

/// Boxes of a vehicle at forecast steps 1..=N (index 0 = 1/20 s ahead). `near_lane_change`
/// stretches moving boxes to twice their length as PDM-Lite does.
pub fn forecast_vehicle(a: &ActorState, near_lane_change: bool) -> Vec<WorldBox> {
    let dt = 1.0 / FORECAST_HZ as f64;
    let mut pose = a.pose;
    let mut v = a.speed;
    let mut out = Vec::with_capacity(FORECAST_STEPS);
    // The model turns about the rear axle; the box centre sits half a wheelbase ahead of it.
    let half_wb = 0.5 * a.wheelbase;
    let mut rear = Pose {
        pos: pose.pos - pose.dir() * half_wb,
        yaw: pose.yaw,
    };
    let n = FORECAST_STEPS as f64;
    for i in 1..=FORECAST_STEPS {
        let accel = if a.parked { 0.0 } else { a.controls.accel };
        let (r, vn, _) = bicycle_step(rear, v, a.controls.steer, accel, a.wheelbase.max(0.5), dt);
        rear = r;
        v = vn;
        pose = Pose {
            pos: rear.pos + rear.dir() * half_wb,
            yaw: rear.yaw,
        };
        let (lf, wf) = if v < 1.0 {
            (1.0, 1.0)
        } else {
            let s: f64 = if near_lane_change { 2.0 } else { 1.2 };
            (s.max(1.2 * i as f64 / n), (1.3 * i as f64 / n).max(1.0))
        };
        out.push(WorldBox {
            center: pose.pos,
            yaw: pose.yaw,
            length: a.length * lf,
            width: a.width * wf,
        });
    }
    out
}

/// Boxes of a pedestrian at forecast steps 1..=N.
pub fn forecast_walker(a: &ActorState) -> Vec<WorldBox> {
    let dt = 1.0 / FORECAST_HZ as f64;
    let v = a.pose.dir() * a.speed.max(MIN_WALKER_SPEED);
    let ext = 2.0 * MIN_WALKER_HALF_EXTENT;
    (1..=FORECAST_STEPS)
        .map(|i| WorldBox {
            center: a.pose.pos + v * (i as f64 * dt),
            yaw: a.pose.yaw,
            length: a.length.max(ext),
            width: a.width.max(ext),
        })
        .collect()
}
