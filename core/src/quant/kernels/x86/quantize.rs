//! Activation quantization to Q8_0 with AVX2, byte-identical to the scalar reference
//! (`q8_0::quantize_block`): the same f32 products, the same round-half-away-from-zero
//! (from the truncation, exact), the same saturation. Blocks with a NaN or an infinity, or
//! whose inverse scale overflows, take the scalar path.

use crate::quant::{q8_0, BLOCK};
use core::arch::x86_64::*;

/// Quantizes `blocks` blocks of `x` into `out`.
///
/// # Safety
/// The CPU supports AVX2; `x` holds `32 * blocks` values and `out` `34 * blocks` bytes.
#[target_feature(enable = "avx2,f16c")]
pub(crate) unsafe fn quantize_q8_0(x: &[f32], out: &mut [u8], blocks: usize) {
    let mut b = 0;
    while b < blocks {
        let n = (blocks - b).min(CHUNK);
        chunk(
            x.as_ptr().add(b * BLOCK),
            out.as_mut_ptr().add(b * q8_0::BLOCK_BYTES),
            n,
        );
        b += n;
    }
}

/// The largest float below one half. For every float `0 <= p < 2^22`, `trunc(p +
/// BELOW_HALF)` is `p` rounded half away from zero: ties reach the next integer, and
/// nothing below a tie does (where `p + 0.5` would round `0.5 - 2^-25` up to 1). Checked
/// for every float in [0, 128] by a test.
pub(crate) const BELOW_HALF: f32 = 0.499_999_97;

/// Blocks whose scales are computed together.
const CHUNK: usize = 8;

/// The absolute values of one block's 32 values.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn abs_block(src: *const f32) -> [__m256; 4] {
    let sign = _mm256_set1_ps(-0.0);
    core::array::from_fn(|i| _mm256_andnot_ps(sign, _mm256_loadu_ps(src.add(8 * i))))
}

/// Quantizes `n <= CHUNK` blocks: their maxima first, then the scales of all `n` by one
/// vector division each (the same IEEE quotients as the scalar `amax / 127` and `1 / d`)
/// and one F16C conversion (the IEEE round-to-nearest-even `f32_to_f16_bits` makes), then
/// the quants block by block.
#[target_feature(enable = "avx2,f16c")]
unsafe fn chunk(src: *const f32, dst: *mut u8, n: usize) {
    let inf = _mm256_set1_ps(f32::INFINITY);
    let mut amax = [0.0f32; CHUNK];
    let mut finite = [false; CHUNK];
    for k in 0..n {
        // For non-negative floats the bit patterns order as the values do, and infinity
        // and NaN lie above every finite one: one integer maximum gives both the block
        // maximum and whether the block is finite.
        let a = abs_block(src.add(k * BLOCK)).map(|v| _mm256_castps_si256(v));
        let m = _mm256_max_epi32(_mm256_max_epi32(a[0], a[1]), _mm256_max_epi32(a[2], a[3]));
        let m4 = _mm_max_epi32(_mm256_castsi256_si128(m), _mm256_extracti128_si256::<1>(m));
        let m2 = _mm_max_epi32(m4, _mm_shuffle_epi32::<0x4E>(m4));
        let bits = _mm_cvtsi128_si32(_mm_max_epi32(m2, _mm_shuffle_epi32::<0xB1>(m2)));
        amax[k] = f32::from_bits(bits as u32);
        finite[k] = bits < 0x7F80_0000;
    }
    let d = _mm256_div_ps(_mm256_loadu_ps(amax.as_ptr()), _mm256_set1_ps(127.0));
    let nonzero = _mm256_cmp_ps::<_CMP_NEQ_UQ>(d, _mm256_setzero_ps());
    let id = _mm256_and_ps(_mm256_div_ps(_mm256_set1_ps(1.0), d), nonzero);
    let id_finite = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(
        _mm256_andnot_ps(_mm256_set1_ps(-0.0), id),
        inf,
    ));
    let mut ids = [0.0f32; CHUNK];
    _mm256_storeu_ps(ids.as_mut_ptr(), id);
    let mut bits = [0u16; CHUNK];
    _mm_storeu_si128(
        bits.as_mut_ptr() as *mut __m128i,
        _mm256_cvtps_ph::<_MM_FROUND_TO_NEAREST_INT>(d),
    );
    let below_half = _mm256_set1_ps(BELOW_HALF);
    let order = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
    for k in 0..n {
        let s = src.add(k * BLOCK);
        let o = dst.add(k * q8_0::BLOCK_BYTES);
        if !finite[k] || id_finite & (1 << k) == 0 {
            let block: &[f32; BLOCK] = &*(s as *const [f32; BLOCK]);
            let bytes = q8_0::quantize_block(block);
            core::ptr::copy_nonoverlapping(bytes.as_ptr(), o, q8_0::BLOCK_BYTES);
            continue;
        }
        core::ptr::write_unaligned(o as *mut u16, bits[k].to_le());
        let vid = _mm256_set1_ps(ids[k]);
        let a = abs_block(s);
        // Rounding half away from zero is odd-symmetric, so it runs on |x| x id (the same
        // product as |x x id|, id > 0; at most 127 and a little) and x's sign is put back
        // on the integer.
        let q = core::array::from_fn::<__m256i, 4, _>(|i| {
            let p = _mm256_mul_ps(a[i], vid);
            let t = _mm256_cvttps_epi32(_mm256_add_ps(p, below_half));
            _mm256_sign_epi32(t, _mm256_castps_si256(_mm256_loadu_ps(s.add(8 * i))))
        });
        let packed = _mm256_packs_epi16(
            _mm256_packs_epi32(q[0], q[1]),
            _mm256_packs_epi32(q[2], q[3]),
        );
        _mm256_storeu_si256(
            o.add(2) as *mut __m256i,
            _mm256_permutevar8x32_epi32(packed, order),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::BELOW_HALF;

    /// The rounding identity the quantizer relies on, for every float a product can take
    /// (|x| x id <= 127 and a little).
    #[test]
    fn truncating_past_below_half_rounds_half_away_from_zero() {
        assert_eq!(BELOW_HALF, 0.5 - 2f32.powi(-25));
        let end = 128.0f32.to_bits();
        for bits in 0..=end {
            let p = f32::from_bits(bits);
            assert_eq!((p + BELOW_HALF) as i32, libm::roundf(p) as i32, "{p:e}");
        }
    }
}
