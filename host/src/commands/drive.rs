//! `drivelm drive`: the stack in the simulator's loop over seeded routes, beside the expert.

use super::backend::BackendArgs;
use super::sim_eval::RouteSetArgs;
use crate::agent::prompt::ContextMode;
use crate::drive::module::Module;
use crate::drive::route::{drive_routes, totals, DriveOptions, DriveTotals, Source, Steering};
use crate::onboard::spawn::{qemu_command, Target};
use crate::sim::evaluation::evaluate;
use anyhow::{bail, Context, Result};
use drivelm_core::quant::Kernel;
use std::path::Path;
use std::path::PathBuf;
use std::time::Duration;

/// Drives seeded routes (those of `sim-eval`) with the stack: the expert's behaviour every
/// 0.5 s, the motion module (the core runtime in process) every 50 ms, a controller that
/// follows its plan; reports the referee's infractions and the CARLA leaderboard 2.0
/// driving score beside the expert's on the same routes.
#[derive(Debug, clap::Args)]
pub struct DriveArgs {
    /// The routes.
    #[command(flatten)]
    pub set: RouteSetArgs,
    /// The motion container.
    #[arg(long, default_value = "models/motion-q4_0.dlmc")]
    pub container: PathBuf,
    /// The behaviour source, every 0.5 s: the bins of the expert's own plan, or an agent
    /// backend (`--backend`) answering the live frame's question graph.
    #[arg(long, value_enum, default_value = "expert")]
    pub behaviour: BehaviourKind,
    /// The agent's backend (with `--behaviour agent`).
    #[command(flatten)]
    pub backend: BackendArgs,
    /// The agent's context mode.
    #[arg(long, value_enum, default_value = "graph")]
    pub context: ContextMode,
    /// Drive the model's own plans, not the guard's.
    #[arg(long)]
    pub no_guard: bool,
    /// Where the steering comes from: lane keeping along the route, or the plan's path.
    #[arg(long, value_enum, default_value = "route")]
    pub steering: Steering,
    /// Decode with the behaviour lock (the plan's last waypoint lands in the commanded
    /// speed and steering bins).
    #[arg(long)]
    pub lock: bool,
    /// The motion module: the core runtime in this process, the simulated target (the
    /// firmware crate's `serve` built for this host) or the Cortex-M firmware under QEMU,
    /// one per route, over the link protocol.
    #[arg(long, value_enum, default_value = "inline")]
    pub module: ModuleKind,
    /// The simulated target's program (`--module sim`).
    #[arg(long, default_value = "target/release/serve")]
    pub serve: PathBuf,
    /// The firmware image (`--module qemu`); QEMU's command line is the runner of
    /// `.cargo/config.toml` in the current folder.
    #[arg(long, default_value = "target/thumbv7em-none-eabihf/firmware/serve")]
    pub firmware: PathBuf,
    /// How long the host waits for a served module's answer before it brakes, ms (the
    /// simulated world waits too, so a slow QEMU does not change the plans).
    #[arg(long, default_value_t = 10_000)]
    pub timeout_ms: u64,
    /// End each route after this many simulated seconds (a quick look; the scores then
    /// count the unfinished part as not completed).
    #[arg(long)]
    pub max_seconds: Option<f64>,
    /// Write the totals and every route as JSON to this file.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

fn line(name: &str, t: &DriveTotals) -> String {
    format!(
        "{name:<14} {:>6.2} % {:>6.2} % {:>4}/{:<4} {:>4} {:>4} {:>4} {:>4}/{:<4} {:>4}/{:<4} {:>4} {:>6.2} % {:>9}",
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
        100.0 * t.guard_rate,
        t.fallbacks
    )
}

/// The simulated target's watchdog in closed loop: a minute, out of the way.
const SIM_BUDGET_NS: u64 = 60_000_000_000;

/// Where the behaviour comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BehaviourKind {
    /// The expert's own plan.
    Expert,
    /// An agent backend.
    Agent,
}

/// Where the motion module runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModuleKind {
    /// The core runtime in this process.
    Inline,
    /// The simulated target over a pipe.
    Sim,
    /// The Cortex-M4 firmware under QEMU over UART0.
    Qemu,
}

