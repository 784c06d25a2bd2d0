//! AVX-512 VNNI product of a packed matrix (layout in `quant::packed`): one 512-bit vector
//! holds lane `l` of sixteen rows, so a single `vpdpbusd` forms sixteen rows' exact lane
//! sums, one subtraction and one FMA update sixteen lane accumulators, and the final lane
//! sum is eight vertical additions in the reference order. Two row groups run per pass.

use super::super::reference::LANES;
use crate::quant::layout::{offset_shift, GROUP_BLOCK_BYTES, GROUP_ROWS};
use crate::quant::{q8_0, DType};
use core::arch::x86_64::*;

/// Byte offset of the weights in a group record (after the sixteen f32 scales).
const WEIGHTS: usize = GROUP_ROWS * 4;

/// The integer sums start at the bits of 1.5 x 2^23, so that a finished raw sum `t` reads
/// as the float `1.5 x 2^23 + t` (exact for |t| < 2^22; four products of an unsigned byte
/// and a signed one stay below 2^17), and one float subtraction of `1.5 x 2^23 + c` yields
/// the exact `t - c`: conversion and offset correction in one instruction.
const MAGIC: i32 = 0x4B40_0000;
/// [`MAGIC`] as a float.
const MAGIC_F: f32 = 12_582_912.0;

/// One product's inputs, with per activation block what every pass needs: the f32 scale,
/// and per lane the float [`MAGIC`] + offset x the lane's activation sum, which one
/// subtraction removes from a finished sum (the offset made the weights unsigned).
struct Job<const N: usize> {
    w: *const u8,
    /// The activation's Q8_0 blocks.
    x: *const u8,
    rows: usize,
    blocks: usize,
    scales: [f32; N],
    corrections: [[f32; LANES]; N],
}

/// Row groups per pass.
const PASS: usize = 2;

/// Rows `g0 * 16 ..` of `G` (at most [`PASS`]) consecutive groups.
#[target_feature(enable = "avx2,avx512f,avx512bw,avx512vl,avx512vnni,fma,f16c")]
#[inline]
unsafe fn groups<const G: usize, const N: usize>(job: &Job<N>, g0: usize, out: &mut [f32]) {
    let Job {
        w, x, rows, blocks, ..
    } = *job;
    let magic = _mm512_set1_epi32(MAGIC);
    let mut acc = [[_mm512_setzero_ps(); LANES]; G];
    for b in 0..blocks {
        let xb = x.add(b * q8_0::BLOCK_BYTES + 2);
        let dx = _mm512_set1_ps(job.scales[b]);
        let rec: [*const u8; G] =
            core::array::from_fn(|g| w.add(((g0 + g) * blocks + b) * GROUP_BLOCK_BYTES));
        let dv: [__m512; G] =
            core::array::from_fn(|g| _mm512_mul_ps(_mm512_loadu_ps(rec[g] as *const f32), dx));
        for (l, c) in job.corrections[b].iter().enumerate() {
            let xl = _mm512_set1_epi32(core::ptr::read_unaligned(xb.add(4 * l) as *const i32));
            let c = _mm512_set1_ps(*c);
            for (g, a) in acc.iter_mut().enumerate() {
                let u = _mm512_loadu_si512(rec[g].add(WEIGHTS + l * 64) as *const __m512i);
                let v = _mm512_castsi512_ps(_mm512_dpbusd_epi32(magic, u, xl));
                a[l] = _mm512_fmadd_ps(dv[g], _mm512_sub_ps(v, c), a[l]);
            }
        }
    }
    for (g, a) in acc.iter().enumerate() {
        let sum = _mm512_add_ps(
            _mm512_add_ps(_mm512_add_ps(a[0], a[4]), _mm512_add_ps(a[2], a[6])),
            _mm512_add_ps(_mm512_add_ps(a[1], a[5]), _mm512_add_ps(a[3], a[7])),
        );
        let r0 = (g0 + g) * GROUP_ROWS;
        let n = rows.saturating_sub(r0).min(GROUP_ROWS);
        if n > 0 {
            let mask: __mmask16 = if n == GROUP_ROWS {
                0xFFFF
            } else {
                (1u16 << n) - 1
            };
            _mm512_mask_storeu_ps(out.as_mut_ptr().add(r0), mask, sum);
        }
    }
}

/// `out[r] = row_r . x` for a packed matrix of `rows` rows.
///
/// # Safety
/// The CPU supports AVX-512 VNNI (and AVX2, FMA, F16C); `w` holds the packed records of
/// `ceil(rows / 16)` groups x `blocks` blocks; `x` holds `blocks` Q8_0 blocks with
/// `1 <= blocks <= MAX_PREPARED_BLOCKS`; `out.len() >= rows`.
#[target_feature(enable = "avx2,avx512f,avx512bw,avx512vl,avx512vnni,fma,f16c")]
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
#[target_feature(enable = "avx2,avx512f,avx512bw,avx512vl,avx512vnni,fma,f16c")]
unsafe fn within<const N: usize>(
    dtype: DType,
    w: &[u8],
    rows: usize,
    x: &[u8],
    blocks: usize,
    out: &mut [f32],
) {
    let mut job = Job {
        w: w.as_ptr(),
        x: x.as_ptr(),
        rows,
        blocks,
        scales: [0.0; N],
        corrections: [[0.0; LANES]; N],
    };
    let shift = _mm_cvtsi32_si128(offset_shift(dtype) as i32);
    let ones8 = _mm256_set1_epi8(1);
    let ones16 = _mm256_set1_epi16(1);
    let magic = _mm256_set1_ps(MAGIC_F);
    let prepared = job.scales.iter_mut().zip(job.corrections.iter_mut());
    for (b, (scale, corr)) in prepared.enumerate().take(blocks) {
        let xp = x.as_ptr().add(b * q8_0::BLOCK_BYTES);
        *scale = _mm_cvtss_f32(_mm_cvtph_ps(_mm_cvtsi32_si128(i32::from(
            core::ptr::read_unaligned(xp as *const u16),
        ))));
        let xq = _mm256_loadu_si256(xp.add(2) as *const __m256i);
        let sums = _mm256_madd_epi16(_mm256_maddubs_epi16(ones8, xq), ones16);
        let c = _mm256_add_ps(magic, _mm256_cvtepi32_ps(_mm256_sll_epi32(sums, shift)));
        _mm256_storeu_ps(corr.as_mut_ptr(), c);
    }
    let job = &job;
    let n_groups = rows.div_ceil(GROUP_ROWS);
    let mut g = 0;
    while g + PASS <= n_groups {
        groups::<PASS, N>(job, g, out);
        g += PASS;
    }
    if g < n_groups {
        groups::<1, N>(job, g, out);
    }
}
