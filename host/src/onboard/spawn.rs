//! Starting a motion module to talk to: the host-simulated target (the firmware crate's
//! `serve` program built for this machine, on its stdin / stdout) or the Cortex-M image
//! under QEMU (UART0 on a Unix socket). The QEMU command line is the runner of
//! `.cargo/config.toml`, the one place its arguments are written (`cargo run --target
//! thumbv7em-none-eabihf` and the tests read it there too).

use super::client::ModuleClient;
use anyhow::{anyhow, bail, Context, Result};
use drivelm_core::link::ModuleConfig;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The Cortex-M target of the device images.
pub const DEVICE_TARGET: &str = "thumbv7em-none-eabihf";

/// How long QEMU may take to open its serial socket.
const QEMU_START: Duration = Duration::from_secs(20);

/// QEMU's program and arguments up to and including `-kernel`, from the runner of
/// `DEVICE_TARGET` in `ROOT/.cargo/config.toml`.
pub fn qemu_command(root: &Path) -> Result<Vec<String>> {
    let path = root.join(".cargo").join("config.toml");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let doc: toml_edit::DocumentMut = text
        .parse()
        .with_context(|| format!("{}: not TOML", path.display()))?;
    let runner = doc
        .get("target")
        .and_then(|t| t.get(DEVICE_TARGET))
        .and_then(|t| t.get("runner"))
        .and_then(|r| r.as_str())
        .ok_or_else(|| {
            anyhow!(
                "{}: no string `target.{DEVICE_TARGET}.runner`",
                path.display()
            )
        })?;
    let words: Vec<String> = runner.split_whitespace().map(str::to_string).collect();
    if !(words.first().is_some_and(|w| w == "qemu-system-arm")
        && words.last().is_some_and(|w| w == "-kernel"))
    {
        bail!(
            "{}: the runner must be `qemu-system-arm ... -kernel`, found `{runner}`",
            path.display()
        );
    }
    Ok(words)
}

/// The QEMU command of `qemu_command` with UART0 on a Unix socket at `socket` (QEMU
/// listens there and starts the guest once a client connects) instead of `-serial none`.
pub fn serial_command(mut command: Vec<String>, socket: &Path) -> Result<Vec<String>> {
    let at = command
        .windows(2)
        .position(|w| w[0] == "-serial")
        .ok_or_else(|| anyhow!("the QEMU runner names no -serial"))?;
    command[at + 1] = format!("unix:{},server=on,wait=on", socket.display());
    Ok(command)
}

/// Starts `command` (QEMU's program and arguments up to `-kernel`) on `image`.
pub fn start_qemu(command: &[String], image: &Path, stdout: Stdio, stderr: Stdio) -> Result<Child> {
    Command::new(&command[0])
        .args(&command[1..])
        .arg(image)
        .stdin(Stdio::null())
        .stdout(stdout)
        .stderr(stderr)
        .spawn()
        .with_context(|| {
            "cannot start qemu-system-arm: install it (Debian: apt-get install \
             qemu-system-arm), or run scripts/setup.sh"
        })
}

/// Connects to a Unix socket that a just-started process is about to create.
pub fn connect_when_ready(
    socket: &Path,
    timeout: Duration,
) -> Result<std::os::unix::net::UnixStream> {
    let start = Instant::now();
    loop {
        match std::os::unix::net::UnixStream::connect(socket) {
            Ok(s) => return Ok(s),
            Err(e) if start.elapsed() > timeout => {
                bail!(
                    "{}: nobody listens within {timeout:?} ({e})",
                    socket.display()
                )
            }
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}

/// A child process killed and reaped when this goes out of scope, however the scope ends.
pub struct Reaped(pub Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Where a served module runs.
#[derive(Debug, Clone)]
pub enum Target {
    /// The simulated target: this `serve` program (built for the host), on its stdin and
    /// stdout.
    Sim {
        /// The program.
        program: PathBuf,
        /// Its watchdog per request, nanoseconds of wall time (`--budget-ns`); `None` keeps
        /// the program's default.
        budget_ns: Option<u64>,
    },
    /// The Cortex-M image under QEMU, UART0 on a Unix socket in `dir`.
    Qemu {
        /// QEMU's command up to `-kernel` ([`qemu_command`]).
        command: Vec<String>,
        /// The firmware image (ELF).
        image: PathBuf,
        /// A folder for the sockets.
        dir: PathBuf,
    },
}

/// A started module and the client that talks to it (the process ends with this).
pub struct Served {
    /// The client, handshake done.
    pub client: ModuleClient,
    _process: Reaped,
}

impl Target {
    /// Starts a module configured with `config`; `name` tells its socket apart from other
    /// running modules', and every request waits at most `timeout`.
    pub fn start(&self, name: &str, timeout: Duration, config: ModuleConfig) -> Result<Served> {
        let (process, mut client) = match self {
            Target::Sim { program, budget_ns } => {
                let mut command = Command::new(program);
                if let Some(ns) = budget_ns {
                    command.args(["--budget-ns", &ns.to_string()]);
                }
                let mut child = command
                    .stdin(Stdio::piped())
                    .stdout(Stdio::piped())
                    .stderr(Stdio::inherit())
                    .spawn()
                    .with_context(|| {
                        format!(
                            "{}: cannot start the simulated target (build it with `cargo build \
                             --release -p drivelm-firmware --bin serve`)",
                            program.display()
                        )
                    })?;
                let (Some(stdin), Some(stdout)) = (child.stdin.take(), child.stdout.take()) else {
                    bail!("{}: no pipes to the simulated target", program.display());
                };
                (Reaped(child), ModuleClient::new(stdout, stdin, timeout))
            }
            Target::Qemu {
                command,
                image,
                dir,
            } => {
                let socket = dir.join(format!("{name}.sock"));
                let _ = std::fs::remove_file(&socket);
                let command = serial_command(command.clone(), &socket)?;
                let child = Reaped(start_qemu(
                    &command,
                    image,
                    Stdio::null(),
                    Stdio::inherit(),
                )?);
                let stream = connect_when_ready(&socket, QEMU_START)?;
                let reader = stream.try_clone().context("serial socket")?;
                (child, ModuleClient::new(reader, stream, timeout))
            }
        };
        client
            .handshake()
            .map_err(|f| anyhow!("module {name}: no handshake: {f}"))?;
        let status = client
            .configure(config)
            .map_err(|f| anyhow!("module {name}: not configured: {f}"))?;
        if status.behavior_lock != config.behavior_lock {
            bail!(
                "module {name}: asked for behaviour lock {}, runs {}",
                config.behavior_lock,
                status.behavior_lock
            );
        }
        Ok(Served {
            client,
            _process: process,
        })
    }
}
