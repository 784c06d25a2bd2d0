//! AVX-512 VNNI product of a packed matrix (layout in `quant::packed`): one 512-bit vector
//! holds lane `l` of sixteen rows, so a single `vpdpbusd` forms sixteen rows' exact lane
//! sums, one conversion and one FMA update sixteen lane accumulators, and the final lane
//! sum is eight vertical additions in the reference order. Two row groups share each
//! activation broadcast, which halves the loads per product.

use super::Prepared;
use super::MAX_PREPARED_BLOCKS;
use crate::quant::packed::{offset_shift, GROUP_BLOCK_BYTES, GROUP_ROWS, LANES};
use crate::quant::{q8_0, DType};
use core::arch::x86_64::*;

/// Byte offset of the weights in a group record (after the sixteen f32 scales).
const WEIGHTS: usize = GROUP_ROWS * 4;

/// One product's inputs, shared by its row groups.
struct Job<'a> {
    w: *const u8,
    rows: usize,
    x: *const u8,
    blocks: usize,
    prep: &'a Prepared,
    /// Per block and lane, the integer sum's starting value.
    starts: [[i32; LANES]; MAX_PREPARED_BLOCKS],
}

/// Rows `g0 * 16 ..` of `G` consecutive groups.
#[target_feature(enable = "avx2,avx512f,avx512bw,avx512vl,avx512vnni,fma,f16c")]
#[inline]
unsafe fn groups<const G: usize>(job: &Job, g0: usize, out: &mut [f32]) {
    let Job {
        w,
        rows,
        x,
        blocks,
        prep,
        ..
    } = *job;
    let mut acc = [[_mm512_setzero_ps(); LANES]; G];
    for (b, starts) in job.starts.iter().enumerate().take(blocks) {
        let xb = x.add(b * q8_0::BLOCK_BYTES + 2);
        let dx = _mm512_set1_ps(prep.scales[b]);
        let rec: [*const u8; G] =
            core::array::from_fn(|g| w.add(((g0 + g) * blocks + b) * GROUP_BLOCK_BYTES));
        let dv: [__m512; G] =
            core::array::from_fn(|g| _mm512_mul_ps(_mm512_loadu_ps(rec[g] as *const f32), dx));
        for l in 0..LANES {
            let xl = _mm512_set1_epi32(core::ptr::read_unaligned(xb.add(4 * l) as *const i32));
            let st = _mm512_set1_epi32(starts[l]);
            for g in 0..G {
                let u = _mm512_loadu_si512(rec[g].add(WEIGHTS + l * 64) as *const __m512i);
                let s = _mm512_cvtepi32_ps(_mm512_dpbusd_epi32(st, u, xl));
                acc[g][l] = _mm512_fmadd_ps(dv[g], s, acc[g][l]);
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
    let prep = Prepared::new(x, blocks);
    // The sums start at -(offset x the activation's lane sums), which removes the offset
    // that made the weights unsigned; every partial sum stays exact.
    let shift = _mm_cvtsi32_si128(offset_shift(dtype) as i32);
    let mut starts = [[0i32; LANES]; MAX_PREPARED_BLOCKS];
    for (st, sums) in starts.iter_mut().zip(prep.lane_sums.iter()).take(blocks) {
        let v = _mm256_loadu_si256(sums.as_ptr() as *const __m256i);
        let neg = _mm256_sub_epi32(_mm256_setzero_si256(), _mm256_sll_epi32(v, shift));
        _mm256_storeu_si256(st.as_mut_ptr() as *mut __m256i, neg);
    }
    let job = Job {
        w: w.as_ptr(),
        rows,
        x: x.as_ptr(),
        blocks,
        prep: &prep,
        starts,
    };
    let n_groups = rows.div_ceil(GROUP_ROWS);
    let mut g = 0;
    while g + 2 <= n_groups {
        groups::<2>(&job, g, out);
        g += 2;
    }
    if g < n_groups {
        groups::<1>(&job, g, out);
    }
}
