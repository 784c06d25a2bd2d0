//! Activations quantized to Q8_0 blocks before a quantized dot product, as ggml and candle
//! do (`quantize_row_q8_0` on the input row).

use super::kernels::{dot_unchecked, Kernel};
use super::{q4_0, q8_0, DType, QuantError, BLOCK};

/// A vector quantized to Q8_0 by [`quantize_activation`], borrowed from caller memory.
///
/// Only this module builds one, which guarantees every quant lies in [-127, 127]: the fast
/// kernels rely on it (the x86 sign trick cannot negate -128).
#[derive(Clone, Copy, Debug)]
pub struct QuantizedActivation<'a> {
    bytes: &'a [u8],
    blocks: usize,
}

impl<'a> QuantizedActivation<'a> {
    /// The Q8_0 bytes (34 per block).
    pub fn bytes(&self) -> &'a [u8] {
        self.bytes
    }

    /// Number of blocks.
    pub fn blocks(&self) -> usize {
        self.blocks
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        self.blocks * BLOCK
    }

    /// True for an empty vector.
    pub fn is_empty(&self) -> bool {
        self.blocks == 0
    }

    /// Dot product of one quantized weight row (`Q8_0` or `Q4_0` bytes, as many blocks as
    /// this activation) with this activation, on `kernel` (the reference when `kernel`
    /// cannot run here).
    pub fn dot(&self, kernel: Kernel, dtype: DType, weights: &[u8]) -> Result<f32, QuantError> {
        let per_block = match dtype {
            DType::Q8_0 => q8_0::BLOCK_BYTES,
            DType::Q4_0 => q4_0::BLOCK_BYTES,
            other => return Err(QuantError::Unsupported(other)),
        };
        super::expect_len(weights.len(), self.blocks * per_block)?;
        Ok(dot_unchecked(
            kernel.usable(),
            dtype,
            weights,
            self.bytes,
            self.blocks,
        ))
    }
}

/// Bytes of scratch memory [`quantize_activation`] needs for `values` values.
pub const fn activation_bytes(values: usize) -> usize {
    values / BLOCK * q8_0::BLOCK_BYTES
}

/// Quantizes `x` (a whole number of blocks) into `scratch`, which must hold at least
/// [`activation_bytes`]`(x.len())` bytes.
pub fn quantize_activation<'a>(
    x: &[f32],
    scratch: &'a mut [u8],
) -> Result<QuantizedActivation<'a>, QuantError> {
    let blocks = super::blocks_of(x.len())?;
    let need = blocks * q8_0::BLOCK_BYTES;
    let found = scratch.len();
    let buf = scratch.get_mut(..need).ok_or(QuantError::Length {
        expected: need,
        found,
    })?;
    super::kernels::quantize_activation_into(x, buf)?;
    Ok(QuantizedActivation { bytes: buf, blocks })
}
