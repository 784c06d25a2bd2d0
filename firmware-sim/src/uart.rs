//! UART0 of QEMU's `mps2-an386`: an ARM CMSDK APB UART at 0x4000_4000, polled. QEMU's model
//! holds one byte each way; it takes the next byte from its host side only once the guest
//! has read the last one, so nothing is lost as long as the guest polls and the host's side
//! of the line (a socket) buffers.

use core::ptr::{read_volatile, write_volatile};

/// Base address of UART0 (ARM's AN386 memory map).
const UART0: usize = 0x4000_4000;
/// Data register: reads the received byte, writes the byte to send.
const DATA: usize = 0x00;
/// State register: bit 0 transmit buffer full, bit 1 receive buffer full.
const STATE: usize = 0x04;
/// Control register: bit 0 transmit enable, bit 1 receive enable.
const CTRL: usize = 0x08;
/// Baud divider (clock / baud); QEMU wants at least 16.
const BAUDDIV: usize = 0x10;

const TX_FULL: u32 = 1 << 0;
const RX_FULL: u32 = 1 << 1;
const TX_ENABLE: u32 = 1 << 0;
const RX_ENABLE: u32 = 1 << 1;
/// The smallest divider the CMSDK UART accepts (QEMU ignores the baud rate otherwise).
const MIN_BAUDDIV: u32 = 16;

/// The polled UART.
pub struct Uart {
    base: usize,
}

impl Uart {
    /// UART0, enabled both ways.
    ///
    /// # Safety
    /// Only one `Uart` for UART0 may exist, and the board must be an mps2-an386.
    pub unsafe fn uart0() -> Uart {
        let u = Uart { base: UART0 };
        u.write_reg(BAUDDIV, MIN_BAUDDIV);
        u.write_reg(CTRL, TX_ENABLE | RX_ENABLE);
        u
    }

    fn read_reg(&self, offset: usize) -> u32 {
        // SAFETY: a register of the UART this value owns (see `uart0`).
        unsafe { read_volatile((self.base + offset) as *const u32) }
    }

    fn write_reg(&self, offset: usize, value: u32) {
        // SAFETY: as in `read_reg`.
        unsafe { write_volatile((self.base + offset) as *mut u32, value) }
    }

    /// The received byte, if one is waiting.
    pub fn try_read(&mut self) -> Option<u8> {
        if self.read_reg(STATE) & RX_FULL == 0 {
            return None;
        }
        Some((self.read_reg(DATA) & 0xFF) as u8)
    }

    /// Sends `bytes`, waiting for room before each.
    pub fn write_all(&mut self, bytes: &[u8]) {
        for b in bytes {
            while self.read_reg(STATE) & TX_FULL != 0 {}
            self.write_reg(DATA, u32::from(*b));
        }
    }
}
