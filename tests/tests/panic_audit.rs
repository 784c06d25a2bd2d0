//! No panic is reachable from the core's input-facing entry points: the audit image links
//! `panic-never`, so it only links if the optimiser removed every panicking branch.

use drivelm_tests::{build_firmware, run_qemu};
use std::time::Duration;

#[test]
fn panic_audit_image_links_and_runs() {
    let image = build_firmware("panic-audit");
    let run = run_qemu(&image, Duration::from_secs(60));
    assert!(
        run.success,
        "panic-audit failed under QEMU:\n{}\n{}",
        run.stdout, run.stderr
    );
}
