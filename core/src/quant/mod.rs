//! Quantized tensors, bit-compatible with ggml / GGUF (and therefore with candle-core):
//! Q8_0 and Q4_0 blocks of 32 values with an f16 scale, plus F16 and F32.
//!
//! - [`block`]: the blocks as byte-aligned `#[repr(C)]` types, read in place;
//! - [`f16`]: the one f16 encode / decode of scales and F16 tensors;
//! - [`q8_0`], [`q4_0`]: block layouts, quantization by the ggml reference rules,
//!   dequantization;
//! - [`activation`]: activations quantized to Q8_0 blocks, as ggml does before a quantized
//!   dot product;
//! - [`kernels`]: Q8_0 x Q8_0 and Q4_0 x Q8_0 dot products: a portable reference and fast
//!   paths (x86-64 AVX2 + FMA, Cortex-M4/M7 DSP + FPv4) that give the same bits;
//! - [`matrix`]: zero-copy matrix views and matrix-vector products;
//! - [`packed`]: matrices repacked once for wide SIMD, with the same products.

pub mod activation;
pub mod block;
mod dtype;
pub mod f16;
pub mod kernels;
mod layout;
pub mod matrix;
pub mod packed;
pub mod q4_0;
pub mod q8_0;

pub use activation::{quantize_activation, QuantizedActivation};
pub use block::{Block, BlockQ4_0, BlockQ8_0};
pub use dtype::DType;
pub use f16::{f16_bits_to_f32, f32_to_f16_bits};
pub use kernels::{Kernel, KernelPinError};
pub use matrix::{MatrixView, VectorView};
pub use packed::PackedMatrix;

/// Values per quantization block.
pub const BLOCK: usize = 32;

/// Why quantized data or a product was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum QuantError {
    /// A length is not a whole number of blocks.
    NotBlockAligned {
        /// The offending length (values).
        len: usize,
    },
    /// A buffer has the wrong size.
    Length {
        /// Size required.
        expected: usize,
        /// Size given.
        found: usize,
    },
    /// The operation does not support this data type.
    Unsupported(DType),
    /// Dimensions overflow `usize` or are zero.
    BadShape,
}

impl core::error::Error for QuantError {}

impl core::fmt::Display for QuantError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            QuantError::NotBlockAligned { len } => {
                write!(f, "{len} values are not a whole number of 32-value blocks")
            }
            QuantError::Length { expected, found } => {
                write!(f, "buffer holds {found} entries, {expected} required")
            }
            QuantError::Unsupported(d) => write!(f, "operation not supported for {}", d.name()),
            QuantError::BadShape => f.write_str("shape is empty or too large"),
        }
    }
}

/// Checks that `len` values form whole blocks and returns the block count.
pub(crate) fn blocks_of(len: usize) -> Result<usize, QuantError> {
    if len.is_multiple_of(BLOCK) {
        Ok(len / BLOCK)
    } else {
        Err(QuantError::NotBlockAligned { len })
    }
}

/// Checks a buffer length.
pub(crate) fn expect_len(found: usize, expected: usize) -> Result<(), QuantError> {
    if found == expected {
        Ok(())
    } else {
        Err(QuantError::Length { expected, found })
    }
}

/// Quantizes `x` (a whole number of blocks) into `out`, `N` bytes per block, with the
/// block rule `f` of one format.
pub(crate) fn quantize_blocks<const N: usize>(
    x: &[f32],
    out: &mut [u8],
    f: fn(&[f32; BLOCK]) -> [u8; N],
) -> Result<(), QuantError> {
    let blocks = blocks_of(x.len())?;
    expect_len(out.len(), blocks * N)?;
    for (src, dst) in x.chunks_exact(BLOCK).zip(out.chunks_exact_mut(N)) {
        if let (Ok(src), Ok(dst)) = (
            <&[f32; BLOCK]>::try_from(src),
            <&mut [u8; N]>::try_from(dst),
        ) {
            *dst = f(src);
        }
    }
    Ok(())
}

/// Dequantizes `bytes` (`N` per block) into `out` (32 values per block) with the block
/// rule `f` of one format.
pub(crate) fn dequantize_blocks<const N: usize>(
    bytes: &[u8],
    out: &mut [f32],
    f: fn(&[u8; N]) -> [f32; BLOCK],
) -> Result<(), QuantError> {
    if !bytes.len().is_multiple_of(N) {
        return Err(QuantError::Length {
            expected: bytes.len() / N * N,
            found: bytes.len(),
        });
    }
    expect_len(out.len(), bytes.len() / N * BLOCK)?;
    for (src, dst) in bytes.chunks_exact(N).zip(out.chunks_exact_mut(BLOCK)) {
        if let (Ok(src), Ok(dst)) = (
            <&[u8; N]>::try_from(src),
            <&mut [f32; BLOCK]>::try_from(dst),
        ) {
            *dst = f(src);
        }
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests;
