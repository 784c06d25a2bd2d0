//! The onboard motion module serving the link protocol (`drivelm_core::link`): it announces
//! itself with a `Version` frame, then answers every frame it receives (hello, planning
//! requests, status queries) with the shared [`Module`] logic, the shipped Q4_0 container
//! in flash and a static arena.
//!
//! Device: UART0 of QEMU's `mps2-an386`, polled; a plan's cost is counted in instructions
//! (SysTick under `-icount shift=0`) and a plan over `DEVICE_BUDGET` is answered
//! `OverBudget`. Run it with UART0 on a socket, for example
//! `qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nographic -monitor none
//! -semihosting-config enable=on,target=native -icount shift=0
//! -serial unix:/tmp/module.sock,server=on,wait=on -kernel IMAGE`
//! (`cargo run -p drivelm-tests --bin module-report` does this and prints the size report).
//!
//! Host (the simulated target): the same module on stdin / stdout, or on a Unix socket
//! (`--unix PATH`, one connection at a time, the module's state kept across them); cost in
//! nanoseconds, budget `--budget-ns`.

#![cfg_attr(target_os = "none", no_std, no_main)]

use drivelm_firmware::module::Module;

/// The device's budget per request, instructions: the 20 Hz budget of a 200 MHz Cortex-M4
/// (the limit `tests/tests/qemu_motion.rs` holds the shipped model to).
#[cfg(target_os = "none")]
const DEVICE_BUDGET: u64 = 10_000_000;

#[cfg(target_os = "none")]
mod device_main {
    use super::*;
    use core::ptr::addr_of_mut;
    use cortex_m_rt::entry;
    use cortex_m_semihosting::debug;
    use drivelm_core::motion::Arena;
    use drivelm_core::workload::Clock;
    use drivelm_firmware::device::{image_sizes, StackProbe, SysTickClock, INSTRUCTIONS_PER_TICK};
    use drivelm_firmware::module::Board;
    use drivelm_firmware::shipped::{ARENA_BYTES, ARENA_F32, MODEL};
    use drivelm_firmware::uart::Uart;
    use panic_semihosting as _;

    static mut ARENA_F: [f32; ARENA_F32] = [0.0; ARENA_F32];
    static mut ARENA_B: [u8; ARENA_BYTES] = [0; ARENA_BYTES];

    /// SysTick in instructions, and the image's memory.
    struct Device {
        clock: SysTickClock,
        stack: StackProbe,
    }

    impl Board for Device {
        // Readings come in pairs around a plan (far below SysTick's 2^24-tick wrap), so
        // idle time between requests does not matter.
        fn now(&mut self) -> u64 {
            self.clock.now() * INSTRUCTIONS_PER_TICK
        }

        fn memory(&mut self) -> (u32, u32, u32) {
            let (ram, flash) = image_sizes();
            let n = |v: usize| u32::try_from(v).unwrap_or(u32::MAX);
            (n(flash), n(ram), n(self.stack.used()))
        }
    }

    fn halt() -> ! {
        debug::exit(debug::EXIT_FAILURE);
        loop {
            cortex_m::asm::wfi();
        }
    }

    #[entry]
    fn main() -> ! {
        let Some(p) = cortex_m::Peripherals::take() else {
            halt()
        };
        let mut board = Device {
            clock: SysTickClock::start(p.SYST),
            stack: StackProbe::paint(),
        };
        // SAFETY: the only references to the arena statics, taken once here; the only UART0.
        let (f, b) = unsafe { (&mut *addr_of_mut!(ARENA_F), &mut *addr_of_mut!(ARENA_B)) };
        let mut uart = unsafe { Uart::uart0() };
        let Ok(mut module) = Module::new(&MODEL.0, Arena::new(f, b), DEVICE_BUDGET) else {
            halt()
        };
        module.announce(&mut |frame| uart.write_all(frame));
        loop {
            if let Some(byte) = uart.try_read() {
                let mut reply = |frame: &[u8]| uart.write_all(frame);
                module.receive(&[byte], &mut board, &mut reply);
            }
        }
    }
}

