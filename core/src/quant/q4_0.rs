//! Q4_0: blocks of 32 values stored as an f16 scale `d` followed by 16 bytes of nibbles:
//! byte j holds element j in its low nibble and element j + 16 in its high nibble;
//! value = (nibble - 8) x d. Quantization follows ggml's reference `quantize_row_q4_0`:
//! d = (the element of largest magnitude, with its sign) / -8, q = min(15, trunc(x / d + 8.5)).

use super::f16::{f16_bits_to_f32, f32_to_f16_bits};
use super::{QuantError, BLOCK};

/// Bytes per block: 2 (f16 scale) + 16.
pub const BLOCK_BYTES: usize = 2 + BLOCK / 2;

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
    let mut out = [0u8; BLOCK_BYTES];
    let [d0, d1] = f32_to_f16_bits(d).to_le_bytes();
    out[0] = d0;
    out[1] = d1;
    let (lo, hi) = x.split_at(BLOCK / 2);
    for ((q, a), b) in out.iter_mut().skip(2).zip(lo).zip(hi) {
        // `as u8` truncates toward zero and saturates (negative and NaN give 0), then the
        // top is clamped to 15: round half up into [0, 15], as ggml.
        let q0 = ((*a * id + 8.5) as u8).min(15);
        let q1 = ((*b * id + 8.5) as u8).min(15);
        *q = q0 | (q1 << 4);
    }
    out
}

/// The scale of a block.
pub fn scale(block: &[u8; BLOCK_BYTES]) -> f32 {
    f16_bits_to_f32(u16::from_le_bytes([block[0], block[1]]))
}

/// The 32 signed quants (nibble - 8) of a block, in element order.
pub fn quants(block: &[u8; BLOCK_BYTES]) -> [i8; BLOCK] {
    let mut out = [0i8; BLOCK];
    let (lo, hi) = out.split_at_mut(BLOCK / 2);
    for ((l, h), b) in lo.iter_mut().zip(hi.iter_mut()).zip(block.iter().skip(2)) {
        *l = (b & 0x0F) as i8 - 8;
        *h = (b >> 4) as i8 - 8;
    }
    out
}

/// Dequantizes one block.
pub fn dequantize_block(block: &[u8; BLOCK_BYTES]) -> [f32; BLOCK] {
    let d = scale(block);
    quants(block).map(|q| f32::from(q) * d)
}

/// Quantizes `x` (a whole number of blocks) into `out` (18 bytes per block).
pub fn quantize_into(x: &[f32], out: &mut [u8]) -> Result<(), QuantError> {
    super::quantize_blocks(x, out, quantize_block)
}

/// Dequantizes `bytes` (18 per block) into `out` (32 values per block).
pub fn dequantize_into(bytes: &[u8], out: &mut [f32]) -> Result<(), QuantError> {
    super::dequantize_blocks(bytes, out, dequantize_block)
}
