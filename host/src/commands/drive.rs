//! `drivelm drive`: the stack in the simulator's loop over seeded routes, beside the expert.

use crate::drive::route::{drive_routes, totals, DriveOptions, DriveTotals};
use crate::sim::evaluation::evaluate;
use anyhow::{Context, Result};
use drivelm_core::quant::Kernel;
use std::path::PathBuf;

/// Drives seeded routes (those of `sim-eval`) with the stack: the expert's behaviour every
/// 0.5 s, the motion module (the core runtime in process) every 50 ms, a controller that
/// follows its plan; reports the referee's infractions and the CARLA leaderboard 2.0
/// driving score beside the expert's on the same routes.
#[derive(Debug, clap::Args)]
pub struct DriveArgs {
    /// Number of routes.
    #[arg(long, default_value_t = 200)]
    pub routes: u64,
    /// Seed of the route set.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Add pedestrians that cross in front of the ego (as in the `ped` split).
    #[arg(long)]
    pub pedestrians: bool,
    /// The motion container.
    #[arg(long, default_value = "models/motion-q4_0.dlmc")]
    pub container: PathBuf,
    /// Drive the model's own plans, not the guard's.
    #[arg(long)]
    pub no_guard: bool,
    /// Write the totals and every route as JSON to this file.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

fn line(name: &str, t: &DriveTotals) -> String {
    format!(
        "{name:<14} {:>6.2} % {:>6.2} % {:>4}/{:<4} {:>4} {:>4} {:>4} {:>4}/{:<4} {:>4}/{:<4} {:>4} {:>6.2} %",
        100.0 * t.driving_score,
        100.0 * t.completion,
        t.completed,
        t.routes,
        t.vehicle_collisions,
        t.pedestrian_collisions,
        t.static_collisions,
        t.red_lights,
        t.lights_passed,
        t.stop_signs,
        t.stop_signs_passed,
        t.timeouts,
        100.0 * t.guard_rate
    )
}

/// Runs `drivelm drive`.
pub fn run(a: &DriveArgs) -> Result<()> {
    let bytes = std::fs::read(&a.container)
        .with_context(|| format!("{}: cannot read", a.container.display()))?;
    let mut pack = Vec::new();
    let planner = crate::motion::runtime::planner(&bytes, Kernel::best(), &mut pack)
        .with_context(|| format!("{}: motion container", a.container.display()))?;
    let bar = indicatif::ProgressBar::new(2 * a.routes);
    bar.set_style(indicatif::ProgressStyle::with_template(
        "{bar:40} {pos}/{len} routes {elapsed_precise} (eta {eta})",
    )?);
    let options = DriveOptions {
        guard: !a.no_guard,
        pedestrians: a.pedestrians,
    };
    let started = std::time::Instant::now();
    let stack = drive_routes(&planner, a.seed, a.routes, options, || bar.inc(1));
    let wall = started.elapsed().as_secs_f64();
    let (_, expert) = evaluate(a.seed, a.routes, a.pedestrians, || bar.inc(1));
    bar.finish_and_clear();
    let stack_totals = totals(
        stack
            .iter()
            .map(|r| (&r.outcome, r.score, r.guard_interventions, r.plans)),
    );
    let expert_totals = totals(expert.iter().map(|r| (&r.outcome, r.score, 0, 0)));
    println!(
        "closed loop over {} routes (seed {}{}), behaviour: expert, module: inline, guard {}",
        a.routes,
        a.seed,
        if a.pedestrians {
            ", crossing pedestrians"
        } else {
            ""
        },
        if a.no_guard { "off" } else { "on" }
    );
    println!(
        "{:<14} {:>8} {:>8} {:>9} {:>4} {:>4} {:>4} {:>9} {:>9} {:>4} {:>8}",
        "driver", "DS", "RC", "complete", "veh", "ped", "stat", "red", "stop", "t/o", "guard"
    );
    println!("{}", line("stack", &stack_totals));
    println!("{}", line("expert", &expert_totals));
    println!(
        "{:.0} simulated s in {wall:.1} s of wall time: {:.1}x real time",
        stack_totals.simulated_seconds,
        stack_totals.simulated_seconds / wall.max(1e-9)
    );
    if let Some(path) = &a.out {
        let json = serde_json::json!({
            "stack": {"totals": stack_totals, "routes": stack},
            "expert": {"totals": expert_totals, "routes": expert},
        });
        crate::atomic::write_json_atomic(path, &json)?;
    }
    Ok(())
}
