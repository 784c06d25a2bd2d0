//! x86-64 fast paths, chosen at run time: AVX2 + FMA + F16C, and AVX-512 VNNI.
//!
//! Both compute the reference order exactly (see `reference`): lane `l` of a row collects
//! the exact integer sums of elements `4l .. 4l + 3` through one FMA per block. They differ
//! in how the integer sums are formed and in how many rows run side by side.

#![allow(unsafe_code)]
// The kernels index fixed-size arrays with loop counters bounded by their lengths, and
// slices whose lengths the safe callers checked (`matvec_unchecked` / `dot`): no index
// here depends on input values.
#![allow(clippy::indexing_slicing)]

mod avx2;
mod avx512;
mod packed_avx2;
mod packed_avx512;
mod quantize;

pub(crate) use packed_avx2::packed_matvec as packed_matvec_avx2;
pub(crate) use packed_avx512::packed_matvec as packed_matvec_avx512;

pub(crate) use quantize::quantize_q8_0;

use crate::quant::{f16, q8_0, DType};

cpufeatures::new!(avx2_fma, "avx2", "fma", "f16c");
cpufeatures::new!(
    avx512_vnni,
    "avx2",
    "avx512f",
    "avx512bw",
    "avx512vl",
    "avx512vnni",
    "fma",
    "f16c"
);

/// Whether this CPU runs the AVX2 kernels.
pub(crate) fn avx2_available() -> bool {
    avx2_fma::get()
}

/// Whether this CPU runs the AVX-512 VNNI kernels.
pub(crate) fn avx512_available() -> bool {
    avx512_vnni::get()
}

/// Most activation blocks prepared on the stack (2048 columns); wider inputs take the
/// row-at-a-time path.
pub(crate) const MAX_PREPARED_BLOCKS: usize = 64;

/// Calls `f::<N>(args)` with the smaller capacity `N` ([`SMALL_BLOCKS`] or
/// [`MAX_PREPARED_BLOCKS`]) that holds `blocks` blocks.
macro_rules! with_capacity {
    ($blocks:expr, $f:ident($($arg:expr),* $(,)?)) => {
        if $blocks <= $crate::quant::kernels::x86::SMALL_BLOCKS {
            $f::<{ $crate::quant::kernels::x86::SMALL_BLOCKS }>($($arg),*)
        } else {
            $f::<{ $crate::quant::kernels::x86::MAX_PREPARED_BLOCKS }>($($arg),*)
        }
    };
}
pub(crate) use with_capacity;

/// Room for the motion model's activations (up to 256 columns): the per-product state
/// (scales, lane sums, corrections) is cleared and copied for this many blocks, not for
/// [`MAX_PREPARED_BLOCKS`] (4.6 KB per product, a tenth of a small model's time).
pub(crate) const SMALL_BLOCKS: usize = 8;

/// Per-matvec facts about the quantized activation, computed once and shared by all rows:
/// the f32 scale of each block, the sums of its quants per lane (for the unsigned-offset
/// tricks), and whether any quant is -128 (which the sign trick cannot negate).
pub(crate) struct Prepared<const N: usize> {
    pub(crate) scales: [f32; N],
    pub(crate) lane_sums: [[i32; 8]; N],
    pub(crate) has_min: bool,
}

impl<const N: usize> Prepared<N> {
    /// Prepares `blocks` Q8_0 activation blocks (`blocks <= MAX_PREPARED_BLOCKS`).
    ///
    /// # Safety
    /// The CPU supports AVX2 and F16C; `x` holds `blocks` blocks.
    #[target_feature(enable = "avx2,f16c")]
    pub(crate) unsafe fn new(x: &[u8], blocks: usize) -> Self {
        use core::arch::x86_64::*;
        let mut p = Prepared {
            scales: [0.0; N],
            lane_sums: [[0; 8]; N],
            has_min: false,
        };
        let ones8 = _mm256_set1_epi8(1);
        let ones16 = _mm256_set1_epi16(1);
        let min = _mm256_set1_epi8(-128);
        let mut any_min = 0i32;
        for b in 0..blocks.min(N) {
            let px = x.as_ptr().add(b * q8_0::BLOCK_BYTES);
            p.scales[b] = f16::decode([*px, *px.add(1)]);
            let q = _mm256_loadu_si256(px.add(2) as *const __m256i);
            // Sums of four signed bytes: ones (unsigned) x q in pairs, then pairs of pairs.
            let sums = _mm256_madd_epi16(_mm256_maddubs_epi16(ones8, q), ones16);
            _mm256_storeu_si256(p.lane_sums[b].as_mut_ptr() as *mut __m256i, sums);
            any_min |= _mm256_movemask_epi8(_mm256_cmpeq_epi8(q, min));
        }
        p.has_min = any_min != 0;
        p
    }
}

