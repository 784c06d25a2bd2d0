//! The core is bit-identical on Cortex-M4 (QEMU) and on this host. The self-test firmware
//! runs the foundation workload (1,000 generated trajectories through every primitive) and
//! the kernel workload (quantization and Q8_0 / Q4_0 matrix-vector products); its digests
//! must equal the digests computed here, and both must equal the recorded references (so a
//! change on either side fails).

use drivelm_core::workload::kernels::{run_kernel_workload, KernelScratch, KERNEL_SEED};
use drivelm_core::workload::{run_workload, NoClock, Scratch, REFERENCE_CASES, REFERENCE_SEED};
use drivelm_tests::{build_firmware, report_fields, run_qemu, QemuRun};
use std::sync::OnceLock;
use std::time::Duration;

/// Digest of the foundation workload. A deliberate change to any core output changes it:
/// update it together with that change, after checking that the QEMU run agrees.
const FOUNDATION_DIGEST: u32 = 0x7f24_9b96;
/// Digest of the kernel workload (same rule).
const KERNEL_DIGEST: u32 = 0xc7d3_7291;

fn device_run() -> &'static QemuRun {
    static RUN: OnceLock<QemuRun> = OnceLock::new();
    RUN.get_or_init(|| {
        let image = build_firmware("selftest");
        let run = run_qemu(&image, Duration::from_secs(180));
        assert!(
            run.success,
            "selftest failed under QEMU:\n{}\n{}",
            run.stdout, run.stderr
        );
        run
    })
}

fn hex(v: &str) -> u32 {
    u32::from_str_radix(v.trim_start_matches("0x"), 16).unwrap()
}

#[test]
fn foundation_digests_match() {
    let host = run_workload(
        REFERENCE_SEED,
        REFERENCE_CASES,
        &mut NoClock,
        &mut Scratch::new(),
    );
    assert_eq!(host.parse_failures, 0);
    let run = device_run();
    let f = report_fields(&run.stdout, "foundation:");
    assert_eq!(f["cases"], REFERENCE_CASES.to_string());
    assert_eq!(
        hex(&f["digest"]),
        host.digest,
        "Cortex-M4 and x86-64 disagree:\n{}",
        run.stdout
    );
    assert_eq!(f["collisions"], host.collisions.to_string());
    assert_eq!(f["clamped"], host.clamped.to_string());
    assert_eq!(
        host.digest, FOUNDATION_DIGEST,
        "the core's outputs changed (digest {:#010x}); if intended, update FOUNDATION_DIGEST",
        host.digest
    );

    // SysTick counts instructions at 40 per tick under -icount shift=0.
    let c = report_fields(&run.stdout, "calibration:");
    assert_eq!(c["ticks"], c["expected_ticks"], "{}", run.stdout);
    let cost = report_fields(&run.stdout, "foundation.per_trajectory");
    assert_eq!(cost["unit"], "instructions");
    assert!(
        cost["total"].parse::<u64>().unwrap() > 1_000,
        "{}",
        run.stdout
    );
}

#[test]
fn kernel_digests_match() {
    let host = run_kernel_workload(
        KERNEL_SEED,
        &mut NoClock,
        &mut Box::new(KernelScratch::new()),
    );
    assert_eq!(
        host.mismatches, 0,
        "host fast path differs from the reference"
    );
    let run = device_run();
    let k = report_fields(&run.stdout, "kernels:");
    assert_eq!(
        k["mismatches"], "0",
        "device fast path differs from the reference:\n{}",
        run.stdout
    );
    assert_eq!(k["matvecs"], host.matvecs.to_string());
    assert_eq!(
        hex(&k["digest"]),
        host.digest,
        "Cortex-M4 and x86-64 disagree:\n{}",
        run.stdout
    );
    assert_eq!(
        host.digest, KERNEL_DIGEST,
        "quantization or kernel outputs changed (digest {:#010x}); if intended, update KERNEL_DIGEST",
        host.digest
    );
    let cost = report_fields(&run.stdout, "kernels.per_mac");
    assert_eq!(
        cost["kernel"], "cortex-m-dsp",
        "the device ran its DSP fast path"
    );
    for shape in ["q8_0_64x256", "q4_0_64x256", "q8_0_256x64", "q4_0_256x64"] {
        let (best, reference) = cost[shape].split_once("/ref=").unwrap();
        let (best, reference): (f64, f64) = (best.parse().unwrap(), reference.parse().unwrap());
        assert!(
            best > 0.0 && best < reference,
            "{shape}: {best} vs reference {reference}"
        );
    }
}
