//! The host-simulated target runs the same programs as the device: its binaries print the
//! digest lines the core computes in-process, and both equal the binaries' snapshots.

use drivelm_core::motion::{arena, Arena, MotionConfig};
use drivelm_core::workload::kernels::{run_kernel_workload, KernelScratch, KERNEL_SEED};
use drivelm_core::workload::motion::{run_motion_workload, MOTION_REQUESTS, MOTION_SEED};
use drivelm_core::workload::{run_workload, NoClock, Scratch, REFERENCE_CASES, REFERENCE_SEED};
use drivelm_firmware::report::{write_foundation, write_kernels, write_motion, CountUnit};
use drivelm_firmware::snapshot::{self, digest_lines};
use std::process::Command;

/// Runs a binary of the host-simulated target and returns what it printed.
fn run(exe: &str) -> String {
    let out = Command::new(exe).output().unwrap();
    assert!(
        out.status.success(),
        "{exe}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn simulated_selftest_prints_the_core_digests() {
    let text = run(env!("CARGO_BIN_EXE_selftest"));
    let mut in_process = String::new();
    let foundation = run_workload(
        REFERENCE_SEED,
        REFERENCE_CASES,
        &mut NoClock,
        &mut Scratch::new(),
    );
    let kernels = run_kernel_workload(
        KERNEL_SEED,
        &mut NoClock,
        &mut Box::new(KernelScratch::new()),
    );
    write_foundation(&mut in_process, &foundation, CountUnit::Nanoseconds, 1).unwrap();
    write_kernels(&mut in_process, &kernels, CountUnit::Nanoseconds, 1).unwrap();
    assert_eq!(digest_lines(&text), digest_lines(&in_process));
    assert!(text.contains("foundation.per_trajectory unit=ns"), "{text}");
    snapshot::check("selftest", "host-simulated target", &text).unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn simulated_motion_module_plans_like_the_core() {
    let model = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../models/motion-q4_0.dlmc"
    ))
    .unwrap();
    let cfg = MotionConfig::DEFAULT;
    let mut f = vec![0.0f32; arena::f32_len(&cfg, 256)];
    let mut b = vec![0u8; arena::byte_len(&cfg)];
    let want = run_motion_workload(
        &model,
        MOTION_SEED,
        MOTION_REQUESTS,
        &mut Arena::new(&mut f, &mut b),
        &mut NoClock,
    )
    .unwrap();
    let mut in_process = String::new();
    write_motion(&mut in_process, &want).unwrap();
    let text = run(env!("CARGO_BIN_EXE_motion"));
    assert_eq!(digest_lines(&text), in_process);
    snapshot::check("motion", "host-simulated target", &text).unwrap_or_else(|e| panic!("{e}"));
}
