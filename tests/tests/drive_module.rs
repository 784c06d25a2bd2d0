//! The closed loop through a served module: the same route driven with the motion module
//! in process, on the host-simulated target and on the Cortex-M4 firmware under QEMU gives
//! the same plans, bit for bit (the routes' plan digests), and the same referee outcome.
//! Short drives keep this within CI's time; `drivelm drive --module qemu` drives whole
//! routes the same way.

use drivelm::drive::module::Module;
use drivelm::drive::route::{drive_route, shipped_planner, DriveOptions, DrivenRoute, Source};
use drivelm::onboard::spawn::{qemu_command, Target};
use drivelm::sim::seeds::{scene_seed, SeedSpace};
use drivelm_tests::{build_firmware, build_host_firmware, workspace_root};
use std::time::Duration;

/// Simulated seconds per drive: the start from standstill, 40 plans a second.
const SECONDS_INLINE_AND_SIM: f64 = 12.0;
/// QEMU plans a few times slower than real time on a loaded machine: a shorter drive.
const SECONDS_QEMU: f64 = 4.0;
/// Per request (QEMU emulates a few hundred million instructions a second).
const TIMEOUT: Duration = Duration::from_secs(30);

fn drive(module: Module<'_>, seconds: f64) -> DrivenRoute {
    drive_route(
        module,
        Source::Expert,
        0,
        scene_seed(SeedSpace::Eval, 0, 0),
        DriveOptions::locked(Some(seconds)),
    )
    .expect("the module starts")
}

fn same(a: &DrivenRoute, b: &DrivenRoute, what: &str) {
    assert_eq!(a.plans_digest, b.plans_digest, "{what}: other plans");
    assert_eq!(a.link.planned, b.link.planned, "{what}");
    assert_eq!(b.link.fallbacks(), 0, "{what}: {:?}", b.link);
    assert_eq!(
        (a.outcome.completion.to_bits(), a.outcome.collisions),
        (b.outcome.completion.to_bits(), b.outcome.collisions),
        "{what}"
    );
}

#[test]
fn inline_simulated_target_and_qemu_drive_the_same_plans() {
    let root = workspace_root();
    let (mut bytes, mut pack) = (Vec::new(), Vec::new());
    let planner = shipped_planner(&root, &mut bytes, &mut pack).unwrap();

    let inline = drive(Module::Inline(&planner), SECONDS_INLINE_AND_SIM);
    assert!(inline.link.planned >= 200, "{:?}", inline.link);
    let sim = Target::Sim {
        program: build_host_firmware("serve"),
        budget_ns: Some(60_000_000_000),
    };
    same(
        &inline,
        &drive(Module::Served(&sim, TIMEOUT), SECONDS_INLINE_AND_SIM),
        "the simulated target",
    );

    let sockets = std::env::temp_dir().join(format!("drivelm-drive-{}", std::process::id()));
    std::fs::create_dir_all(&sockets).unwrap();
    let qemu = Target::Qemu {
        command: qemu_command(&root).unwrap(),
        image: build_firmware("serve"),
        dir: sockets.clone(),
    };
    let short = drive(Module::Inline(&planner), SECONDS_QEMU);
    same(
        &short,
        &drive(Module::Served(&qemu, TIMEOUT), SECONDS_QEMU),
        "the QEMU firmware",
    );
    let _ = std::fs::remove_dir_all(&sockets);
}
