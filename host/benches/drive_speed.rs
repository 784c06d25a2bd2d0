//! Closed-loop speed: seeded routes (those of `sim-eval`) driven by the stack with the motion
//! module in process (the expert's behaviour at 2 Hz, a plan every 50 ms, the guard and the
//! behaviour lock on), on every core, beside the expert alone on the same routes in the same
//! run. Prints simulated seconds per wall second for both, and their ratio.
//!
//! `cargo bench -p drivelm --bench drive_speed` (env `ROUTES`, default 8; `THREADS` to size
//! the rayon pool, default all cores).

use drivelm::drive::module::Module;
use drivelm::drive::route::{drive_routes, shipped_planner, DriveOptions, Source};
use drivelm::sim::evaluation::evaluate;
use drivelm_core::quant::Kernel;
use std::path::PathBuf;
use std::time::Instant;

fn main() {
    let routes: u64 = std::env::var("ROUTES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(8);
    if let Some(n) = std::env::var("THREADS").ok().and_then(|s| s.parse().ok()) {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .expect("rayon pool");
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let (mut bytes, mut pack) = (Vec::new(), Vec::new());
    let planner = shipped_planner(&root, &mut bytes, &mut pack).expect("planner");
    let options = DriveOptions::locked(None);
    let started = Instant::now();
    let stack = drive_routes(
        Module::Inline(&planner),
        Source::Expert,
        0,
        routes,
        options,
        || {},
    )
    .expect("drive");
    let stack_wall = started.elapsed().as_secs_f64();
    let stack_sim: f64 = stack.iter().map(|r| r.outcome.seconds).sum();
    let started = Instant::now();
    let (_, expert) = evaluate(0, routes, false, || {});
    let expert_wall = started.elapsed().as_secs_f64();
    let expert_sim: f64 = expert.iter().map(|r| r.outcome.seconds).sum();
    println!(
        "{routes} routes of seed 0, {} threads, {}",
        rayon::current_num_threads(),
        Kernel::best().name()
    );
    println!(
        "{:<34} {:>12} {:>10} {:>14}",
        "driver", "simulated s", "wall s", "x real time"
    );
    for (name, sim, wall) in [
        ("stack (inline module, expert B)", stack_sim, stack_wall),
        ("expert alone (sim-eval)", expert_sim, expert_wall),
    ] {
        println!("{name:<34} {sim:>12.0} {wall:>10.2} {:>13.1}x", sim / wall);
    }
    println!(
        "the stack's loop costs {:.1}x the expert's per simulated second",
        (stack_wall / stack_sim) / (expert_wall / expert_sim)
    );
}
