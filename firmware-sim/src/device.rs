//! Cortex-M specifics: SysTick as an instruction counter under QEMU, calibration, and the
//! memory the image uses (static RAM and flash from the linker's symbols, the stack's
//! high-water mark by painting).

use core::ptr::{addr_of, read_volatile, write_volatile};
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

extern "C" {
    static __sdata: u8;
    static __edata: u8;
    static __sbss: u8;
    static __ebss: u8;
    static __sidata: u8;
    static __sheap: u8;
    /// Top of the stack (end of RAM), from cortex-m-rt's linker script.
    #[link_name = "_stack_start"]
    static STACK_START: u8;
}

fn addr(s: &u8) -> usize {
    s as *const u8 as usize
}

/// Static RAM (data + bss) and flash (code, read-only data and the data's initial values),
/// bytes.
pub fn image_sizes() -> (usize, usize) {
    // SAFETY: only the addresses of the linker's symbols are taken.
    let (data, bss, flash) = unsafe {
        (
            addr(&*addr_of!(__edata)) - addr(&*addr_of!(__sdata)),
            addr(&*addr_of!(__ebss)) - addr(&*addr_of!(__sbss)),
            addr(&*addr_of!(__sidata)),
        )
    };
    (data + bss, flash + data)
}

/// The pattern painted over free stack.
const PAINT: u32 = 0xA5A5_A5A5;

/// The stack's high-water mark: free stack painted once, then scanned for the deepest
/// overwritten word.
pub struct StackProbe {
    bottom: usize,
    sp: usize,
}

impl StackProbe {
    /// Paints the free stack, from the end of static data up to just below the current
    /// stack pointer.
    pub fn paint() -> StackProbe {
        // SAFETY: the address of a linker symbol.
        let bottom = (unsafe { addr(&*addr_of!(__sheap)) } + 3) & !3;
        let sp = cortex_m::register::msp::read() as usize;
        let top = sp - 64;
        let mut a = bottom;
        while a < top {
            // SAFETY: free RAM between the static data and the live stack.
            unsafe { write_volatile(a as *mut u32, PAINT) };
            a += 4;
        }
        StackProbe { bottom, sp }
    }

    /// Bytes of stack used so far: below the painting point, and above it up to the top.
    pub fn used(&self) -> usize {
        let mut a = self.bottom;
        // SAFETY: reads the painted region only.
        while a < self.sp && unsafe { read_volatile(a as *const u32) } == PAINT {
            a += 4;
        }
        // SAFETY: the address of a linker symbol.
        let above = unsafe { addr(&*addr_of!(STACK_START)) }.saturating_sub(self.sp);
        self.sp - a + above
    }
}
