//! Helpers for the cross-crate tests: building firmware images for the Cortex-M target,
//! running them under QEMU, and reading their report lines.
//!
//! Firmware is built by a nested `cargo` into its own target directory
//! (`target/qemu-tests`), so that the outer `cargo test` holds no lock it needs.

use drivelm::onboard::spawn;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

pub use spawn::DEVICE_TARGET;

/// The QEMU command line of device images (program and arguments, up to and including
/// `-kernel`), read from the runner in `.cargo/config.toml` (`drivelm::onboard::spawn`).
pub fn qemu_command() -> Vec<String> {
    spawn::qemu_command(&workspace_root()).unwrap_or_else(|e| panic!("{e:#}"))
}

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ lives in the workspace")
        .to_path_buf()
}

/// Runs a nested `cargo build --quiet -p drivelm-firmware --bin BIN EXTRA...` into
/// `target/qemu-tests`; panics with the build output (a failed build is a failed test).
fn build_firmware_crate(bin: &str, extra: &[&str], hint: &str) -> PathBuf {
    let root = workspace_root();
    let target_dir = root.join("target").join("qemu-tests");
    let out = Command::new(env!("CARGO"))
        .current_dir(&root)
        .env("CARGO_TARGET_DIR", &target_dir)
        .env_remove("RUSTFLAGS")
        .args(["build", "--quiet", "-p", "drivelm-firmware", "--bin", bin])
        .args(extra)
        .output()
        .expect("run cargo");
    assert!(
        out.status.success(),
        "building firmware `{bin}` {hint} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    target_dir
}

/// Builds `bin` of the firmware crate for the device and returns the image path.
pub fn build_firmware(bin: &str) -> PathBuf {
    let hint = format!(
        "for {DEVICE_TARGET} (is the target installed? `rustup target add {DEVICE_TARGET}`)"
    );
    let extra = ["--profile", "firmware", "--target", DEVICE_TARGET];
    build_firmware_crate(bin, &extra, &hint)
        .join(DEVICE_TARGET)
        .join("firmware")
        .join(bin)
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
    let mut child = start_qemu(&qemu_command(), image, Stdio::piped(), Stdio::piped());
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

/// Builds `bin` of the firmware crate for this host (the simulated target) and returns its
/// path; like [`build_firmware`], in its own target directory.
pub fn build_host_firmware(bin: &str) -> PathBuf {
    build_firmware_crate(bin, &["--release"], "for the host")
        .join("release")
        .join(bin)
}

/// QEMU running `image` with UART0 on a Unix socket at `socket` (QEMU listens there and
/// starts the guest once a client connects).
pub fn spawn_qemu_serial(image: &Path, socket: &Path) -> std::process::Child {
    let command = spawn::serial_command(qemu_command(), socket).unwrap_or_else(|e| panic!("{e:#}"));
    // QEMU's own messages go to the test's output: a pipe nobody reads could fill up.
    start_qemu(&command, image, Stdio::null(), Stdio::inherit())
}

/// Starts `command` (QEMU's program and arguments up to `-kernel`) on `image`; panics with
/// how to install QEMU when it cannot start.
fn start_qemu(
    command: &[String],
    image: &Path,
    stdout: Stdio,
    stderr: Stdio,
) -> std::process::Child {
    spawn::start_qemu(command, image, stdout, stderr).unwrap_or_else(|e| panic!("{e:#}"))
}

/// Connects to a Unix socket that a just-started process is about to create.
pub fn connect_when_ready(socket: &Path, timeout: Duration) -> std::os::unix::net::UnixStream {
    spawn::connect_when_ready(socket, timeout).unwrap_or_else(|e| panic!("{e:#}"))
}

pub use spawn::Reaped;
