//! `drivelm sim-eval`: the expert's driving quality over seeded routes.

use crate::sim::evaluation::evaluate;
use anyhow::Result;

/// A set of seeded routes (those `sim-eval` and `drive` score).
#[derive(Debug, Clone, clap::Args)]
pub struct RouteSetArgs {
    /// Number of routes.
    #[arg(long, default_value_t = 200)]
    pub routes: u64,
    /// Seed of the route set (its scenes never overlap the generated splits).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Add pedestrians that cross in front of the ego (as in the `ped` split).
    #[arg(long)]
    pub pedestrians: bool,
}

/// Drives the expert over seeded routes of the built-in simulator and reports collisions,
/// red-light and stop-sign violations and route completion.
#[derive(Debug, clap::Args)]
pub struct SimEvalArgs {
    /// The routes.
    #[command(flatten)]
    pub set: RouteSetArgs,
    /// Print JSON (summary and every route) instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `drivelm sim-eval`.
pub fn run(args: &SimEvalArgs) -> Result<()> {
    let bar = indicatif::ProgressBar::new(args.set.routes);
    bar.set_style(indicatif::ProgressStyle::with_template(
        "{bar:40} {pos}/{len} routes {elapsed_precise} (eta {eta})",
    )?);
    let (sum, reports) = evaluate(args.set.seed, args.set.routes, args.set.pedestrians, || {
        bar.inc(1)
    });
    bar.finish_and_clear();
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({"summary": sum, "routes": reports}))?
        );
        return Ok(());
    }
    println!(
        "expert driving over {} seeded routes (seed {}{})",
        sum.routes,
        args.set.seed,
        if args.set.pedestrians {
            ", crossing pedestrians"
        } else {
            ""
        }
    );
    println!(
        "  driving score         {:.2} % (CARLA leaderboard 2.0: completion x infraction penalty; mean penalty {:.3})",
        100.0 * sum.driving_score,
        sum.infraction_penalty
    );
    println!(
        "  collisions            {} (vehicle {}, pedestrian {}, static {})",
        sum.collisions, sum.vehicle_collisions, sum.pedestrian_collisions, sum.static_collisions
    );
    println!(
        "  red-light violations  {} (of {} lights passed)",
        sum.red_light_violations, sum.lights_passed
    );
    println!(
        "  stop-sign violations  {} (of {} stop signs passed)",
        sum.stop_sign_violations, sum.stop_signs_passed
    );
    println!(
        "  route completion      {:.2} % mean, {:.2} % worst, {} of {} routes complete",
        100.0 * sum.mean_completion,
        100.0 * sum.min_completion,
        sum.routes_completed,
        sum.routes
    );
    println!(
        "  driven                {:.1} km in {:.2} simulated hours",
        sum.km_driven, sum.hours
    );
    println!("  max route deviation   {:.2} m", sum.max_route_deviation);
    println!("  timeouts              {}", sum.timeouts);
    for r in &reports {
        let o = &r.outcome;
        if o.collisions > 0
            || o.red_light_violations > 0
            || o.stop_sign_violations > 0
            || o.completion < 1.0
        {
            println!(
                "  route {:>4} seed {:#018x}: completion {:.1} %, collisions {} {:?}, red {}, stop {}{}",
                r.index, r.scene_seed, 100.0 * o.completion, o.collisions, o.collided_with, o.red_light_violations, o.stop_sign_violations,
                if o.timed_out { ", timed out" } else { "" }
            );
        }
    }
    Ok(())
}
