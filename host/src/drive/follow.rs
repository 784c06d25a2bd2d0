//! The controller that drives a plan: pure pursuit on the plan's path for the steering, and
//! for the speed the acceleration that best fits the plan's six waypoints (a least-squares
//! fit of s(t) = v t + a t^2 / 2 along the path, the current speed v given), turned into
//! pedals by the inverse of the ego's pedal model.

use crate::sim::actor::{Controls, MAX_WHEEL_ANGLE};
use crate::sim::ego::{Ego, EGO_WHEELBASE};
use crate::sim::expert::lateral::lookahead;
use crate::sim::expert::longitudinal::pedals_for_accel;
use drivelm_core::trajectory::STEP_SECONDS;
use drivelm_core::{Trajectory, HORIZON};

/// Waypoints the speed fit reads: all six (0.5 to 3 s). Measured over 8 routes with the
/// behaviour lock, fitting the first three instead left the ego crawling from standstill
/// (driving score 58 % against 79 %): the lock sets the last waypoint to the commanded
/// speed, while the model's first waypoints from standstill stay near the start.
const SPEED_FIT_WAYPOINTS: usize = HORIZON;

/// A plan that moves less than this along its path over the horizon is a stop, metres.
const STOP_PLAN_METRES: f64 = 0.5;

/// The plan's path from the rear axle (the origin) as points `[x right, y forward]`.
fn path(plan: &Trajectory<HORIZON>) -> [[f64; 2]; HORIZON + 1] {
    let mut out = [[0.0; 2]; HORIZON + 1];
    for (o, p) in out.iter_mut().skip(1).zip(plan.points()) {
        *o = [f64::from(p.x), f64::from(p.y)];
    }
    out
}

/// The point `d` metres along a polyline (its end beyond it), and the arc length of each
/// vertex.
fn along(pts: &[[f64; 2]], d: f64) -> [f64; 2] {
    let mut left = d;
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        if left <= len && len > 1e-9 {
            let t = left / len;
            return [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
        }
        left -= len;
    }
    pts.last().copied().unwrap_or([0.0, 0.0])
}

/// Arc lengths of the plan's waypoints along its path.
fn arcs(pts: &[[f64; 2]; HORIZON + 1]) -> [f64; HORIZON] {
    let mut out = [0.0; HORIZON];
    let mut s = 0.0;
    for (o, w) in out.iter_mut().zip(pts.windows(2)) {
        s += ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
        *o = s;
    }
    out
}

/// How the speed follows the plan's waypoints.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tracking {
    /// The acceleration that best fits all six (the model's plans: their trend), except
    /// that a plan that comes to a stop is followed as [`Tracking::Bound`].
    Fit,
    /// Never so fast that the ego would pass any waypoint before its time (the guard's
    /// fallback: each waypoint is where the ego must have stopped short of a forecast, and
    /// a fit through a plan that stops first and moves on later kept the speed that ran
    /// into the walker it was braking for).
    Bound,
}

/// A plan whose last step moves less than this has come to a stop, metres: its waypoints
/// are where to stand, and a fit through them brakes too late (at stop signs the ego
/// crawled over the line at 2 m/s instead of standing).
const STOPPED_STEP_METRES: f64 = 0.05;

/// The greatest constant acceleration from speed `v` that is at most `s` metres along at
/// `t` seconds (standing still once the speed reaches 0).
fn bound_at(v: f64, s: f64, t: f64) -> f64 {
    let moving = 2.0 * (s - v * t) / (t * t);
    if moving >= -v / t {
        moving
    } else {
        // The ego must stop before t, within s.
        -v * v / (2.0 * s.max(1e-3))
    }
}

