//! The onboard module of DriveLM-RS.
//!
//! The same code runs on two targets:
//! - Cortex-M4F firmware for QEMU's `mps2-an386` board (`thumbv7em-none-eabihf`), with
//!   SysTick for instruction counts and semihosting for output and exit status;
//! - the host-simulated target: the same binaries built for the workstation, with a
//!   wall clock instead of SysTick.
//!
//! Both print the same report lines, so their digests can be compared with `diff`, and both
//! serve the link protocol (`drivelm_core::link`) with the same [`module`] logic: the
//! `serve` binary, over UART0 on the device and over stdin/stdout or a Unix socket on the
//! host.

#![no_std]
#![deny(missing_docs)]

pub mod module;
pub mod report;
pub mod shipped;

/// The snapshot files of the binaries' outputs (host only: tests read and write them).
#[cfg(not(target_os = "none"))]
pub mod snapshot;

#[cfg(target_os = "none")]
pub mod device;
#[cfg(target_os = "none")]
pub mod uart;
