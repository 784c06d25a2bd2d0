//! The core is bit-identical on Cortex-M4 (QEMU) and on this host. The self-test firmware
//! runs the foundation workload (1,000 generated trajectories through every primitive) and
//! the kernel workload (quantization and Q8_0 / Q4_0 matrix-vector products); the digest
//! lines it prints must equal the lines of the same workloads run here, and both must equal
//! the binary's snapshot `firmware-sim/snapshots/selftest.txt` (so a change on either side
//! fails; `drivelm_firmware::snapshot` says how to refresh it after a deliberate change).

use drivelm_core::workload::kernels::{run_kernel_workload, KernelScratch, KERNEL_SEED};
use drivelm_core::workload::{run_workload, NoClock, Scratch, REFERENCE_CASES, REFERENCE_SEED};
use drivelm_firmware::report::{write_foundation, write_kernels, CountUnit};
use drivelm_firmware::snapshot::{self, digest_lines};
use drivelm_tests::{build_firmware, report_fields, run_qemu, QemuRun};
use std::sync::OnceLock;
use std::time::Duration;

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

#[test]
fn device_and_host_print_the_snapshot_digests() {
    let foundation = run_workload(
        REFERENCE_SEED,
        REFERENCE_CASES,
        &mut NoClock,
        &mut Scratch::new(),
    );
    assert_eq!(foundation.parse_failures, 0);
    let kernels = run_kernel_workload(
        KERNEL_SEED,
        &mut NoClock,
        &mut Box::new(KernelScratch::new()),
    );
    assert_eq!(
        kernels.mismatches, 0,
        "host fast path differs from the reference"
    );
    let mut host = String::new();
    write_foundation(&mut host, &foundation, CountUnit::Nanoseconds, 1).unwrap();
    write_kernels(&mut host, &kernels, CountUnit::Nanoseconds, 1).unwrap();
    snapshot::check("selftest", "x86-64 (in process)", &host).unwrap_or_else(|e| panic!("{e}"));

    let run = device_run();
    assert_eq!(
        digest_lines(&run.stdout),
        digest_lines(&host),
        "Cortex-M4 and x86-64 disagree:\n{}",
        run.stdout
    );
    snapshot::check("selftest", "Cortex-M4 (QEMU)", &run.stdout).unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn foundation_costs_are_counted_in_instructions() {
    let run = device_run();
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
fn device_kernels_beat_the_reference() {
    let run = device_run();
    let k = report_fields(&run.stdout, "kernels:");
    assert_eq!(
        k["mismatches"], "0",
        "device fast path differs from the reference:\n{}",
        run.stdout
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
