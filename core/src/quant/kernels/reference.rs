//! The portable reference kernels: the definition every fast path must reproduce bit for
//! bit.
//!
//! Accumulation order (candle-core's x86 kernel, so that results agree with candle's
//! QMatMul; ggml's scalar loop uses one accumulator per row instead): eight f32 lanes,
//! lane `l` collecting elements `4l .. 4l + 3` of every block. Per block,
//! `d = d_w x d_x` (one f32 product), the lane's exact integer sum `s` of 4 products, then
//! `lane = fma(d, s, lane)` (one rounding). The row result is
//! `((l0 + l4) + (l2 + l6)) + ((l1 + l5) + (l3 + l7))`. Integer sums are exact and FMA is
//! correctly rounded everywhere, so any implementation of this order gives identical bits.

use crate::quant::block::leading_scale;
use crate::quant::layout::{offset_shift, GROUP_BLOCK_BYTES, GROUP_ROWS};
use crate::quant::{q4_0, q8_0, DType, BLOCK};

/// Lanes per block.
pub(crate) const LANES: usize = 8;

/// The canonical horizontal sum of the eight lanes.
pub(crate) fn hsum(l: &[f32; LANES]) -> f32 {
    ((l[0] + l[4]) + (l[2] + l[6])) + ((l[1] + l[5]) + (l[3] + l[7]))
}

/// Adds one block's contribution to the lanes, given its signed weight quants.
fn accumulate(lanes: &mut [f32; LANES], d: f32, wq: &[i8; BLOCK], xq: &[u8]) {
    for (lane, (w4, x4)) in lanes
        .iter_mut()
        .zip(wq.chunks_exact(4).zip(xq.chunks_exact(4)))
    {
        let s: i32 = w4
            .iter()
            .zip(x4)
            .map(|(w, x)| i32::from(*w) * i32::from(*x as i8))
            .sum();
        // |s| <= 4 x 128 x 127 < 2^24: the conversion is exact.
        *lane = libm::fmaf(d, s as f32, *lane);
    }
}

/// Q8_0 weights x Q8_0 activation, both `blocks` blocks long (lengths checked by callers).
pub(crate) fn dot_q8_0(w: &[u8], x: &[u8]) -> f32 {
    let mut lanes = [0.0f32; LANES];
    for (wb, xb) in w
        .chunks_exact(q8_0::BLOCK_BYTES)
        .zip(x.chunks_exact(q8_0::BLOCK_BYTES))
    {
        let d = leading_scale(wb) * leading_scale(xb);
        let mut wq = [0i8; BLOCK];
        for (q, b) in wq.iter_mut().zip(wb.iter().skip(2)) {
            *q = *b as i8;
        }
        accumulate(&mut lanes, d, &wq, xb.get(2..).unwrap_or(&[]));
    }
    hsum(&lanes)
}

/// Q4_0 weights x Q8_0 activation.
pub(crate) fn dot_q4_0(w: &[u8], x: &[u8]) -> f32 {
    let mut lanes = [0.0f32; LANES];
    for (wb, xb) in w
        .chunks_exact(q4_0::BLOCK_BYTES)
        .zip(x.chunks_exact(q8_0::BLOCK_BYTES))
    {
        let d = leading_scale(wb) * leading_scale(xb);
        let Ok(block) = <&[u8; q4_0::BLOCK_BYTES]>::try_from(wb) else {
            continue;
        };
        accumulate(
            &mut lanes,
            d,
            &q4_0::quants(block),
            xb.get(2..).unwrap_or(&[]),
        );
    }
    hsum(&lanes)
}

/// The portable packed product: the reference order, read from the packed layout.
pub(crate) fn packed_matvec(
    dtype: DType,
    w: &[u8],
    rows: usize,
    x: &[u8],
    blocks: usize,
    out: &mut [f32],
) {
    let offset = 1i32 << offset_shift(dtype);
    for (r, o) in out.iter_mut().enumerate().take(rows) {
        let (g, i) = (r / GROUP_ROWS, r % GROUP_ROWS);
        let mut lanes = [0.0f32; LANES];
        for b in 0..blocks {
            let Some(rec) = w.get((g * blocks + b) * GROUP_BLOCK_BYTES..) else {
                return;
            };
            let xb = x.get(b * q8_0::BLOCK_BYTES..).unwrap_or(&[]);
            let dx = leading_scale(xb);
            let dw = crate::bytes::f32_le(rec, i * 4).unwrap_or(0.0);
            let d = dw * dx;
            for (l, lane) in lanes.iter_mut().enumerate() {
                let at = GROUP_ROWS * 4 + (l * GROUP_ROWS + i) * 4;
                let mut s = 0i32;
                for k in 0..4 {
                    let u = i32::from(rec.get(at + k).copied().unwrap_or(0));
                    let xv = i32::from(xb.get(2 + 4 * l + k).copied().unwrap_or(0) as i8);
                    s += (u - offset) * xv;
                }
                // Exact: |s| < 2^24, as in the reference.
                *lane = libm::fmaf(d, s as f32, *lane);
            }
        }
        *o = hsum(&lanes);
    }
}
