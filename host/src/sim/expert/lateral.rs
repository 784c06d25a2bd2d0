//! PDM-Lite's lateral PID on the heading error to a look-ahead point of the route
//! (`lateral_controller.py: LateralPIDController`): the error is the angle in degrees / 90,
//! the integral the mean of the last 6 errors, the derivative the last difference.

use crate::sim::geometry::{wrap_angle, Pose};
use crate::sim::route::Route;

const KP: f64 = 3.118357247806046;
const KD: f64 = 1.3782508892109167;
const KI: f64 = 0.6406067986034124;
const WINDOW: usize = 6;

/// The controller's state.
#[derive(Clone, Debug, Default)]
pub struct LateralPid {
    errors: Vec<f64>,
}

/// Look-ahead distance along the route, metres: PDM-Lite's
/// `clip(0.9755 v[km/h] + 1.915, 24, 105)` route points at 10 points per metre.
pub fn lookahead(speed: f64) -> f64 {
    (0.9755321901954155 * speed * 3.6 + 1.9152884533402488).clamp(24.0, 105.0) * 0.1
}

impl LateralPid {
    /// Steering (-1..1, positive right) for the ego at `rear` (rear axle), route arc length
    /// `s`, speed `v`.
    pub fn step(&mut self, route: &Route, rear: Pose, s: f64, v: f64) -> f64 {
        let target = route.path.point_at(s + lookahead(v));
        let angle = wrap_angle((target - rear.pos).angle() - rear.yaw);
        // Positive error = the target lies to the right = steer right.
        let e = -angle.to_degrees() / 90.0;
        self.errors.push(e);
        if self.errors.len() > WINDOW {
            self.errors.remove(0);
        }
        let integral = self.errors.iter().sum::<f64>() / self.errors.len() as f64;
        let derivative = if self.errors.len() >= 2 {
            e - self.errors[self.errors.len() - 2]
        } else {
            0.0
        };
        let u = (KP * e + KI * integral + KD * derivative).clamp(-1.0, 1.0);
        (u * 1000.0).round() / 1000.0
    }
}
