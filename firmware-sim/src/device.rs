//! Cortex-M specifics: SysTick as an instruction counter under QEMU, and calibration.

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::SYST;
use drivelm_core::workload::Clock;

/// SysTick reload: the full 24-bit range, so the counter runs through 2^24 values.
const RELOAD: u32 = 0x00FF_FFFF;

/// QEMU's mps2-an386 clocks SysTick (processor clock source) at SYSCLK = 25 MHz of virtual
/// time; with `-icount shift=0` each instruction advances virtual time by 1 ns, so one tick
/// is 40 instructions. [`calibrate`] checks this on every run.
pub const INSTRUCTIONS_PER_TICK: u64 = 40;

/// SysTick extended to 64 bits in software: each reading adds the ticks elapsed since the
/// previous one, modulo 2^24. Readings must come at least once per 2^24 ticks (0.67 s of
/// virtual time, 671 million instructions), which every measured stage does by far.
pub struct SysTickClock {
    _syst: SYST,
    last: u32,
    total: u64,
}

impl SysTickClock {
    /// Starts SysTick on the processor clock with the longest period.
    pub fn start(mut syst: SYST) -> Self {
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(RELOAD);
        syst.clear_current();
        syst.enable_counter();
        SysTickClock {
            _syst: syst,
            last: SYST::get_current(),
            total: 0,
        }
    }
}

impl Clock for SysTickClock {
    fn now(&mut self) -> u64 {
        let current = SYST::get_current();
        // The counter counts down: elapsed = previous - current, wrapping at 2^24.
        let elapsed = self.last.wrapping_sub(current) & RELOAD;
        self.last = current;
        self.total += u64::from(elapsed);
        self.total
    }
}

/// Runs a loop of exactly `2 * iterations` instructions (`subs` + `bne`) and returns the
/// ticks it took: the check that [`INSTRUCTIONS_PER_TICK`] holds on this QEMU.
pub fn calibrate(clock: &mut SysTickClock, iterations: u32) -> u64 {
    let start = clock.now();
    // SAFETY: a register-only countdown loop; touches no memory.
    unsafe {
        core::arch::asm!(
            "2:",
            "subs {n}, {n}, #1",
            "bne 2b",
            n = inout(reg) iterations => _,
            options(nomem, nostack),
        );
    }
    clock.now() - start
}
