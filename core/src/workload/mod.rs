//! Deterministic workloads over the core, and digests of all their outputs.
//!
//! The same seed yields the same inputs on every target (integer PRNG, `f32` arithmetic and
//! `libm`), and a digest is a CRC-32 over the bytes of every intermediate result. The
//! Cortex-M test firmware and host tests both run them; equal digests prove bit-identical
//! behaviour of the core on both. Timings are taken through [`Clock`] and never digested.
//!
//! - [`foundation`]: trajectories, behaviour, tokens, collisions, metrics;
//! - [`kernels`]: quantization and quantized matrix-vector products;
//! - [`motion`]: planning requests through a model container and the guard.

pub mod foundation;
pub mod kernels;
pub mod motion;

pub use foundation::{
    generate_case, run_workload, Scratch, Stage, WorkloadCase, WorkloadSummary,
    MAX_WORKLOAD_AGENTS, REFERENCE_CASES, REFERENCE_SEED,
};

use rand_core::{Rng, SeedableRng};
use rand_pcg::Pcg32;

/// The CRC of digests: the containers' (CRC-32/ISO-HDLC).
pub use crate::container::CRC32;

/// The counter of timings (see `motion::stages`).
pub use crate::motion::stages::{Clock, NoClock};

/// The generator of a seed.
pub fn generator(seed: u64) -> Pcg32 {
    Pcg32::seed_from_u64(seed)
}

/// Uniform `f32` in `[lo, hi)` from 24 random bits (exact and portable).
pub(crate) fn uniform(rng: &mut Pcg32, lo: f32, hi: f32) -> f32 {
    let unit = (rng.next_u32() >> 8) as f32 / 16_777_216.0;
    lo + (hi - lo) * unit
}

/// Uniform integer in `0..n` (Lemire's multiply-shift).
pub(crate) fn below(rng: &mut Pcg32, n: u32) -> u32 {
    ((u64::from(rng.next_u32()) * u64::from(n)) >> 32) as u32
}
