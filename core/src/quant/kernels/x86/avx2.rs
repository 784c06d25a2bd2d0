//! AVX2 + FMA + F16C kernels.
//!
//! The single-row dot products sign-extend to 16 bits (`vpmaddwd`), exact for every byte
//! value. The matrix-vector products run four rows side by side to hide the FMA latency and
//! use `vpmaddubsw`: for Q8_0 with the sign trick (|w| unsigned, x carrying w's sign), exact
//! unless an activation quant is -128 (then the exact row path runs); for Q4_0 with the
//! unsigned nibbles and the correction -8 x (sum of the lane's activation quants).

use super::super::reference::LANES;
use super::Prepared;
use crate::quant::{q4_0, q8_0};
use core::arch::x86_64::*;

/// The eight i32 lane sums of one block, in the physical order
/// `[L0, L1, L4, L5 | L2, L3, L6, L7]` that `vphaddd` leaves them in.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn lane_sums(w: __m256i, x: __m256i) -> __m256i {
    let w_lo = _mm256_cvtepi8_epi16(_mm256_castsi256_si128(w));
    let w_hi = _mm256_cvtepi8_epi16(_mm256_extracti128_si256::<1>(w));
    let x_lo = _mm256_cvtepi8_epi16(_mm256_castsi256_si128(x));
    let x_hi = _mm256_cvtepi8_epi16(_mm256_extracti128_si256::<1>(x));
    let p_lo = _mm256_madd_epi16(w_lo, x_lo); // pair sums of elements 0..15
    let p_hi = _mm256_madd_epi16(w_hi, x_hi); // pair sums of elements 16..31
    _mm256_hadd_epi32(p_lo, p_hi)
}

/// Combines the lanes in the reference order from the physical order of [`lane_sums`].
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn finish(acc: __m256) -> f32 {
    let mut p = [0.0f32; LANES];
    _mm256_storeu_ps(p.as_mut_ptr(), acc);
    let l = [p[0], p[1], p[4], p[5], p[2], p[3], p[6], p[7]];
    super::super::reference::hsum(&l)
}

/// The f16 scale at `p`, by the F16C instruction (exact, like the software conversion).
#[target_feature(enable = "f16c")]
#[inline]
unsafe fn scale(p: *const u8) -> f32 {
    _mm_cvtss_f32(_mm_cvtph_ps(_mm_cvtsi32_si128(i32::from(
        u16::from_le_bytes([*p, *p.add(1)]),
    ))))
}

/// Q8_0 x Q8_0 over `blocks` blocks.
///
/// # Safety
/// The CPU supports AVX2 and FMA; `w` and `x` hold `blocks` Q8_0 blocks.
#[target_feature(enable = "avx2,fma,f16c")]
pub(crate) unsafe fn dot_q8_0(w: &[u8], x: &[u8], blocks: usize) -> f32 {
    let mut acc = _mm256_setzero_ps();
    let (mut pw, mut px) = (w.as_ptr(), x.as_ptr());
    for _ in 0..blocks {
        let d = _mm256_set1_ps(scale(pw) * scale(px));
        let wq = _mm256_loadu_si256(pw.add(2) as *const __m256i);
        let xq = _mm256_loadu_si256(px.add(2) as *const __m256i);
        let s = _mm256_cvtepi32_ps(lane_sums(wq, xq));
        acc = _mm256_fmadd_ps(d, s, acc);
        pw = pw.add(q8_0::BLOCK_BYTES);
        px = px.add(q8_0::BLOCK_BYTES);
    }
    finish(acc)
}

/// Q4_0 x Q8_0 over `blocks` blocks.
///
/// # Safety
/// The CPU supports AVX2 and FMA; `w` holds `blocks` Q4_0 blocks and `x` as many Q8_0.
#[target_feature(enable = "avx2,fma,f16c")]
pub(crate) unsafe fn dot_q4_0(w: &[u8], x: &[u8], blocks: usize) -> f32 {
    let mut acc = _mm256_setzero_ps();
    let mask = _mm_set1_epi8(0x0F);
    let eight = _mm256_set1_epi8(8);
    let (mut pw, mut px) = (w.as_ptr(), x.as_ptr());
    for _ in 0..blocks {
        let d = _mm256_set1_ps(scale(pw) * scale(px));
        let packed = _mm_loadu_si128(pw.add(2) as *const __m128i);
        let lo = _mm_and_si128(packed, mask); // elements 0..15
        let hi = _mm_and_si128(_mm_srli_epi16::<4>(packed), mask); // elements 16..31
        let wq = _mm256_sub_epi8(_mm256_set_m128i(hi, lo), eight);
        let xq = _mm256_loadu_si256(px.add(2) as *const __m256i);
        let s = _mm256_cvtepi32_ps(lane_sums(wq, xq));
        acc = _mm256_fmadd_ps(d, s, acc);
        pw = pw.add(q4_0::BLOCK_BYTES);
        px = px.add(q8_0::BLOCK_BYTES);
    }
    finish(acc)
}

