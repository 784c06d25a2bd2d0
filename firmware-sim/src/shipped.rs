//! The shipped model as the module's binaries carry it: the Q4_0 container in flash, and
//! the arena sizes of its configuration, fixed at compile time.

use drivelm_core::motion::{arena, MotionConfig};

/// The arena's `f32` slots for the shipped configuration (256-bin axes).
pub const ARENA_F32: usize = arena::f32_len(&MotionConfig::DEFAULT, 256);
/// The arena's activation-quantization bytes for the shipped configuration.
pub const ARENA_BYTES: usize = arena::byte_len(&MotionConfig::DEFAULT);

/// Bytes 32-byte aligned in flash (the container's payload alignment).
#[repr(C, align(32))]
pub struct Aligned<const N: usize>(pub [u8; N]);

/// Size of the shipped container.
pub const MODEL_LEN: usize = include_bytes!("../../models/motion-q4_0.dlmc").len();

/// The shipped Q4_0 container.
pub static MODEL: Aligned<MODEL_LEN> = Aligned(*include_bytes!("../../models/motion-q4_0.dlmc"));