/// Runs `drivelm drive`.
pub fn run(a: &DriveArgs) -> Result<()> {
    let bytes = std::fs::read(&a.container)
        .with_context(|| format!("{}: cannot read", a.container.display()))?;
    let mut pack = Vec::new();
    let planner = crate::motion::runtime::planner(&bytes, Kernel::best(), &mut pack)
        .with_context(|| format!("{}: motion container", a.container.display()))?
        .with_behavior_lock(a.lock);
    let bar = indicatif::ProgressBar::new(2 * a.set.routes);
    bar.set_style(indicatif::ProgressStyle::with_template(
        "{bar:40} {pos}/{len} routes {elapsed_precise} (eta {eta})",
    )?);
    let options = DriveOptions {
        guard: !a.no_guard,
        pedestrians: a.set.pedestrians,
        steering: a.steering,
        max_seconds: a.max_seconds,
        lock: a.lock,
    };
    if a.no_guard && a.module != ModuleKind::Inline {
        bail!("--no-guard needs --module inline (a served module answers with the guard's plan)");
    }
    let sockets = tempfile::tempdir().context("a folder for the module sockets")?;
    let target = match a.module {
        ModuleKind::Inline => None,
        ModuleKind::Sim => Some(Target::Sim {
            program: a.serve.clone(),
            // The simulated world waits for its module, so a wall-clock watchdog would only
            // make a loaded machine's plans differ from QEMU's (which counts instructions).
            budget_ns: Some(SIM_BUDGET_NS),
        }),
        ModuleKind::Qemu => {
            if !a.firmware.is_file() {
                bail!(
                    "{}: no firmware image (build it with `cargo build --profile firmware \
                     --target thumbv7em-none-eabihf -p drivelm-firmware --bin serve`)",
                    a.firmware.display()
                );
            }
            Some(Target::Qemu {
                command: qemu_command(Path::new("."))?,
                image: a.firmware.clone(),
                dir: sockets.path().to_path_buf(),
            })
        }
    };
    let module = match &target {
        None => Module::Inline(&planner),
        Some(t) => Module::Served(t, Duration::from_millis(a.timeout_ms)),
    };
    let backend = match a.behaviour {
        BehaviourKind::Expert => None,
        // The live frames are asked without the ego-state pair (`drive::agent`).
        BehaviourKind::Agent => Some(
            a.backend
                .build_for_run(super::backend::EgoPrompts::Never("drive"))?,
        ),
    };
    let images = tempfile::tempdir().context("a folder for the agent's images")?;
    let source = match &backend {
        None => Source::Expert,
        Some(b) => Source::Agent {
            backend: b.as_ref(),
            context: a.context,
            images: images.path(),
        },
    };
    let started = std::time::Instant::now();
    let stack = drive_routes(module, source, a.set.seed, a.set.routes, options, || {
        bar.inc(1)
    })?;
    let wall = started.elapsed().as_secs_f64();
    let (_, expert) = evaluate(a.set.seed, a.set.routes, a.set.pedestrians, || bar.inc(1));
    // A capped run compares with the expert's whole routes: say so rather than hide it.
    let capped = a
        .max_seconds
        .map_or(String::new(), |s| format!(", routes cut at {s} s"));
    bar.finish_and_clear();
    let stack_totals = totals(
        stack
            .iter()
            .map(|r| (&r.outcome, r.score, Some((r.guard_interventions, r.link)))),
    );
    let expert_totals = totals(expert.iter().map(|r| (&r.outcome, r.score, None)));
    println!(
        "closed loop over {} routes (seed {}{}{capped}), behaviour: {} at 2 Hz, module: {:?} at 20 Hz, guard {}, lock {}, steering: {:?}",
        a.set.routes,
        a.set.seed,
        if a.set.pedestrians {
            ", crossing pedestrians"
        } else {
            ""
        },
        backend.as_ref().map_or("expert".to_string(), |b| format!("agent {} ({} context)", b.name(), a.context.name())),
        a.module,
        if a.no_guard { "off" } else { "on" },
        if a.lock { "on" } else { "off" },
        a.steering
    );
    println!(
        "{:<14} {:>8} {:>8} {:>9} {:>4} {:>4} {:>4} {:>9} {:>9} {:>4} {:>8} {:>9}",
        "driver",
        "DS",
        "RC",
        "complete",
        "veh",
        "ped",
        "stat",
        "red",
        "stop",
        "t/o",
        "guard",
        "fallbacks"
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
