//! The host-simulated target runs the same self-test as the device and prints the same
//! digest as the core computes in-process.

use drivelm_core::workload::{run_workload, NoClock, Scratch, REFERENCE_CASES, REFERENCE_SEED};
use std::process::Command;

#[test]
fn simulated_selftest_reports_the_core_digest() {
    let out = Command::new(env!("CARGO_BIN_EXE_selftest"))
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let want = run_workload(
        REFERENCE_SEED,
        REFERENCE_CASES,
        &mut NoClock,
        &mut Scratch::new(),
    );
    let line = format!(
        "foundation: cases={} digest={:#010x} collisions={} clamped={} parse_failures=0",
        want.cases, want.digest, want.collisions, want.clamped
    );
    assert!(
        text.lines().any(|l| l == line),
        "expected `{line}` in:\n{text}"
    );
    assert!(text.contains("foundation.per_trajectory unit=ns"), "{text}");
}

#[test]
fn simulated_motion_module_plans_like_the_core() {
    use drivelm_core::motion::{arena, Arena, MotionConfig};
    use drivelm_core::workload::motion::{run_motion_workload, MOTION_REQUESTS, MOTION_SEED};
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
    let out = Command::new(env!("CARGO_BIN_EXE_motion")).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let line = format!(
        "motion: requests={} digest={:#010x} interventions={} mismatches={}",
        want.requests, want.digest, want.interventions, want.mismatches
    );
    assert!(
        text.lines().any(|l| l == line),
        "expected `{line}` in:\n{text}"
    );
}
