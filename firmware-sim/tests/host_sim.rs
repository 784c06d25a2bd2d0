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
