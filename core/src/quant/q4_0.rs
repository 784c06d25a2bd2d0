//! Q4_0: blocks of 32 values stored as an f16 scale `d` followed by 16 bytes of nibbles:
//! byte j holds element j in its low nibble and element j + 16 in its high nibble;
//! value = (nibble - 8) x d. Quantization follows ggml's reference `quantize_row_q4_0`:
//! d = (the element of largest magnitude, with its sign) / -8, q = min(15, trunc(x / d + 8.5)).

use super::block::{Block, BlockQ4_0};
use super::{f16, QuantError, BLOCK};

/// Bytes per block: 2 (f16 scale) + 16.
pub const BLOCK_BYTES: usize = core::mem::size_of::<BlockQ4_0>();

/// Quantizes one block of 32 values.
pub fn quantize_block(x: &[f32; BLOCK]) -> [u8; BLOCK_BYTES] {
    // The signed value of largest magnitude; the first one wins a tie (strict comparison).
    let mut amax = 0.0f32;
    let mut max = 0.0f32;
    for v in x {
        if amax < v.abs() {
            amax = v.abs();
            max = *v;
        }
    }
    let d = max / -8.0;
    let id = if d != 0.0 { 1.0 / d } else { 0.0 };
    let mut out = BlockQ4_0 {
        d: f16::encode(d),
        qs: [0; BLOCK / 2],
    };
    let (lo, hi) = x.split_at(BLOCK / 2);
    for ((q, a), b) in out.qs.iter_mut().zip(lo).zip(hi) {
        // `as u8` truncates toward zero and saturates (negative and NaN give 0), then the
        // top is clamped to 15: round half up into [0, 15], as ggml.
        let q0 = ((*a * id + 8.5) as u8).min(15);
        let q1 = ((*b * id + 8.5) as u8).min(15);
        *q = q0 | (q1 << 4);
    }
    bytemuck::cast(out)
}

/// The scale of a block.
pub fn scale(block: &[u8; BLOCK_BYTES]) -> f32 {
    typed(block).scale()
}

/// The 32 signed quants (nibble - 8) of a block, in element order.
pub fn quants(block: &[u8; BLOCK_BYTES]) -> [i8; BLOCK] {
    typed(block).quants()
}

/// Dequantizes one block.
pub fn dequantize_block(block: &[u8; BLOCK_BYTES]) -> [f32; BLOCK] {
    let b = typed(block);
    let d = b.scale();
    b.quants().map(|q| f32::from(q) * d)
}

/// The bytes of a block as the block (same size, byte alignment: a free cast).
fn typed(block: &[u8; BLOCK_BYTES]) -> &BlockQ4_0 {
    bytemuck::cast_ref(block)
}

/// Quantizes `x` (a whole number of blocks) into `out` (18 bytes per block).
pub fn quantize_into(x: &[f32], out: &mut [u8]) -> Result<(), QuantError> {
    super::quantize_blocks(x, out, quantize_block)
}

/// Dequantizes `bytes` (18 per block) into `out` (32 values per block).
pub fn dequantize_into(bytes: &[u8], out: &mut [f32]) -> Result<(), QuantError> {
    super::dequantize_blocks(bytes, out, dequantize_block)
}
