//! Helpers for the cross-crate tests: building firmware images for the Cortex-M target,
//! running them under QEMU, and reading their report lines; building the `drivelm` binary.
//!
//! Firmware is built by a nested `cargo` into its own target directory
//! (`target/qemu-tests`), so that the outer `cargo test` holds no lock it needs.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The Cortex-M target of the device images.
pub const DEVICE_TARGET: &str = "thumbv7em-none-eabihf";

/// QEMU arguments (before `-kernel IMAGE`); keep in step with `.cargo/config.toml`.
pub const QEMU_ARGS: [&str; 13] = [
    "-machine",
    "mps2-an386",
    "-cpu",
    "cortex-m4",
    "-nographic",
    "-monitor",
    "none",
    "-serial",
    "none",
    "-semihosting-config",
    "enable=on,target=native",
    "-icount",
    "shift=0",
];

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ lives in the workspace")
        .to_path_buf()
}

/// Builds `bin` of the firmware crate for the device and returns the image path.
/// Panics with the build output when the build fails (a failed build is a failed test).
pub fn build_firmware(bin: &str) -> PathBuf {
    let root = workspace_root();
    let target_dir = root.join("target").join("qemu-tests");
    let out = Command::new(env!("CARGO"))
        .current_dir(&root)
        .env("CARGO_TARGET_DIR", &target_dir)
        .env_remove("RUSTFLAGS")
        .args([
            "build",
            "--quiet",
            "-p",
            "drivelm-firmware",
            "--bin",
            bin,
            "--profile",
            "firmware",
            "--target",
            DEVICE_TARGET,
        ])
        .output()
        .expect("run cargo");
    assert!(
        out.status.success(),
        "building firmware `{bin}` for {DEVICE_TARGET} failed (is the target installed? \
         `rustup target add {DEVICE_TARGET}`):\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    target_dir.join(DEVICE_TARGET).join("firmware").join(bin)
}

/// Environment variables cargo sets for a test's process (besides `CARGO_PKG_*`), which a
/// nested cargo must not inherit.
const SET_FOR_TESTS: [&str; 7] = [
    "CARGO_MANIFEST_DIR",
    "CARGO_MANIFEST_PATH",
    "CARGO_CRATE_NAME",
    "CARGO_BIN_NAME",
    "CARGO_PRIMARY_PACKAGE",
    "CARGO_TARGET_TMPDIR",
    "OUT_DIR",
];

/// The `drivelm` binary, built by a nested `cargo` into the target directory and profile of
/// the running test (its own build is then up to date but for linking the binary). A test
/// of this crate cannot name another package's binary (`CARGO_BIN_EXE_*` is set for the
/// package's own only), and cargo holds no build lock while the tests run.
pub fn drivelm_binary() -> PathBuf {
    let exe = std::env::current_exe().expect("the test's own path");
    // <target>/<profile dir>/deps/<test binary>
    let profile_dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("test binaries live in <target>/<profile>/deps");
    let target_dir = profile_dir.parent().expect("a profile folder has a parent");
    let profile = match profile_dir.file_name().and_then(|n| n.to_str()) {
        Some("debug") => "dev".to_string(),
        Some(name) => name.to_string(),
        None => panic!("{}: not a profile folder", profile_dir.display()),
    };
    let mut cargo = Command::new(env!("CARGO"));
    // The variables cargo sets for this test's process: build scripts that watch one (ring
    // watches CARGO_MANIFEST_DIR) would otherwise be rebuilt, and everything above them, on
    // every alternation between this build and a plain `cargo build`.
    for (key, _) in std::env::vars_os() {
        let k = key.to_string_lossy();
        if k.starts_with("CARGO_PKG_") || SET_FOR_TESTS.contains(&k.as_ref()) {
            cargo.env_remove(&key);
        }
    }
    let out = cargo
        .current_dir(workspace_root())
        .env("CARGO_TARGET_DIR", target_dir)
        .args([
            "build",
            "--quiet",
            "-p",
            "drivelm",
            "--bin",
            "drivelm",
            "--profile",
        ])
        .arg(&profile)
        .output()
        .expect("run cargo");
    assert!(
        out.status.success(),
        "building the drivelm binary failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    profile_dir.join(format!("drivelm{}", std::env::consts::EXE_SUFFIX))
}

/// What a QEMU run printed and how it ended.
#[derive(Debug)]
pub struct QemuRun {
    /// Everything the image printed (semihosting).
    pub stdout: String,
    /// QEMU's own messages.
    pub stderr: String,
    /// The image's exit status (semihosting `exit`).
    pub success: bool,
}

/// Runs an image under `qemu-system-arm` (which must be installed) with a timeout.
pub fn run_qemu(image: &Path, timeout: Duration) -> QemuRun {
    let mut child = Command::new("qemu-system-arm")
        .args(QEMU_ARGS)
        .arg("-kernel")
        .arg(image)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| {
            panic!(
                "cannot start qemu-system-arm ({e}): install it (Debian: apt-get install \
                 qemu-system-arm), or run scripts/setup.sh"
            )
        });
    // Drain both pipes on their own threads so a chatty image can never block on a full pipe.
    let drain = |pipe: Option<Box<dyn std::io::Read + Send>>| {
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            if let Some(mut p) = pipe {
                let _ = p.read_to_end(&mut buf);
            }
            String::from_utf8_lossy(&buf).into_owned()
        })
    };
    let stdout = drain(
        child
            .stdout
            .take()
            .map(|p| Box::new(p) as Box<dyn std::io::Read + Send>),
    );
    let stderr = drain(
        child
            .stderr
            .take()
            .map(|p| Box::new(p) as Box<dyn std::io::Read + Send>),
    );
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("poll qemu") {
            break status;
        }
        if start.elapsed() > timeout {
            let _ = child.kill();
            panic!("{} did not finish within {timeout:?}", image.display());
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    QemuRun {
        stdout: stdout.join().unwrap_or_default(),
        stderr: stderr.join().unwrap_or_default(),
        success: status.success(),
    }
}

/// The `key=value` fields of the first line that starts with `prefix`.
pub fn report_fields(output: &str, prefix: &str) -> BTreeMap<String, String> {
    let line = output
        .lines()
        .find(|l| l.starts_with(prefix))
        .unwrap_or_else(|| panic!("no `{prefix}` line in output:\n{output}"));
    line.split_whitespace()
        .filter_map(|kv| kv.split_once('='))
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}
