//! AVX2 + FMA product of a packed matrix (layout in `quant::packed`), for x86-64 hosts
//! without AVX-512: a 256-bit vector holds lane `l` of eight rows (half a row group), so
//! one `vpmaddubsw` + `vpmaddwd` pair forms eight rows' exact lane sums, one FMA updates
//! eight lane accumulators, and the row results are eight vertical additions in the
//! reference order. The sixteen block scales of a group are read as two vectors, where
//! the row-major kernel gathers each row's f16 scale on its own.
//!
//! `vpmaddubsw` multiplies unsigned by signed bytes into saturating 16-bit pairs:
//! - Q4_0 weights are stored as their nibbles (0..15): pairs stay below 2 x 15 x 128, and
//!   the offset 8 comes out exactly as 8 x (the lane's activation sum) in 32-bit integers;
//! - Q8_0 weights are stored as `w + 128`, whose products could saturate, so the kernel
//!   flips them back to `w` and uses the sign trick (|w| times x carrying w's sign, pairs
//!   below 2 x 128 x 127). That is exact unless an activation quant is -128 (it has no
//!   negation), and such an activation takes the portable packed loop instead: quantized
//!   activations never hold -128 (|q| <= 127 by construction), only raw ones can.

use super::super::reference::{self, LANES};
use crate::quant::layout::{offset_shift, GROUP_BLOCK_BYTES, GROUP_ROWS};
use crate::quant::{q8_0, DType};
use core::arch::x86_64::*;

/// Byte offset of the weights in a group record (after the sixteen f32 scales).
const WEIGHTS: usize = GROUP_ROWS * 4;
/// Rows in one 256-bit vector of a lane: half a group.
const HALF: usize = GROUP_ROWS / 2;
/// Bytes of one lane of a whole group (16 rows x 4 weights); a half starts `HALF x 4` in.
const LANE_BYTES: usize = GROUP_ROWS * 4;

/// One product's inputs, with per activation block what every half group needs: the f32
/// scale, and per lane the integer correction the weights' offset needs (Q4_0 only).
struct Job<const N: usize> {
    w: *const u8,
    x: *const u8,
    rows: usize,
    blocks: usize,
    scales: [f32; N],
    corrections: [[i32; LANES]; N],
}

/// The eight exact lane sums of `HALF` rows for lane `l` of block `b`.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn lane_sums<const Q4: bool>(u: __m256i, xl: __m256i, correction: i32) -> __m256i {
    let ones = _mm256_set1_epi16(1);
    if Q4 {
        let pairs = _mm256_maddubs_epi16(u, xl);
        _mm256_sub_epi32(
            _mm256_madd_epi16(pairs, ones),
            _mm256_set1_epi32(correction),
        )
    } else {
        let w = _mm256_xor_si256(u, _mm256_set1_epi8(-128));
        let pairs = _mm256_maddubs_epi16(_mm256_sign_epi8(w, w), _mm256_sign_epi8(xl, w));
        _mm256_madd_epi16(pairs, ones)
    }
}

/// Rows `h x 8 .. h x 8 + 8` (half `h` of the matrix's row halves).
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn half<const Q4: bool, const N: usize>(job: &Job<N>, h: usize, out: &mut [f32]) {
    let (g, side) = (h / 2, h % 2);
    let mut acc = [_mm256_setzero_ps(); LANES];
    for b in 0..job.blocks {
        let rec = job.w.add((g * job.blocks + b) * GROUP_BLOCK_BYTES);
        let xb = job.x.add(b * q8_0::BLOCK_BYTES + 2);
        let dw = _mm256_loadu_ps(rec.add(side * HALF * 4) as *const f32);
        let d = _mm256_mul_ps(dw, _mm256_set1_ps(job.scales[b]));
        for (l, (a, c)) in acc.iter_mut().zip(job.corrections[b]).enumerate() {
            let xl = _mm256_set1_epi32(core::ptr::read_unaligned(xb.add(4 * l) as *const i32));
            let at = WEIGHTS + l * LANE_BYTES + side * HALF * 4;
            let u = _mm256_loadu_si256(rec.add(at) as *const __m256i);
            let s = lane_sums::<Q4>(u, xl, c);
            *a = _mm256_fmadd_ps(d, _mm256_cvtepi32_ps(s), *a);
        }
    }
    let sum = _mm256_add_ps(
        _mm256_add_ps(_mm256_add_ps(acc[0], acc[4]), _mm256_add_ps(acc[2], acc[6])),
        _mm256_add_ps(_mm256_add_ps(acc[1], acc[5]), _mm256_add_ps(acc[3], acc[7])),
    );
    super::store_rows(sum, h * HALF, job.rows, out);
}

/// `out[r] = row_r . x` for a packed matrix of `rows` rows.
///
/// # Safety
/// The CPU supports AVX2, FMA and F16C; `w` holds the packed records of `ceil(rows / 16)`
/// groups x `blocks` blocks; `x` holds `blocks` Q8_0 blocks with
/// `1 <= blocks <= MAX_PREPARED_BLOCKS`; `out.len() >= rows`.
#[target_feature(enable = "avx2,fma,f16c")]
pub(crate) unsafe fn packed_matvec(
    dtype: DType,
    w: &[u8],
    rows: usize,
    x: &[u8],
    blocks: usize,
    out: &mut [f32],
) {
    super::with_capacity!(blocks, within(dtype, w, rows, x, blocks, out))
}

/// [`packed_matvec`] with room for `N` blocks of per-block state.
///
/// # Safety
/// As [`packed_matvec`], with `blocks <= N`.
#[target_feature(enable = "avx2,fma,f16c")]
unsafe fn within<const N: usize>(
    dtype: DType,
    w: &[u8],
    rows: usize,
    x: &[u8],
    blocks: usize,
    out: &mut [f32],
) {
    let prep = super::Prepared::<N>::new(x, blocks);
    let q4 = dtype == DType::Q4_0;
    if !q4 && prep.has_min {
        reference::packed_matvec(dtype, w, rows, x, blocks, out);
        return;
    }
    let shift = offset_shift(dtype);
    let mut job = Job {
        w: w.as_ptr(),
        x: x.as_ptr(),
        rows,
        blocks,
        scales: prep.scales,
        corrections: [[0; LANES]; N],
    };
    if q4 {
        for (c, sums) in job.corrections.iter_mut().zip(&prep.lane_sums).take(blocks) {
            for (c, s) in c.iter_mut().zip(sums) {
                // |8 x sum| <= 8 x 4 x 128: no overflow.
                *c = s << shift;
            }
        }
    }
    let halves = rows.div_ceil(HALF);
    for h in 0..halves {
        if q4 {
            half::<true, N>(&job, h, out);
        } else {
            half::<false, N>(&job, h, out);
        }
    }
}
