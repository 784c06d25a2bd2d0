//! Self-test of the core on the device: runs the reference workload and prints its digest
//! and per-stage instruction counts. Built for the host it is the simulated target: the
//! same workload and digest, with nanoseconds instead of instructions.
//!
//! Device: `cargo run -p drivelm-firmware --bin selftest --profile firmware
//! --target thumbv7em-none-eabihf` (QEMU is the runner in `.cargo/config.toml`).

#![cfg_attr(target_os = "none", no_std, no_main)]

use drivelm_core::workload::kernels::{run_kernel_workload, KernelScratch, KERNEL_SEED};
use drivelm_core::workload::{run_workload, Scratch, REFERENCE_CASES, REFERENCE_SEED};
use drivelm_firmware::report::{write_foundation, write_kernels, CountUnit};

#[cfg(target_os = "none")]
mod device_main {
    use super::*;
    use core::fmt::Write;
    use cortex_m_rt::entry;
    use cortex_m_semihosting::{debug, hio};
    use drivelm_firmware::device::{calibrate, SysTickClock, INSTRUCTIONS_PER_TICK};
    use panic_semihosting as _;

    struct Out(hio::HostStream);
    impl Write for Out {
        fn write_str(&mut self, s: &str) -> core::fmt::Result {
            self.0.write_all(s.as_bytes()).map_err(|_| core::fmt::Error)
        }
    }

    static mut SCRATCH: Scratch = Scratch::new();
    static mut KERNEL_SCRATCH: KernelScratch = KernelScratch::new();

    #[entry]
    fn main() -> ! {
        let peripherals = cortex_m::Peripherals::take();
        let (Some(p), Ok(stdout)) = (peripherals, hio::hstdout()) else {
            debug::exit(debug::EXIT_FAILURE);
            loop {
                cortex_m::asm::wfi();
            }
        };
        let mut out = Out(stdout);
        let mut clock = SysTickClock::start(p.SYST);
        const LOOP: u32 = 1_000_000;
        let ticks = calibrate(&mut clock, LOOP);
        let _ = writeln!(
            out,
            "calibration: loop_instructions={} ticks={} expected_ticks={}",
            2 * u64::from(LOOP),
            ticks,
            2 * u64::from(LOOP) / INSTRUCTIONS_PER_TICK
        );
        // SAFETY: the only reference to SCRATCH, taken once in the single thread of main.
        let scratch = unsafe { &mut *core::ptr::addr_of_mut!(SCRATCH) };
        let summary = run_workload(REFERENCE_SEED, REFERENCE_CASES, &mut clock, scratch);
        let mut ok = write_foundation(
            &mut out,
            &summary,
            CountUnit::Instructions,
            INSTRUCTIONS_PER_TICK,
        )
        .is_ok();
        // SAFETY: as above, for KERNEL_SCRATCH.
        let kscratch = unsafe { &mut *core::ptr::addr_of_mut!(KERNEL_SCRATCH) };
        let kernels = run_kernel_workload(KERNEL_SEED, &mut clock, kscratch);
        ok &= write_kernels(
            &mut out,
            &kernels,
            CountUnit::Instructions,
            INSTRUCTIONS_PER_TICK,
        )
        .is_ok();
        let _ = writeln!(out, "selftest: done");
        debug::exit(
            if ok && summary.parse_failures == 0 && kernels.mismatches == 0 {
                debug::EXIT_SUCCESS
            } else {
                debug::EXIT_FAILURE
            },
        );
        loop {
            cortex_m::asm::wfi();
        }
    }
}

#[cfg(not(target_os = "none"))]
fn main() {
    use std::time::Instant;

    struct WallClock(Instant);
    impl drivelm_core::workload::Clock for WallClock {
        fn now(&mut self) -> u64 {
            u64::try_from(self.0.elapsed().as_nanos()).unwrap_or(u64::MAX)
        }
    }
    struct Out(String);
    impl core::fmt::Write for Out {
        fn write_str(&mut self, s: &str) -> core::fmt::Result {
            self.0.push_str(s);
            Ok(())
        }
    }

    let mut scratch = Box::new(Scratch::new());
    let mut clock = WallClock(Instant::now());
    let summary = run_workload(REFERENCE_SEED, REFERENCE_CASES, &mut clock, &mut scratch);
    let mut kscratch = Box::new(KernelScratch::new());
    let kernels = run_kernel_workload(KERNEL_SEED, &mut clock, &mut kscratch);
    let mut out = Out(String::new());
    write_foundation(&mut out, &summary, CountUnit::Nanoseconds, 1).expect("format report");
    write_kernels(&mut out, &kernels, CountUnit::Nanoseconds, 1).expect("format report");
    print!("{}", out.0);
    println!("selftest: done");
    if summary.parse_failures != 0 || kernels.mismatches != 0 {
        std::process::exit(1);
    }
}
