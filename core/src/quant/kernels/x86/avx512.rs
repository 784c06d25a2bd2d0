//! AVX-512 VNNI kernels (used at 256-bit width, where three ports execute them):
//! `vpdpbusd` forms the four-product lane sums of one row's block directly, eight rows run
//! side by side, and each row's block scale reaches its FMA as an embedded broadcast from
//! memory. Weights enter as unsigned bytes (Q8_0 as w + 128, Q4_0 as its nibbles); the
//! offset is removed by starting the sum at -(offset x the activation's lane sums), so
//! every integer sum is exact for every byte value.

use super::Prepared;
use crate::quant::{q4_0, q8_0};
use core::arch::x86_64::*;

/// Rows processed side by side.
const ROWS: usize = 8;

/// One row's 32 weight values of a block as unsigned bytes: Q8_0 as w + 128 (the sign bit
/// flipped), Q4_0 as its nibbles in element order (low nibbles are elements 0..15).
#[target_feature(enable = "avx2,avx512f,avx512bw,avx512vl")]
#[inline]
unsafe fn load_unsigned<const Q4: bool>(p: *const u8) -> __m256i {
    if Q4 {
        // The 16 packed bytes in both halves, the high half shifted down a nibble.
        let both = _mm256_broadcastsi128_si256(_mm_loadu_si128(p.add(2) as *const __m128i));
        let shifted = _mm256_srlv_epi64(both, _mm256_setr_epi64x(0, 0, 4, 4));
        _mm256_and_si256(shifted, _mm256_set1_epi8(0x0F))
    } else {
        _mm256_xor_si256(
            _mm256_loadu_si256(p.add(2) as *const __m256i),
            _mm256_set1_epi8(-128),
        )
    }
}

/// The matrix-vector product for either weight type. `SHIFT` is the offset's power of two
/// (Q8_0: 128 = 2^7, Q4_0: 8 = 2^3). Rows beyond the last are clamped to it (their results
/// are dropped), so every pass runs the full eight-row body.
#[target_feature(enable = "avx2,avx512f,avx512bw,avx512vl,avx512vnni,fma,f16c")]
unsafe fn run<const Q4: bool, const SHIFT: i32, const N: usize>(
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
            let sums = _mm256_loadu_si256(prep.lane_sums[b].as_ptr() as *const __m256i);
            let start = _mm256_sub_epi32(_mm256_setzero_si256(), _mm256_slli_epi32::<SHIFT>(sums));
            // The eight rows' scales of block b, converted together, times the activation's.
            let h = |i: usize| i16::from_le_bytes([*row_ptr[i].add(off), *row_ptr[i].add(off + 1)]);
            let hv = _mm_setr_epi16(h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7));
            let dv = _mm256_mul_ps(_mm256_cvtph_ps(hv), _mm256_set1_ps(prep.scales[b]));
            _mm256_storeu_ps(d.as_mut_ptr(), dv);
            for (i, a) in acc.iter_mut().enumerate() {
                let u = load_unsigned::<Q4>(row_ptr[i].add(off));
                let s = _mm256_cvtepi32_ps(_mm256_dpbusd_epi32(start, u, xq));
                *a = _mm256_fmadd_ps(_mm256_set1_ps(d[i]), s, *a);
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
#[target_feature(enable = "avx2,avx512f,avx512bw,avx512vl,avx512vnni,fma,f16c")]
pub(crate) unsafe fn matvec_q8_0<const N: usize>(
    w: &[u8],
    rows: usize,
    x: &[u8],
    blocks: usize,
    prep: &Prepared<N>,
    out: &mut [f32],
) {
    run::<false, 7, N>(w, rows, x, blocks, prep, out)
}

/// Q4_0 matrix x prepared Q8_0 activation.
///
/// # Safety
/// See `super::matvec`.
#[target_feature(enable = "avx2,avx512f,avx512bw,avx512vl,avx512vnni,fma,f16c")]
pub(crate) unsafe fn matvec_q4_0<const N: usize>(
    w: &[u8],
    rows: usize,
    x: &[u8],
    blocks: usize,
    prep: &Prepared<N>,
    out: &mut [f32],
) {
    run::<true, 3, N>(w, rows, x, blocks, prep, out)
}
