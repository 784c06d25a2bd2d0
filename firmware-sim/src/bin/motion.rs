//! The onboard motion module: the shipped Q4_0 motion model (in flash), a static arena, and
//! 200 seeded planning requests through the planner and its guard. Prints the digest of
//! every plan and the onboard budget: instructions per trajectory (guard included), static
//! RAM, peak stack, flash. Built for the host it is the simulated target (same digest,
//! nanoseconds instead of instructions).
//!
//! Device: `cargo run -p drivelm-firmware --bin motion --profile firmware
//! --target thumbv7em-none-eabihf` (QEMU is the runner in `.cargo/config.toml`).

#![cfg_attr(target_os = "none", no_std, no_main)]

use drivelm_core::motion::{arena, Arena, MotionConfig};
use drivelm_core::workload::motion::{run_motion_workload, MOTION_REQUESTS, MOTION_SEED};
use drivelm_firmware::report::write_motion;

/// The arena of the shipped configuration, sized at compile time.
const ARENA_F32: usize = arena::f32_len(&MotionConfig::DEFAULT, 256);
/// Activation-quantization scratch of the shipped configuration.
const ARENA_BYTES: usize = arena::byte_len(&MotionConfig::DEFAULT);

/// The model container, 32-byte aligned in flash (the container's payload alignment).
#[repr(C, align(32))]
struct Aligned<const N: usize>([u8; N]);

const MODEL_BYTES: &[u8] = include_bytes!("../../../models/motion-q4_0.dlmc");
static MODEL: Aligned<{ MODEL_BYTES.len() }> =
    Aligned(*include_bytes!("../../../models/motion-q4_0.dlmc"));

#[cfg(target_os = "none")]
mod device_main {
    use super::*;
    use core::fmt::Write;
    use core::ptr::{addr_of, addr_of_mut, read_volatile, write_volatile};
    use cortex_m_rt::entry;
    use cortex_m_semihosting::{debug, hio};
    use drivelm_firmware::device::{SysTickClock, INSTRUCTIONS_PER_TICK};
    use panic_semihosting as _;

    static mut ARENA_F: [f32; ARENA_F32] = [0.0; ARENA_F32];
    static mut ARENA_B: [u8; ARENA_BYTES] = [0; ARENA_BYTES];

    extern "C" {
        static __sdata: u8;
        static __edata: u8;
        static __sbss: u8;
        static __ebss: u8;
        static __sidata: u8;
        static __sheap: u8;
    }

    const PAINT: u32 = 0xA5A5_A5A5;

    /// Fills the free stack (from the end of static data up to just below the current
    /// stack pointer) with a pattern, to measure the deepest use afterwards.
    fn paint_stack() -> (usize, usize) {
        let bottom = (addr_of!(__sheap) as usize + 3) & !3;
        let sp = cortex_m::register::msp::read() as usize;
        let top = sp - 64;
        let mut a = bottom;
        while a < top {
            // SAFETY: free RAM between the static data and the live stack.
            unsafe { write_volatile(a as *mut u32, PAINT) };
            a += 4;
        }
        (bottom, sp)
    }

    /// Bytes of stack used below `sp_at_paint` since painting.
    fn stack_used(bottom: usize, sp_at_paint: usize) -> usize {
        let mut a = bottom;
        // SAFETY: reads the painted region only.
        while a < sp_at_paint && unsafe { read_volatile(a as *const u32) } == PAINT {
            a += 4;
        }
        sp_at_paint - a
    }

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
        let (bottom, sp) = paint_stack();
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
        let stack =
            stack_used(bottom, sp) + (addr_of!(_stack_start_marker) as usize).saturating_sub(sp);
        let ok = match result {
            Ok(s) => {
                let addr = |s: &u8| s as *const u8 as usize;
                let (data, bss) = unsafe {
                    (
                        addr(&__edata) - addr(&__sdata),
                        addr(&__ebss) - addr(&__sbss),
                    )
                };
                let flash = unsafe { addr(&__sidata) } + data;
                let _ = write_motion(&mut out, &s);
                let _ = writeln!(
                    out,
                    "motion.budget unit=instructions per_trajectory={} ram_static={} stack_peak={} ram_total={} flash={} model_bytes={}",
                    s.counts * INSTRUCTIONS_PER_TICK / u64::from(s.requests.max(1)),
                    data + bss,
                    stack,
                    data + bss + stack,
                    flash,
                    MODEL_BYTES.len()
                );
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

    extern "C" {
        /// Top of the stack (end of RAM), from cortex-m-rt's linker script.
        #[link_name = "_stack_start"]
        static _stack_start_marker: u8;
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
                MODEL_BYTES.len()
            );
        }
        Err(e) => {
            eprintln!("motion: the shipped container did not load: {e:?}");
            std::process::exit(1);
        }
    }
}