#[cfg(not(target_os = "none"))]
mod host_main {
    use super::*;
    use clap::Parser;
    use drivelm_core::motion::Arena;
    use drivelm_firmware::module::Board;
    use drivelm_firmware::shipped::{ARENA_BYTES, ARENA_F32, MODEL};
    use std::io::{Read, Write};
    use std::path::PathBuf;
    use std::time::Instant;

    /// The host-simulated motion module: the firmware's module logic on stdin / stdout or
    /// a Unix socket.
    #[derive(Parser)]
    #[command(name = "serve")]
    struct Args {
        /// Listen on this Unix socket instead of stdin / stdout.
        #[arg(long)]
        unix: Option<PathBuf>,
        /// Budget per plan, nanoseconds of wall time (50 ms: one cycle at 20 Hz).
        #[arg(long, default_value_t = 50_000_000)]
        budget_ns: u64,
    }

    /// Wall time in nanoseconds; memory unknown.
    struct Host(Instant);

    impl Board for Host {
        fn now(&mut self) -> u64 {
            u64::try_from(self.0.elapsed().as_nanos()).unwrap_or(u64::MAX)
        }

        fn memory(&mut self) -> (u32, u32, u32) {
            (0, 0, 0)
        }
    }

    /// Serves one byte stream until it ends; false when the peer went away mid-write.
    fn serve(
        module: &mut Module<'_>,
        board: &mut Host,
        input: &mut impl Read,
        output: &mut impl Write,
    ) -> std::io::Result<()> {
        let mut failed = None;
        module.announce(&mut |frame| {
            if let Err(e) = output.write_all(frame) {
                failed.get_or_insert(e);
            }
        });
        output.flush()?;
        let mut buf = [0u8; 4096];
        loop {
            let n = match input.read(&mut buf) {
                Ok(0) => return Ok(()),
                Ok(n) => n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e),
            };
            module.receive(&buf[..n], board, &mut |frame| {
                if let Err(e) = output.write_all(frame) {
                    failed.get_or_insert(e);
                }
            });
            if let Some(e) = failed.take() {
                return Err(e);
            }
            output.flush()?;
        }
    }

    pub fn main() {
        let args = Args::parse();
        // The same fixed memory as the device: sized by the same constants, allocated once.
        let mut f = vec![0.0f32; ARENA_F32];
        let mut b = vec![0u8; ARENA_BYTES];
        let mut module = match Module::new(&MODEL.0, Arena::new(&mut f, &mut b), args.budget_ns) {
            Ok(m) => m,
            Err(e) => {
                eprintln!("serve: the shipped container did not load: {e}");
                std::process::exit(1);
            }
        };
        let mut board = Host(Instant::now());
        let result = match &args.unix {
            None => serve(
                &mut module,
                &mut board,
                &mut std::io::stdin().lock(),
                &mut std::io::stdout().lock(),
            ),
            Some(path) => serve_unix(&mut module, &mut board, path),
        };
        if let Err(e) = result {
            eprintln!("serve: {e}");
            std::process::exit(1);
        }
    }

    /// Accepts connections on `path` one after another (a stale socket file is replaced).
    fn serve_unix(
        module: &mut Module<'_>,
        board: &mut Host,
        path: &std::path::Path,
    ) -> std::io::Result<()> {
        let _ = std::fs::remove_file(path);
        let listener = std::os::unix::net::UnixListener::bind(path)
            .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", path.display())))?;
        for conn in listener.incoming() {
            let mut conn = conn?;
            let mut input = conn.try_clone()?;
            // A peer that disconnects mid-reply ends its connection, not the module.
            if let Err(e) = serve(module, board, &mut input, &mut conn) {
                eprintln!("serve: connection ended: {e}");
            }
        }
        Ok(())
    }
}

#[cfg(not(target_os = "none"))]
fn main() {
    host_main::main()
}
