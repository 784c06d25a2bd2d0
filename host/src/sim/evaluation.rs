//! Driving quality of the expert over seeded routes (`drivelm sim-eval`).

use super::driving_score::{score, RouteScore};
use super::episode::{build_world, run, SceneKind};
use super::referee::RouteOutcome;
use super::seeds::{scene_seed, SeedSpace};
use rayon::prelude::*;

/// One route's result.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RouteReport {
    /// Route index.
    pub index: u64,
    /// Scene seed.
    pub scene_seed: u64,
    /// What the referee saw.
    #[serde(flatten)]
    pub outcome: RouteOutcome,
    /// The route's leaderboard score.
    pub score: RouteScore,
}

/// Totals over all routes.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct DrivingSummary {
    /// Routes driven.
    pub routes: usize,
    /// Collisions (distinct actors touched), summed.
    pub collisions: u32,
    /// Of those, with vehicles.
    pub vehicle_collisions: u32,
    /// Of those, with pedestrians.
    pub pedestrian_collisions: u32,
    /// Of those, with static objects.
    pub static_collisions: u32,
    /// Routes that timed out.
    pub timeouts: usize,
    /// Mean driving score (CARLA leaderboard 2.0), 0..1.
    pub driving_score: f64,
    /// Mean infraction penalty, 0..1.
    pub infraction_penalty: f64,
    /// Red-light violations.
    pub red_light_violations: u32,
    /// Stop-sign violations.
    pub stop_sign_violations: u32,
    /// Lights passed.
    pub lights_passed: u32,
    /// Stop signs passed.
    pub stop_signs_passed: u32,
    /// Mean route completion, 0..1.
    pub mean_completion: f64,
    /// Worst route completion.
    pub min_completion: f64,
    /// Routes completed in full.
    pub routes_completed: usize,
    /// Kilometres driven.
    pub km_driven: f64,
    /// Simulated hours.
    pub hours: f64,
    /// Largest distance from the route, metres.
    pub max_route_deviation: f64,
}

/// Drives `routes` seeded routes (with crossing pedestrians when `pedestrians`), in
/// parallel; the result does not depend on the number of threads.
pub fn evaluate(
    seed: u64,
    routes: u64,
    pedestrians: bool,
    progress: impl Fn() + Sync,
) -> (DrivingSummary, Vec<RouteReport>) {
    let reports: Vec<RouteReport> = (0..routes)
        .into_par_iter()
        .map(|i| {
            let s = scene_seed(SeedSpace::Eval, seed, i);
            let ep = run(build_world(
                s,
                SceneKind {
                    crossing_pedestrians: pedestrians,
                },
            ));
            progress();
            RouteReport {
                index: i,
                scene_seed: s,
                score: score(&ep.outcome),
                outcome: ep.outcome,
            }
        })
        .collect();
    let mut sum = DrivingSummary {
        routes: reports.len(),
        min_completion: 1.0,
        ..DrivingSummary::default()
    };
    for r in &reports {
        let o = &r.outcome;
        sum.collisions += o.collisions;
        sum.vehicle_collisions += o.vehicle_collisions;
        sum.pedestrian_collisions += o.pedestrian_collisions;
        sum.static_collisions += o.static_collisions;
        sum.timeouts += usize::from(o.timed_out);
        sum.driving_score += r.score.driving_score;
        sum.infraction_penalty += r.score.penalty;
        sum.red_light_violations += o.red_light_violations;
        sum.stop_sign_violations += o.stop_sign_violations;
        sum.lights_passed += o.lights_passed;
        sum.stop_signs_passed += o.stop_signs_passed;
        sum.mean_completion += o.completion;
        sum.min_completion = sum.min_completion.min(o.completion);
        sum.routes_completed += usize::from(o.completion >= 1.0);
        sum.km_driven += o.completion * o.route_length / 1000.0;
        sum.hours += o.seconds / 3600.0;
        sum.max_route_deviation = sum.max_route_deviation.max(o.max_route_deviation);
    }
    if !reports.is_empty() {
        sum.mean_completion /= reports.len() as f64;
        sum.driving_score /= reports.len() as f64;
        sum.infraction_penalty /= reports.len() as f64;
    } else {
        sum.min_completion = 0.0;
    }
    (sum, reports)
}
