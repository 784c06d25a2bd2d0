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
//! - [`quant`]: ggml Q8_0 / Q4_0 blocks and the quantized matrix-vector kernels (a portable
//!   reference, AVX2 / AVX-512 on x86-64, the DSP extension on Cortex-M);
//! - [`container`]: the model container, a quantized model as it sits in flash;
//! - [`motion`]: the onboard motion stage: the transformer run from a container, greedy
//!   decoding in the trajectory grammar, and the guard;
//! - `link` (feature `link`): the host <-> module protocol, postcard messages in COBS frames
//!   with a CRC, and a decoder that resynchronises on untrusted bytes;
//! - `workload` (feature `workload`): seeded workloads and digests proving bit-identical
//!   results on x86-64 and Cortex-M; test fixtures, so production builds leave it out.
//!
//! Planning one request with the shipped Q4_0 model (what the firmware does per request):
//!
//! ```
//! use drivelm_core::container::Container;
//! use drivelm_core::motion::{Arena, MotionModel, MotionPlanner, MotionRequest};
//!
//! # fn main() -> Result<(), Box<dyn core::error::Error>> {
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/motion-q4_0.dlmc");
//! let bytes = std::fs::read(path)?;
//! let planner = MotionPlanner::new(MotionModel::from_container(&Container::parse(&bytes)?)?);
//! // The arena: every buffer the model needs, allocated by the caller (statics on a device).
//! let (f32_len, byte_len) = planner.model().arena_len();
//! let (mut f, mut b) = (vec![0.0f32; f32_len], vec![0u8; byte_len]);
//! // Behaviour bins (speed 2 "normal speed", steering 2 "going straight"), 8 m/s, route
//! // command 0, no agents around.
//! let request = MotionRequest::from_raw(Some((2, 2)), Some(8.0), 0, &[])?;
//! let plan = planner.plan(&request, &mut Arena::new(&mut f, &mut b))?;
//! assert_eq!(plan.trajectory.points().len(), drivelm_core::HORIZON);
//! println!("{:?} -> {:?}", plan.behavior, plan.trajectory.points());
//! # Ok(())
//! # }
//! ```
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
#[cfg(feature = "link")]
pub mod link;
pub mod metrics;
pub mod motion;
pub mod quant;
pub mod tokenizer;
pub mod trajectory;
#[cfg(feature = "workload")]
pub mod workload;

pub use behavior::{Behavior, BehaviorThresholds, SpeedBin, SteerBin};
pub use geom::Vec2;
pub use tokenizer::TrajectoryTokenizer;
pub use trajectory::{Trajectory, HORIZON, STEP_SECONDS};
