//! The core is bit-identical on Cortex-M4 (QEMU) and on this host: the self-test firmware's
//! digest over 1,000 generated trajectories equals the digest computed here, and both equal
//! the recorded reference (so a change on either side fails this test).

use drivelm_core::workload::{run_workload, NoClock, Scratch, REFERENCE_CASES, REFERENCE_SEED};
use drivelm_tests::{build_firmware, report_fields, run_qemu};
use std::time::Duration;

/// The digest of the reference workload. A deliberate change to any core output changes it:
/// update it together with that change, after checking the QEMU run agrees.
const REFERENCE_DIGEST: u32 = 0x41d5_aab1;

#[test]
fn device_and_host_digests_match() {
    let host = run_workload(
        REFERENCE_SEED,
        REFERENCE_CASES,
        &mut NoClock,
        &mut Scratch::new(),
    );
    assert_eq!(host.parse_failures, 0);

    let image = build_firmware("selftest");
    let run = run_qemu(&image, Duration::from_secs(120));
    assert!(
        run.success,
        "selftest failed under QEMU:\n{}\n{}",
        run.stdout, run.stderr
    );

    let f = report_fields(&run.stdout, "foundation:");
    assert_eq!(f["cases"], REFERENCE_CASES.to_string());
    let device = u32::from_str_radix(f["digest"].trim_start_matches("0x"), 16).unwrap();
    assert_eq!(
        device, host.digest,
        "Cortex-M4 and x86-64 disagree:\n{}",
        run.stdout
    );
    assert_eq!(f["collisions"], host.collisions.to_string());
    assert_eq!(f["clamped"], host.clamped.to_string());
    assert_eq!(
        host.digest, REFERENCE_DIGEST,
        "the core's outputs changed (digest {:#010x}); if intended, update REFERENCE_DIGEST",
        host.digest
    );

    // SysTick counts instructions at 40 per tick under -icount shift=0.
    let c = report_fields(&run.stdout, "calibration:");
    assert_eq!(c["ticks"], c["expected_ticks"], "{}", run.stdout);
    let cost = report_fields(&run.stdout, "foundation.per_trajectory");
    assert_eq!(cost["unit"], "instructions");
    let total: u64 = cost["total"].parse().unwrap();
    assert!(total > 1_000, "{}", run.stdout);
}