/// Rows processed side by side.
const ROWS: usize = 8;

/// The eight canonical lane sums of one Q8_0 block by the sign trick (exact when no
/// activation quant is -128).
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn q8_lanes(w: __m256i, x: __m256i) -> __m256i {
    let ax = _mm256_sign_epi8(w, w); // |w|; -128 stays 0x80 = 128 unsigned
    let sy = _mm256_sign_epi8(x, w); // x carrying the sign of w
    _mm256_madd_epi16(_mm256_maddubs_epi16(ax, sy), _mm256_set1_epi16(1))
}

/// The multi-row driver for either weight type: eight rows per pass (the last row repeated
/// past the end, its copies dropped).
#[target_feature(enable = "avx2,fma,f16c")]
unsafe fn run<const Q4: bool, const N: usize>(
    w: &[u8],
    rows: usize,
    x: &[u8],
    blocks: usize,
    prep: &Prepared<N>,
    out: &mut [f32],
) {
    let block_bytes = if Q4 {
        q4_0::BLOCK_BYTES
    } else {
        q8_0::BLOCK_BYTES
    };
    let row_bytes = blocks * block_bytes;
    let base = w.as_ptr();
    let mask = _mm_set1_epi8(0x0F);
    let ones = _mm256_set1_epi16(1);
    let mut d = [0.0f32; ROWS];
    let mut r = 0;
    while r < rows {
        let row_ptr: [*const u8; ROWS] =
            core::array::from_fn(|i| base.add((r + i).min(rows - 1) * row_bytes));
        let mut acc = [_mm256_setzero_ps(); ROWS];
        for b in 0..blocks {
            let off = b * block_bytes;
            let xq =
                _mm256_loadu_si256(x.as_ptr().add(b * q8_0::BLOCK_BYTES + 2) as *const __m256i);
            let h = |i: usize| i16::from_le_bytes([*row_ptr[i].add(off), *row_ptr[i].add(off + 1)]);
            let hv = _mm_setr_epi16(h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7));
            _mm256_storeu_ps(
                d.as_mut_ptr(),
                _mm256_mul_ps(_mm256_cvtph_ps(hv), _mm256_set1_ps(prep.scales[b])),
            );
            // Q4_0: 8 x (sum of the lane's activation quants), subtracted from the unsigned
            // nibble products: sum((n - 8) x) = sum(n x) - 8 sum(x).
            let corr = _mm256_slli_epi32::<3>(_mm256_loadu_si256(
                prep.lane_sums[b].as_ptr() as *const __m256i
            ));
            for (i, a) in acc.iter_mut().enumerate() {
                let pw = row_ptr[i].add(off);
                let sums = if Q4 {
                    let packed = _mm_loadu_si128(pw.add(2) as *const __m128i);
                    let lo = _mm_and_si128(packed, mask);
                    let hi = _mm_and_si128(_mm_srli_epi16::<4>(packed), mask);
                    let u = _mm256_set_m128i(hi, lo);
                    _mm256_sub_epi32(_mm256_madd_epi16(_mm256_maddubs_epi16(u, xq), ones), corr)
                } else {
                    q8_lanes(_mm256_loadu_si256(pw.add(2) as *const __m256i), xq)
                };
                *a = _mm256_fmadd_ps(_mm256_set1_ps(d[i]), _mm256_cvtepi32_ps(sums), *a);
            }
        }
        super::store_rows(super::hsum8(&acc), r, rows, out);
        r += ROWS;
    }
}

/// Q8_0 matrix x prepared Q8_0 activation.
///
/// # Safety
/// See `super::matvec`.
#[target_feature(enable = "avx2,fma,f16c")]
pub(crate) unsafe fn matvec_q8_0<const N: usize>(
    w: &[u8],
    rows: usize,
    x: &[u8],
    blocks: usize,
    prep: &Prepared<N>,
    out: &mut [f32],
) {
    if prep.has_min {
        let row_bytes = blocks * q8_0::BLOCK_BYTES;
        for (r, o) in out.iter_mut().enumerate().take(rows) {
            *o = dot_q8_0(&w[r * row_bytes..(r + 1) * row_bytes], x, blocks);
        }
        return;
    }
    run::<false, N>(w, rows, x, blocks, prep, out)
}

/// Q4_0 matrix x prepared Q8_0 activation.
///
/// # Safety
/// See `super::matvec`.
#[target_feature(enable = "avx2,fma,f16c")]
pub(crate) unsafe fn matvec_q4_0<const N: usize>(
    w: &[u8],
    rows: usize,
    x: &[u8],
    blocks: usize,
    prep: &Prepared<N>,
    out: &mut [f32],
) {
    run::<true, N>(w, rows, x, blocks, prep, out)
}
