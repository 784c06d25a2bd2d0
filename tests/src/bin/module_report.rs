//! The onboard module's size and cost report: builds the `serve` firmware, runs it under
//! QEMU with UART0 on a Unix socket (or the host-simulated target with `--sim`), streams
//! seeded planning requests through the link client, and prints the module's status
//! (flash, static RAM, stack high-water, plans, errors, the costliest plan against the
//! budget) and the client's counts.
//!
//! `cargo run -p drivelm-tests --bin module-report [-- --requests N --seed S --sim]`

use clap::Parser;
use drivelm::onboard::ModuleClient;
use drivelm_core::link::ModuleStatus;
use drivelm_core::workload::generator;
use drivelm_core::workload::motion::generate_request;
use drivelm_tests::{
    build_firmware, build_host_firmware, connect_when_ready, spawn_qemu_serial, Reaped,
};
use std::process::{Command, Stdio};
use std::time::Duration;

#[derive(Parser)]
#[command(name = "module-report")]
struct Args {
    /// Requests to stream.
    #[arg(long, default_value_t = 200)]
    requests: u32,
    /// Seed of the requests.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The host-simulated target instead of the QEMU firmware.
    #[arg(long)]
    sim: bool,
    /// Seconds a request may take.
    #[arg(long, default_value_t = 30)]
    timeout: u64,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let timeout = Duration::from_secs(args.timeout);
    let socket = std::env::temp_dir().join(format!("drivelm-report-{}.sock", std::process::id()));
    let (mut client, child, unit) = if args.sim {
        let mut child = Reaped(
            Command::new(build_host_firmware("serve"))
                .stdin(Stdio::piped())
                .stdout(Stdio::piped())
                .spawn()?,
        );
        let (i, o) = (
            child.0.stdin.take().unwrap(),
            child.0.stdout.take().unwrap(),
        );
        (ModuleClient::new(o, i, timeout), child, "ns")
    } else {
        let image = build_firmware("serve");
        let _ = std::fs::remove_file(&socket);
        let child = Reaped(spawn_qemu_serial(&image, &socket));
        let s = connect_when_ready(&socket, Duration::from_secs(30));
        let client = ModuleClient::new(s.try_clone()?, s, timeout);
        (client, child, "instructions")
    };
    let info = client
        .handshake()
        .map_err(|e| anyhow::anyhow!("no handshake: {e}"))?;
    let mut rng = generator(args.seed);
    for seq in 1..=args.requests {
        // Fallbacks are counted by the client and reported below.
        let _ = client.plan(generate_request(&mut rng).to_link(seq));
    }
    let status = client
        .status()
        .map_err(|e| anyhow::anyhow!("no status: {e}"))?;
    let counts = client.counts();
    drop(client);
    drop(child);
    let _ = std::fs::remove_file(&socket);
    print_report(args.sim, info.model_id, unit, &status);
    println!("client: {}", serde_json::to_string(&counts)?);
    Ok(())
}

fn print_report(sim: bool, model_id: u32, unit: &str, s: &ModuleStatus) {
    let target = if sim {
        "host-simulated target"
    } else {
        "Cortex-M4 (QEMU mps2-an386)"
    };
    println!("module: {target}, model {model_id:#010x}");
    if s.flash == 0 {
        println!("memory: not measured on this target (a host process)");
    } else {
        println!(
            "memory: flash {} B, static RAM {} B, stack high-water {} B, RAM total {} B",
            s.flash,
            s.ram_static,
            s.stack_peak,
            s.ram_static + s.stack_peak
        );
    }
    println!(
        "requests {}: planned {}, errors {}, over budget {}, bad frames {}; costliest plan {} {unit} of a budget of {}",
        s.requests, s.planned, s.errors, s.over_budget, s.bad_frames, s.max_cost, s.budget
    );
}
