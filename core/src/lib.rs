//! # drivelm-core
//!
//! The allocation-free, panic-free core of DriveLM-RS, shared by the host tools and the
//! onboard (Cortex-M) motion module. It reads as the motion half of the GVQA pipeline:
//!
//! - [`geom`], [`trajectory`]: data in: ego-frame waypoints (nuScenes / UniAD convention);
//! - [`behavior`]: the behaviour stage B: speed and steering bins, the DriveLM sentence;
//! - [`tokenizer`]: the motion stage M's interface: RT-2 style trajectory tokens;
//! - [`collision`]: checks: oriented boxes (SAT) and UniAD's planning grid;
//! - [`metrics`]: metrics out: L2 / ADE / FDE / collision rates, mergeable;
//! - [`workload`]: a deterministic workload and digest proving bit-identical results on
//!   x86-64 and Cortex-M.
//!
//! Every fallible operation returns `Result`; nothing indexes out of bounds or divides by
//! zero on any input. All arithmetic is IEEE `f32`/`f64` without fused operations, and
//! transcendental functions come from `libm`, so outputs are bit-identical across targets.

#![no_std]
#![deny(missing_docs)]
#![deny(unsafe_code)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing,
        clippy::unreachable,
        clippy::todo,
        clippy::unimplemented
    )
)]

pub mod behavior;
mod bytes;
pub mod collision;
pub mod container;
pub mod geom;
pub mod metrics;
pub mod motion;
pub mod quant;
pub mod tokenizer;
pub mod trajectory;
pub mod workload;

pub use behavior::{Behavior, BehaviorThresholds, SpeedBin, SteerBin};
pub use geom::Vec2;
pub use tokenizer::TrajectoryTokenizer;
pub use trajectory::{Trajectory, HORIZON, STEP_SECONDS};
