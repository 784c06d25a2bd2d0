//! The host's side of the onboard link: a client that talks to a motion module (the
//! Cortex-M firmware under QEMU, the host-simulated target, or any byte stream that speaks
//! `drivelm_core::link`), with a time budget per request and a braking fallback when the
//! module does not deliver.
//!
//! - [`client`]: the client, its fallbacks and their counts;
//! - [`spawn`]: starting a module (the simulated target, or the firmware under QEMU).

pub mod client;
pub mod spawn;

pub use client::{fallback_trajectory, Fallback, LinkCounts, ModuleClient};