/// The controls that drive `plan` from the ego's state.
pub fn follow(plan: &Trajectory<HORIZON>, ego: &Ego, tracking: Tracking) -> Controls {
    let v = ego.speed;
    let pts = path(plan);
    let s = arcs(&pts);
    // Least squares for a in s_k - v t_k = a t_k^2 / 2.
    let (mut num, mut den) = (0.0, 0.0);
    let mut bound = f64::INFINITY;
    for (k, sk) in s.iter().enumerate().take(SPEED_FIT_WAYPOINTS) {
        let t = (k + 1) as f64 * f64::from(STEP_SECONDS);
        let h = 0.5 * t * t;
        num += (sk - v * t) * h;
        den += h * h;
        bound = bound.min(bound_at(v, *sk, t));
    }
    let fit = if den > 0.0 { num / den } else { 0.0 };
    let stopped = s[HORIZON - 1] - s[HORIZON - 2] < STOPPED_STEP_METRES;
    let tracking = if stopped { Tracking::Bound } else { tracking };
    let a = match tracking {
        Tracking::Fit => fit,
        Tracking::Bound => fit.min(bound),
    };
    // A plan that stays within half a metre over 3 s is a stop: hold the brake.
    let stop = s[HORIZON - 1] < STOP_PLAN_METRES;
    let (throttle, brake) = if stop {
        (0.0, 1.0)
    } else {
        pedals_for_accel(a, v)
    };
    let steer = if stop {
        0.0
    } else {
        let [x, y] = along(&pts, lookahead(v).min(s[HORIZON - 1]));
        let ld = (x * x + y * y).sqrt().max(1e-3);
        // Pure pursuit about the rear axle: curvature 2 sin(alpha) / ld, x to the right.
        let alpha = x.atan2(y);
        let wheel = (2.0 * EGO_WHEELBASE * alpha.sin() / ld).atan();
        (wheel / MAX_WHEEL_ANGLE).clamp(-1.0, 1.0)
    };
    Controls {
        steer,
        throttle,
        brake,
        accel: Ego::pedal_accel(throttle, brake, v),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivelm_core::geom::Vec2;

    fn plan(f: impl Fn(f32) -> (f32, f32)) -> Trajectory<HORIZON> {
        let mut pts = [Vec2::ZERO; HORIZON];
        for (k, p) in pts.iter_mut().enumerate() {
            let (x, y) = f((k + 1) as f32 * STEP_SECONDS);
            *p = Vec2::new(x, y);
        }
        Trajectory::new(pts).unwrap()
    }

    fn ego(speed: f64) -> Ego {
        let mut e = Ego::new(crate::sim::geometry::Pose::default());
        e.speed = speed;
        e
    }

    #[test]
    fn a_plan_at_the_current_speed_neither_accelerates_nor_steers() {
        let c = follow(&plan(|t| (0.0, 8.0 * t)), &ego(8.0), Tracking::Fit);
        assert!(c.accel.abs() < 0.5, "{c:?}");
        assert_eq!(c.steer, 0.0);
    }

    #[test]
    fn a_faster_plan_accelerates_and_a_stop_brakes() {
        let go = follow(&plan(|t| (0.0, t * t)), &ego(0.0), Tracking::Fit);
        assert!(go.throttle > 0.5 && go.brake == 0.0, "{go:?}");
        let stop = follow(&plan(|_| (0.0, 0.1)), &ego(3.0), Tracking::Fit);
        assert_eq!((stop.throttle, stop.brake), (0.0, 1.0));
    }

    #[test]
    fn a_bounded_plan_that_stops_first_brakes_where_a_fit_would_not() {
        // Held near 0.3 m for a second, then on to 5.7 m: the fallback's shape.
        let plan = plan(|t| (0.0, if t < 1.2 { 0.3 } else { 0.3 + 3.0 * (t - 1.0) }));
        let fit = follow(&plan, &ego(2.2), Tracking::Fit);
        let bound = follow(&plan, &ego(2.2), Tracking::Bound);
        assert!(bound.accel < -3.0, "{bound:?}");
        assert!(bound.accel < fit.accel - 2.0, "{fit:?} {bound:?}");
    }

    #[test]
    fn a_plan_that_stops_is_a_place_to_stand() {
        // Standing 0.9 m ahead from 3.4 m/s: about 6.4 m/s^2, where a fit asks for 2.
        let stop = plan(|_| (0.0, 0.89));
        let c = follow(&stop, &ego(3.4), Tracking::Fit);
        assert!(c.accel < -5.0, "{c:?}");
        // Stopped before t = 1 s: the deceleration that stops within s.
        assert!((bound_at(3.4, 0.89, 1.0) + 3.4 * 3.4 / (2.0 * 0.89)).abs() < 1e-9);
        // Still moving at t: the exact constant acceleration that reaches s then.
        assert!((bound_at(2.0, 2.0, 2.0) + 1.0).abs() < 1e-9);
    }

    #[test]
    fn a_plan_bending_right_steers_right() {
        let c = follow(&plan(|t| (0.3 * t * t, 6.0 * t)), &ego(6.0), Tracking::Fit);
        assert!(c.steer > 0.05, "{c:?}");
        let c = follow(&plan(|t| (-0.3 * t * t, 6.0 * t)), &ego(6.0), Tracking::Fit);
        assert!(c.steer < -0.05, "{c:?}");
    }
}
