//! Activation quantization to Q8_0 with AVX2, byte-identical to the scalar reference
//! (`q8_0::quantize_block`): the same f32 products, the same round-half-away-from-zero
//! (from the truncation, exact), the same saturation. Blocks with a NaN or an infinity, or
//! whose inverse scale overflows, take the scalar path.

use crate::quant::{f32_to_f16_bits, q8_0, BLOCK};
use core::arch::x86_64::*;

/// Quantizes `blocks` blocks of `x` into `out`.
///
/// # Safety
/// The CPU supports AVX2; `x` holds `32 * blocks` values and `out` `34 * blocks` bytes.
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn quantize_q8_0(x: &[f32], out: &mut [u8], blocks: usize) {
    let sign = _mm256_set1_ps(-0.0);
    let inf = _mm256_set1_ps(f32::INFINITY);
    let half = _mm256_set1_ps(0.5);
    let neg_half = _mm256_set1_ps(-0.5);
    let one = _mm256_set1_ps(1.0);
    let order = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
    for b in 0..blocks {
        let src = x.as_ptr().add(b * BLOCK);
        let dst = out.as_mut_ptr().add(b * q8_0::BLOCK_BYTES);
        let v = [
            _mm256_loadu_ps(src),
            _mm256_loadu_ps(src.add(8)),
            _mm256_loadu_ps(src.add(16)),
            _mm256_loadu_ps(src.add(24)),
        ];
        let a = v.map(|vi| _mm256_andnot_ps(sign, vi));
        let finite = a.iter().fold(0xFF, |m, ai| {
            m & _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(*ai, inf))
        });
        let m = _mm256_max_ps(_mm256_max_ps(a[0], a[1]), _mm256_max_ps(a[2], a[3]));
        let m4 = _mm_max_ps(_mm256_castps256_ps128(m), _mm256_extractf128_ps::<1>(m));
        let m2 = _mm_max_ps(m4, _mm_movehl_ps(m4, m4));
        let amax = _mm_cvtss_f32(_mm_max_ss(m2, _mm_movehdup_ps(m2)));
        let d = amax / 127.0;
        let id = if d != 0.0 { 1.0 / d } else { 0.0 };
        if finite != 0xFF || !id.is_finite() {
            let block: &[f32; BLOCK] = &*(src as *const [f32; BLOCK]);
            let bytes = q8_0::quantize_block(block);
            core::ptr::copy_nonoverlapping(bytes.as_ptr(), dst, q8_0::BLOCK_BYTES);
            continue;
        }
        let bits = f32_to_f16_bits(d).to_le_bytes();
        *dst = bits[0];
        *dst.add(1) = bits[1];
        let vid = _mm256_set1_ps(id);
        let q = v.map(|vi| {
            let p = _mm256_mul_ps(vi, vid);
            let t = _mm256_round_ps::<{ _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC }>(p);
            let frac = _mm256_sub_ps(p, t);
            let up = _mm256_and_ps(_mm256_cmp_ps::<_CMP_GE_OQ>(frac, half), one);
            let down = _mm256_and_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(frac, neg_half), one);
            _mm256_cvttps_epi32(_mm256_add_ps(t, _mm256_sub_ps(up, down)))
        });
        let packed = _mm256_packs_epi16(
            _mm256_packs_epi32(q[0], q[1]),
            _mm256_packs_epi32(q[2], q[3]),
        );
        _mm256_storeu_si256(
            dst.add(2) as *mut __m256i,
            _mm256_permutevar8x32_epi32(packed, order),
        );
    }
}
