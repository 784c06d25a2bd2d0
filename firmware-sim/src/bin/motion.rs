//! The onboard motion module: the shipped Q4_0 motion model (in flash), a static arena, and
//! 200 seeded planning requests through the planner and its guard. Prints the digest of
//! every plan and the onboard budget: instructions per trajectory (guard included), static
//! RAM, peak stack, flash, and per trajectory what each stage costs (prefill, decode
//! layers, heads, guard, and the rest: validation and set-up). Built for the host it is the simulated target (same digest,
//! nanoseconds instead of instructions).
//!
//! Device: `cargo run -p drivelm-firmware --bin motion --profile firmware
//! --target thumbv7em-none-eabihf` (QEMU is the runner in `.cargo/config.toml`).

#![cfg_attr(target_os = "none", no_std, no_main)]

use drivelm_core::motion::Arena;
use drivelm_core::workload::motion::{run_motion_workload, MOTION_REQUESTS, MOTION_SEED};
use drivelm_firmware::report::{write_motion, write_stages};
use drivelm_firmware::shipped::{ARENA_BYTES, ARENA_F32, MODEL, MODEL_LEN};

#[cfg(target_os = "none")]
mod device_main {
    use super::*;
    use core::fmt::Write;
    use core::ptr::addr_of_mut;
    use cortex_m_rt::entry;
    use cortex_m_semihosting::{debug, hio};
    use drivelm_firmware::device::{image_sizes, StackProbe, SysTickClock, INSTRUCTIONS_PER_TICK};
    use panic_semihosting as _;

    static mut ARENA_F: [f32; ARENA_F32] = [0.0; ARENA_F32];
    static mut ARENA_B: [u8; ARENA_BYTES] = [0; ARENA_BYTES];

    struct Out(hio::HostStream);
    impl Write for Out {
        fn write_str(&mut self, s: &str) -> core::fmt::Result {
            self.0.write_all(s.as_bytes()).map_err(|_| core::fmt::Error)
        }
    }

    #[entry]
    fn main() -> ! {
        let (Some(p), Ok(stdout)) = (cortex_m::Peripherals::take(), hio::hstdout()) else {
            debug::exit(debug::EXIT_FAILURE);
            loop {
                cortex_m::asm::wfi();
            }
        };
        let mut out = Out(stdout);
        let mut clock = SysTickClock::start(p.SYST);
        let stack = StackProbe::paint();
        // SAFETY: the only references to the arena statics, taken once here.
        let (f, b) = unsafe { (&mut *addr_of_mut!(ARENA_F), &mut *addr_of_mut!(ARENA_B)) };
        let mut arena = Arena::new(f, b);
        let result = run_motion_workload(
            &MODEL.0,
            MOTION_SEED,
            MOTION_REQUESTS,
            &mut arena,
            &mut clock,
        );
        let stack = stack.used();
        let ok = match result {
            Ok(s) => {
                let (ram_static, flash) = image_sizes();
                let _ = write_motion(&mut out, &s);
                let _ = writeln!(
                    out,
                    "motion.budget unit=instructions per_trajectory={} ram_static={} stack_peak={} ram_total={} flash={} model_bytes={}",
                    s.counts * INSTRUCTIONS_PER_TICK / u64::from(s.requests.max(1)),
                    ram_static,
                    stack,
                    ram_static + stack,
                    flash,
                    MODEL_LEN
                );
                let _ = write_stages(&mut out, &s, INSTRUCTIONS_PER_TICK, "instructions");
                true
            }
            Err(_) => {
                let _ = writeln!(out, "motion: the shipped container did not load");
                false
            }
        };
        debug::exit(if ok {
            debug::EXIT_SUCCESS
        } else {
            debug::EXIT_FAILURE
        });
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
    let mut f = vec![0.0f32; ARENA_F32];
    let mut b = vec![0u8; ARENA_BYTES];
    let mut arena = Arena::new(&mut f, &mut b);
    let mut clock = WallClock(Instant::now());
    match run_motion_workload(
        &MODEL.0,
        MOTION_SEED,
        MOTION_REQUESTS,
        &mut arena,
        &mut clock,
    ) {
        Ok(s) => {
            let mut line = String::new();
            write_motion(&mut line, &s).expect("format report");
            print!("{line}");
            println!(
                "motion.budget unit=ns per_trajectory={} model_bytes={}",
                s.counts / u64::from(s.requests.max(1)),
                MODEL_LEN
            );
            let mut stages = String::new();
            write_stages(&mut stages, &s, 1, "ns").expect("format report");
            print!("{stages}");
        }
        Err(e) => {
            eprintln!("motion: the shipped container did not load: {e:?}");
            std::process::exit(1);
        }
    }
}
