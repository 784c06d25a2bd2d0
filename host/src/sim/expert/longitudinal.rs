//! The speed controller: pedals that reach the target speed within one step when the
//! vehicle can, coasting in a small dead band so that the brake does not flicker.

use crate::sim::ego::{COAST_DECEL, EGO_MAX_ACCEL, EGO_MAX_BRAKE};
use crate::sim::world::DT;

/// Deceleration below which the controller coasts instead of braking, m/s^2.
pub const BRAKE_DEADBAND: f64 = 0.4;

/// `(throttle, brake)` for speed `v` and `target`; `hazard` brakes fully.
pub fn pedals(v: f64, target: f64, hazard: bool) -> (f64, f64) {
    // Standing with only a creeping target: hold the brake (no brake flicker at a stop).
    if hazard || target < 1e-5 || (v < 0.05 && target < 0.5) {
        return (0.0, 1.0);
    }
    pedals_for_accel((target - v) / DT, v)
}

/// `(throttle, brake)` that realise acceleration `a` at speed `v` (the inverse of the ego's
/// pedal model), coasting in the dead band.
pub fn pedals_for_accel(a: f64, v: f64) -> (f64, f64) {
    if a >= 0.0 {
        let power = EGO_MAX_ACCEL * (1.0 - v / 30.0).max(0.05);
        (((a + COAST_DECEL) / power).clamp(0.0, 1.0), 0.0)
    } else if a > -BRAKE_DEADBAND {
        (0.0, 0.0)
    } else {
        (0.0, ((-a - COAST_DECEL) / EGO_MAX_BRAKE).clamp(0.0, 1.0))
    }
}
