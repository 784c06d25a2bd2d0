//! Q8_0: blocks of 32 values stored as an f16 scale `d` (little-endian) followed by 32
//! signed bytes; value = q x d. Quantization follows ggml's reference `quantize_row_q8_0`
//! (as candle-core implements it): d = max|x| / 127, q = round(x / d), halves away from 0.

use super::block::{Block, BlockQ8_0};
use super::{f16, QuantError, BLOCK};

/// Bytes per block: 2 (f16 scale) + 32.
pub const BLOCK_BYTES: usize = core::mem::size_of::<BlockQ8_0>();

/// Quantizes one block of 32 values.
pub fn quantize_block(x: &[f32; BLOCK]) -> [u8; BLOCK_BYTES] {
    let amax = abs_max(x);
    let d = amax / 127.0;
    // The inverse comes from the f32 scale, not from its f16 rounding (as ggml does).
    let id = if d != 0.0 { 1.0 / d } else { 0.0 };
    let mut out = BlockQ8_0 {
        d: f16::encode(d),
        qs: [0; BLOCK],
    };
    for (q, v) in out.qs.iter_mut().zip(x.iter()) {
        *q = round_to_i8(*v * id);
    }
    bytemuck::cast(out)
}

/// `roundf(p) as i8`: round half away from zero (C's `roundf`, Rust's `f32::round`), then
/// the saturating cast (NaN to 0). Computed from the truncation, which is exact: for
/// |p| < 2^23 both `t` and `p - t` are exact, and above that `p` is already an integer.
/// About three times cheaper than a software `roundf` on targets without a rounding
/// instruction (a test checks equality with `libm::roundf` on every class of input).
#[inline]
pub(crate) fn round_to_i8(p: f32) -> i8 {
    let t = p as i32; // truncation toward zero; saturates; NaN gives 0
    let frac = p - t as f32;
    let r = if frac >= 0.5 {
        t.saturating_add(1)
    } else if frac <= -0.5 {
        t.saturating_sub(1)
    } else {
        t
    };
    r.clamp(-128, 127) as i8
}

/// `max |x|` over a block, NaNs ignored (as `f32::max` does), starting from 0. Eight
/// independent partial maxima instead of one chain: `max` is exact and, ignoring NaN,
/// order-independent, so the result is the sequential fold's while the loop vectorises.
pub(crate) fn abs_max(x: &[f32; BLOCK]) -> f32 {
    // `if a > m` is `f32::max` on these values (NaN compares false and is ignored; +0 and
    // -0 cannot arise from `abs`), and it compiles to a compare and a conditional move on
    // targets without a float max instruction (Cortex-M4), instead of a libm call.
    let mut part = [0.0f32; 8];
    for chunk in x.chunks_exact(8) {
        for (p, v) in part.iter_mut().zip(chunk) {
            let a = v.abs();
            if a > *p {
                *p = a;
            }
        }
    }
    let mut m = 0.0f32;
    for p in part {
        if p > m {
            m = p;
        }
    }
    m
}

/// The scale of a block.
pub fn scale(block: &[u8; BLOCK_BYTES]) -> f32 {
    typed(block).scale()
}

/// Dequantizes one block.
pub fn dequantize_block(block: &[u8; BLOCK_BYTES]) -> [f32; BLOCK] {
    let b = typed(block);
    let d = b.scale();
    b.qs.map(|q| f32::from(q) * d)
}

/// The bytes of a block as the block (same size, byte alignment: a free cast).
fn typed(block: &[u8; BLOCK_BYTES]) -> &BlockQ8_0 {
    bytemuck::cast_ref(block)
}

/// Quantizes `x` (a whole number of blocks) into `out` (34 bytes per block).
pub fn quantize_into(x: &[f32], out: &mut [u8]) -> Result<(), QuantError> {
    super::quantize_blocks(x, out, quantize_block)
}

/// Dequantizes `bytes` (34 per block) into `out` (32 values per block).
pub fn dequantize_into(bytes: &[u8], out: &mut [f32]) -> Result<(), QuantError> {
    super::dequantize_blocks(bytes, out, dequantize_block)
}
