//! The expected output of each firmware binary, kept in a file beside it:
//! `firmware-sim/snapshots/<binary>.txt` holds the binary's platform-independent report
//! lines (the digest lines; cost lines differ by target and are not part of it). The QEMU
//! tests, the host-simulated target's tests and the in-process host runs all compare against
//! the same file, so a change to any core output fails until the file is refreshed.
//!
//! After a deliberate change, refresh the files from a run and review the diff:
//! `DRIVELM_OVERWRITE_SNAPSHOTS=1 cargo test --workspace`. Every test also compares the
//! device with the host directly, so refreshing cannot hide a difference between them.

extern crate std;

use std::format;
use std::path::{Path, PathBuf};
use std::string::String;

/// Prefixes of the report lines that are the same on every target (the digest lines of
/// the foundation, kernel and motion workloads).
pub const DIGEST_PREFIXES: [&str; 3] = ["foundation:", "kernels:", "motion:"];

/// The environment variable that turns comparing into refreshing.
pub const OVERWRITE_VAR: &str = "DRIVELM_OVERWRITE_SNAPSHOTS";

/// The digest lines of a binary's output, each ending in a newline.
pub fn digest_lines(output: &str) -> String {
    output
        .lines()
        .filter(|l| DIGEST_PREFIXES.iter().any(|p| l.starts_with(p)))
        .map(|l| format!("{l}\n"))
        .collect()
}

/// The snapshot file of `binary`.
pub fn path(binary: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("snapshots")
        .join(format!("{binary}.txt"))
}

/// Compares the digest lines of `output` (printed by `source`, e.g. "QEMU") with the
/// snapshot of `binary`; with [`OVERWRITE_VAR`] set to `1`, writes them as the new snapshot
/// instead (through a temporary file, so a snapshot is never half written).
pub fn check(binary: &str, source: &str, output: &str) -> Result<(), String> {
    let actual = digest_lines(output);
    if actual.is_empty() {
        return Err(format!(
            "{source}: no digest lines in the output of `{binary}`:\n{output}"
        ));
    }
    let file = path(binary);
    if std::env::var(OVERWRITE_VAR).as_deref() == Ok("1") {
        let tmp = file.with_extension("txt.tmp");
        std::fs::write(&tmp, &actual)
            .and_then(|()| std::fs::rename(&tmp, &file))
            .map_err(|e| format!("{}: cannot write the snapshot: {e}", file.display()))?;
        return Ok(());
    }
    let expected = std::fs::read_to_string(&file).map_err(|e| {
        format!(
            "{}: cannot read the snapshot ({e}); create it with {OVERWRITE_VAR}=1",
            file.display()
        )
    })?;
    if actual == expected {
        return Ok(());
    }
    let mut diff = String::new();
    for line in expected
        .lines()
        .filter(|l| !actual.lines().any(|a| a == *l))
    {
        diff.push_str(&format!("- {line}\n"));
    }
    for line in actual
        .lines()
        .filter(|l| !expected.lines().any(|e| e == *l))
    {
        diff.push_str(&format!("+ {line}\n"));
    }
    if diff.is_empty() {
        diff = format!("snapshot:\n{expected}this run:\n{actual}");
    }
    Err(format!(
        "{source}: the output of `{binary}` differs from {} (- snapshot, + this run):\n{diff}\
         if the change is intended, refresh it with {OVERWRITE_VAR}=1 and review the diff",
        file.display()
    ))
}
