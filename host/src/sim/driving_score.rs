//! The CARLA leaderboard 2.0 driving score of a route, as Bench2Drive uses it: route
//! completion times the product of one penalty factor per infraction. The factors are the
//! leaderboard's (`leaderboard/utils/statistics_manager.py`, recorded in
//! `../shared/notes/agent-and-onboard-facts.md`).

use super::referee::RouteOutcome;
use serde::Serialize;

/// Factor per collision with a pedestrian.
pub const PEDESTRIAN: f64 = 0.50;
/// Factor per collision with a vehicle.
pub const VEHICLE: f64 = 0.60;
/// Factor per collision with a static object.
pub const STATIC: f64 = 0.65;
/// Factor per red light run.
pub const RED_LIGHT: f64 = 0.70;
/// Factor per stop sign run.
pub const STOP_SIGN: f64 = 0.80;
/// Factor of a route that timed out (the leaderboard's scenario timeout).
pub const TIMEOUT: f64 = 0.70;

/// A route's score.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct RouteScore {
    /// Route completion, 0..1.
    pub completion: f64,
    /// The product of the infraction factors, 0..1.
    pub penalty: f64,
    /// Completion x penalty.
    pub driving_score: f64,
}

/// The score of what the referee saw on a route.
pub fn score(o: &RouteOutcome) -> RouteScore {
    let factor = |base: f64, n: u32| base.powi(n as i32);
    let penalty = factor(PEDESTRIAN, o.pedestrian_collisions)
        * factor(VEHICLE, o.vehicle_collisions)
        * factor(STATIC, o.static_collisions)
        * factor(RED_LIGHT, o.red_light_violations)
        * factor(STOP_SIGN, o.stop_sign_violations)
        * if o.timed_out { TIMEOUT } else { 1.0 };
    RouteScore {
        completion: o.completion,
        penalty,
        driving_score: o.completion * penalty,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factors_multiply_per_infraction() {
        let clean = RouteOutcome {
            completion: 1.0,
            ..RouteOutcome::default()
        };
        assert_eq!(score(&clean).driving_score, 1.0);
        let o = RouteOutcome {
            completion: 0.8,
            collisions: 3,
            vehicle_collisions: 2,
            pedestrian_collisions: 1,
            red_light_violations: 1,
            stop_sign_violations: 2,
            timed_out: true,
            ..RouteOutcome::default()
        };
        let s = score(&o);
        let want = 0.5 * 0.6 * 0.6 * 0.7 * 0.8 * 0.8 * 0.7;
        assert!((s.penalty - want).abs() < 1e-12, "{}", s.penalty);
        assert!((s.driving_score - 0.8 * want).abs() < 1e-12);
        let props = RouteOutcome {
            completion: 0.5,
            static_collisions: 1,
            ..RouteOutcome::default()
        };
        assert!((score(&props).driving_score - 0.5 * 0.65).abs() < 1e-12);
    }
}
