//! The onboard motion module on a Cortex-M4 (QEMU): the shipped Q4_0 container plans 200
//! seeded requests with the same tokens and waypoints as the core runtime on this host (both
//! print the digest line of `firmware-sim/snapshots/motion.txt`), within the onboard budget
//! (10 million instructions per trajectory including the guard, 64 KiB of RAM, 256 KiB of
//! flash), with a per-stage breakdown that adds up.

use drivelm_core::motion::{arena, Arena, MotionConfig};
use drivelm_core::workload::motion::{run_motion_workload, MOTION_REQUESTS, MOTION_SEED};
use drivelm_core::workload::NoClock;
use drivelm_firmware::report::write_motion;
use drivelm_firmware::snapshot::{self, digest_lines};
use drivelm_tests::{build_firmware, report_fields, run_qemu, workspace_root};
use std::time::Duration;

#[test]
fn device_plans_equal_host_plans_within_budget() {
    let model =
        std::fs::read(workspace_root().join("models/motion-q4_0.dlmc")).expect("shipped model");
    let cfg = MotionConfig::DEFAULT;
    let mut f = vec![0.0f32; arena::f32_len(&cfg, 256)];
    let mut b = vec![0u8; arena::byte_len(&cfg)];
    let host = run_motion_workload(
        &model,
        MOTION_SEED,
        MOTION_REQUESTS,
        &mut Arena::new(&mut f, &mut b),
        &mut NoClock,
    )
    .expect("host run");

    let image = build_firmware("motion");
    let run = run_qemu(&image, Duration::from_secs(600));
    assert!(
        run.success,
        "motion firmware failed under QEMU:\n{}\n{}",
        run.stdout, run.stderr
    );
    let mut host_line = String::new();
    write_motion(&mut host_line, &host).unwrap();
    snapshot::check("motion", "x86-64 (in process)", &host_line).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        digest_lines(&run.stdout),
        host_line,
        "Cortex-M4 and x86-64 plans differ:\n{}",
        run.stdout
    );
    snapshot::check("motion", "Cortex-M4 (QEMU)", &run.stdout).unwrap_or_else(|e| panic!("{e}"));

    let budget = report_fields(&run.stdout, "motion.budget");
    let n = |k: &str| budget[k].parse::<u64>().unwrap();
    assert_eq!(budget["unit"], "instructions");
    assert!(
        n("per_trajectory") <= 10_000_000,
        "over the 20 Hz budget:\n{}",
        run.stdout
    );
    assert!(
        n("ram_total") <= 64 * 1024,
        "over the RAM budget:\n{}",
        run.stdout
    );
    assert!(
        n("flash") <= 256 * 1024,
        "over the flash budget:\n{}",
        run.stdout
    );
    assert!(n("flash") >= n("model_bytes"), "the model is in flash");

    // The per-stage breakdown adds up to the whole (to the rounding of five divisions).
    let stages = report_fields(&run.stdout, "motion.stages");
    assert_eq!(stages["unit"], "instructions");
    let parts: u64 = ["prefill", "decode", "head", "guard", "other"]
        .iter()
        .map(|k| stages[*k].parse::<u64>().unwrap())
        .sum();
    assert!(
        parts.abs_diff(n("per_trajectory")) <= 5,
        "stages {parts} against {}:\n{}",
        n("per_trajectory"),
        run.stdout
    );
}