/// `out[r] = row_r . x` for `rows` rows of `row_bytes` each, with the given kernel kind.
///
/// # Safety
/// The CPU supports the kernel (`avx2_available` / `avx512_available`); `w` holds
/// `rows` rows and `x` `blocks` Q8_0 blocks with `1 <= blocks <= MAX_PREPARED_BLOCKS`;
/// `out.len() >= rows`.
pub(crate) unsafe fn matvec(
    wide: bool,
    dtype: DType,
    w: &[u8],
    rows: usize,
    x: &[u8],
    blocks: usize,
    out: &mut [f32],
) {
    with_capacity!(blocks, matvec_within(wide, dtype, w, rows, x, blocks, out))
}

/// [`matvec`] with the activation prepared into room for `N` blocks.
///
/// # Safety
/// As [`matvec`], with `blocks <= N`.
unsafe fn matvec_within<const N: usize>(
    wide: bool,
    dtype: DType,
    w: &[u8],
    rows: usize,
    x: &[u8],
    blocks: usize,
    out: &mut [f32],
) {
    let prep = Prepared::<N>::new(x, blocks);
    match (wide, dtype) {
        (true, DType::Q4_0) => avx512::matvec_q4_0(w, rows, x, blocks, &prep, out),
        (true, _) => avx512::matvec_q8_0(w, rows, x, blocks, &prep, out),
        (false, DType::Q4_0) => avx2::matvec_q4_0(w, rows, x, blocks, &prep, out),
        (false, _) => avx2::matvec_q8_0(w, rows, x, blocks, &prep, out),
    }
}

pub(crate) use avx2::{dot_q4_0, dot_q8_0};

/// The canonical lane sum of eight rows at once: a transpose puts lane `k` of every row in
/// vector `c[k]`, then the reference's additions run vertically, so each row gets exactly
/// `((l0 + l4) + (l2 + l6)) + ((l1 + l5) + (l3 + l7))`. Row `i`'s result is in lane `i`.
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) unsafe fn hsum8(a: &[core::arch::x86_64::__m256; 8]) -> core::arch::x86_64::__m256 {
    use core::arch::x86_64::*;
    let t0 = _mm256_unpacklo_ps(a[0], a[1]);
    let t1 = _mm256_unpackhi_ps(a[0], a[1]);
    let t2 = _mm256_unpacklo_ps(a[2], a[3]);
    let t3 = _mm256_unpackhi_ps(a[2], a[3]);
    let t4 = _mm256_unpacklo_ps(a[4], a[5]);
    let t5 = _mm256_unpackhi_ps(a[4], a[5]);
    let t6 = _mm256_unpacklo_ps(a[6], a[7]);
    let t7 = _mm256_unpackhi_ps(a[6], a[7]);
    let u0 = _mm256_shuffle_ps::<0x44>(t0, t2);
    let u1 = _mm256_shuffle_ps::<0xEE>(t0, t2);
    let u2 = _mm256_shuffle_ps::<0x44>(t1, t3);
    let u3 = _mm256_shuffle_ps::<0xEE>(t1, t3);
    let u4 = _mm256_shuffle_ps::<0x44>(t4, t6);
    let u5 = _mm256_shuffle_ps::<0xEE>(t4, t6);
    let u6 = _mm256_shuffle_ps::<0x44>(t5, t7);
    let u7 = _mm256_shuffle_ps::<0xEE>(t5, t7);
    let c0 = _mm256_permute2f128_ps::<0x20>(u0, u4);
    let c1 = _mm256_permute2f128_ps::<0x20>(u1, u5);
    let c2 = _mm256_permute2f128_ps::<0x20>(u2, u6);
    let c3 = _mm256_permute2f128_ps::<0x20>(u3, u7);
    let c4 = _mm256_permute2f128_ps::<0x31>(u0, u4);
    let c5 = _mm256_permute2f128_ps::<0x31>(u1, u5);
    let c6 = _mm256_permute2f128_ps::<0x31>(u2, u6);
    let c7 = _mm256_permute2f128_ps::<0x31>(u3, u7);
    _mm256_add_ps(
        _mm256_add_ps(_mm256_add_ps(c0, c4), _mm256_add_ps(c2, c6)),
        _mm256_add_ps(_mm256_add_ps(c1, c5), _mm256_add_ps(c3, c7)),
    )
}

/// Stores the results of rows `r .. r + 8` that exist.
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) unsafe fn store_rows(
    sums: core::arch::x86_64::__m256,
    r: usize,
    rows: usize,
    out: &mut [f32],
) {
    let mut v = [0.0f32; 8];
    core::arch::x86_64::_mm256_storeu_ps(v.as_mut_ptr(), sums);
    for (i, x) in v.iter().enumerate() {
        if r + i < rows {
            if let Some(o) = out.get_mut(r + i) {
                *o = *x;
            }
        }
    }
}
