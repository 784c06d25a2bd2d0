//! The exponentials of the attention softmax, `e^(s - max)` for every score, and their sum.
//!
//! The plan's bits must not depend on the target, so every exponential is `libm::expf`'s
//! (the same code on the Cortex-M4 and on the host). On x86-64 four scores go through SSE2
//! at once with exactly `libm::expf`'s operations in each lane (the same IEEE single
//! operations in the same order, so the same bits); the sum is still taken one score after
//! the other, in order. The softmax's exponentials were a sixth of the host's time per
//! trajectory as libm calls.

/// Replaces every score `s` by `e^(s - max)` and returns their sum, added in order.
#[allow(unsafe_code)]
pub(crate) fn exp_shifted(scores: &mut [f32], max: f32) -> f32 {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: SSE2 is part of every x86-64 processor (the target's baseline).
        unsafe { sse2::exp_shifted(scores, max) }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        reference(scores, max)
    }
}

/// The portable path, and the reference of the lanes: one `libm::expf` per score.
#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
pub(crate) fn reference(scores: &mut [f32], max: f32) -> f32 {
    let mut sum = 0.0f32;
    for s in scores.iter_mut() {
        *s = libm::expf(*s - max);
        sum += *s;
    }
    sum
}

// The intrinsics need `unsafe` to be called outside functions that enable SSE2 by name.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod sse2 {
    use core::arch::x86_64::*;

    // The constants and thresholds of libm 0.2's `expf` (a port of FreeBSD's e_expf.c),
    // as bit patterns of |x|: the lanes take the same branches by selection.
    /// |x| at or above this (87.33655), or NaN: libm's special cases, taken by libm itself.
    const SPECIAL: i32 = 0x42ae_ac50;
    /// |x| above this (1.5 ln 2): `k` from the rounded quotient by ln 2.
    const LARGE: i32 = 0x3f85_1592;
    /// |x| above this (0.5 ln 2): `k` is +-1 (at most 1.5 ln 2); below it, `k` is 0.
    const HALF_LN2: i32 = 0x3eb1_7218;
    /// |x| at or below this (2^-14): the result is `1 + x`.
    const TINY: i32 = 0x3900_0000;
    const LN2_HI: f32 = f32::from_bits(0x3f31_7200);
    const LN2_LO: f32 = f32::from_bits(0x35bf_be8e);
    const INV_LN2: f32 = f32::from_bits(0x3fb8_aa3b);
    const P1: f32 = f32::from_bits(0x3e2a_aa8f);
    const P2: f32 = f32::from_bits(0xbb35_5215);

    /// Four lanes of `libm::expf`, or `None` when a lane is one of its special cases.
    ///
    /// Per lane: `k` and the reduced argument as libm computes them in its branch for
    /// |x| (with `k = 0` the reduction `x - 0 x ln2_hi - 0 x ln2_lo` returns `x` itself,
    /// as libm's small branch does), the same rational approximation, then `y x 2^k`,
    /// which is libm's `scalbnf` for the `k` of this range (-126 to 126: one product by a
    /// normal power of two, `y` itself when `k = 0`).
    #[inline]
    #[target_feature(enable = "sse2")]
    fn expf4(x: __m128) -> Option<__m128> {
        let bits = _mm_castps_si128(x);
        let abs = _mm_and_si128(bits, _mm_set1_epi32(0x7fff_ffff));
        // Signed compares are right for |x|'s bits, which are non-negative.
        let special = _mm_cmpgt_epi32(abs, _mm_set1_epi32(SPECIAL - 1));
        if _mm_movemask_epi8(special) != 0 {
            return None;
        }
        let sign = _mm_and_si128(bits, _mm_set1_epi32(i32::MIN));
        let large = _mm_cmpgt_epi32(abs, _mm_set1_epi32(LARGE));
        let middle = _mm_andnot_si128(large, _mm_cmpgt_epi32(abs, _mm_set1_epi32(HALF_LN2)));
        let tiny = _mm_cmpgt_epi32(_mm_set1_epi32(TINY + 1), abs);
        // Large: (INV_LN2 x x + (+-0.5)) truncated toward zero.
        let half = _mm_castsi128_ps(_mm_or_si128(sign, _mm_castps_si128(_mm_set1_ps(0.5))));
        let k_large = _mm_cvttps_epi32(_mm_add_ps(_mm_mul_ps(_mm_set1_ps(INV_LN2), x), half));
        // Middle: 1 - sign - sign, i.e. +1 or -1.
        let k_middle = _mm_or_si128(_mm_srai_epi32(sign, 31), _mm_set1_epi32(1));
        let k = _mm_or_si128(
            _mm_and_si128(large, k_large),
            _mm_and_si128(middle, k_middle),
        );
        let kf = _mm_cvtepi32_ps(k);
        let hi = _mm_sub_ps(x, _mm_mul_ps(kf, _mm_set1_ps(LN2_HI)));
        let lo = _mm_mul_ps(kf, _mm_set1_ps(LN2_LO));
        let r = _mm_sub_ps(hi, lo);
        let rr = _mm_mul_ps(r, r);
        let poly = _mm_add_ps(_mm_set1_ps(P1), _mm_mul_ps(rr, _mm_set1_ps(P2)));
        let c = _mm_sub_ps(r, _mm_mul_ps(rr, poly));
        let q = _mm_div_ps(_mm_mul_ps(r, c), _mm_sub_ps(_mm_set1_ps(2.0), c));
        let y = _mm_add_ps(_mm_set1_ps(1.0), _mm_add_ps(_mm_sub_ps(q, lo), hi));
        let scale = _mm_castsi128_ps(_mm_slli_epi32(_mm_add_epi32(k, _mm_set1_epi32(127)), 23));
        let scaled = _mm_mul_ps(y, scale);
        let small = _mm_add_ps(_mm_set1_ps(1.0), x);
        let tiny = _mm_castsi128_ps(tiny);
        Some(_mm_or_ps(
            _mm_and_ps(tiny, small),
            _mm_andnot_ps(tiny, scaled),
        ))
    }

    #[inline]
    #[target_feature(enable = "sse2")]
    fn lanes(v: &[f32; 4]) -> __m128 {
        _mm_setr_ps(v[0], v[1], v[2], v[3])
    }

    #[inline]
    #[target_feature(enable = "sse2")]
    fn store(v: __m128, out: &mut [f32; 4]) {
        let mut a = [0.0f32; 4];
        // SAFETY: `a` is four f32, the 16 bytes `_mm_storeu_ps` writes (no alignment needed).
        unsafe { _mm_storeu_ps(a.as_mut_ptr(), v) };
        *out = a;
    }

    #[target_feature(enable = "sse2")]
    pub(super) fn exp_shifted(scores: &mut [f32], max: f32) -> f32 {
        let mut chunks = scores.chunks_exact_mut(4);
        for chunk in &mut chunks {
            let Ok(four) = <&mut [f32; 4]>::try_from(chunk) else {
                continue;
            };
            let x = _mm_sub_ps(lanes(four), _mm_set1_ps(max));
            match expf4(x) {
                Some(e) => store(e, four),
                None => four.iter_mut().for_each(|s| *s = libm::expf(*s - max)),
            }
        }
        // The last one to three scores as a vector padded with `max` (whose lanes give 1
        // and are dropped): a softmax row is as long as the positions so far, so most
        // rows have such a tail.
        let tail = chunks.into_remainder();
        if !tail.is_empty() {
            let mut four = [max; 4];
            four.iter_mut().zip(tail.iter()).for_each(|(f, s)| *f = *s);
            let x = _mm_sub_ps(lanes(&four), _mm_set1_ps(max));
            match expf4(x) {
                Some(e) => {
                    store(e, &mut four);
                    tail.iter_mut().zip(four).for_each(|(s, e)| *s = e);
                }
                None => tail.iter_mut().for_each(|s| *s = libm::expf(*s - max)),
            }
        }
        let mut sum = 0.0f32;
        for s in scores.iter() {
            sum += *s;
        }
        sum
    }

    /// The lanes' `expf` of `x`, for the tests (libm's for special cases).
    #[cfg(test)]
    #[target_feature(enable = "sse2")]
    pub(super) fn expf_lanes(x: [f32; 4]) -> [f32; 4] {
        let mut out = [0.0; 4];
        match expf4(lanes(&x)) {
            Some(e) => store(e, &mut out),
            None => out = x.map(libm::expf),
        }
        out
    }
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;

    /// Compares the lanes with `libm::expf` bit for bit on the four f32 patterns from
    /// `bits`.
    #[allow(unsafe_code)]
    fn check(bits: u32) {
        let x = [0, 1, 2, 3].map(|t| f32::from_bits(bits.wrapping_add(t)));
        // SAFETY: SSE2 is part of every x86-64 processor.
        let lanes = unsafe { sse2::expf_lanes(x) };
        for (xi, g) in x.iter().zip(lanes) {
            let want = libm::expf(*xi);
            let same = g.to_bits() == want.to_bits() || (g.is_nan() && want.is_nan());
            assert!(
                same,
                "expf({xi:e} = {:#010x}): lanes {g:e}, libm {want:e}",
                xi.to_bits()
            );
        }
    }

    /// Every `stride`-th pattern from `from` to `to`.
    fn sweep(from: u32, to: u32, stride: u32) {
        let mut bits = from;
        while bits <= to {
            check(bits);
            match bits.checked_add(stride) {
                Some(b) => bits = b,
                None => break,
            }
        }
    }

    #[test]
    fn the_lanes_are_libms_expf_on_a_sweep_of_all_floats() {
        // Both signs, NaNs, infinities and subnormals.
        sweep(0, u32::MAX, 4099);
        // The softmax's own range, [-30, 0], more finely.
        sweep(0x8000_0000, (-30.0f32).to_bits(), 1021);
    }

    /// Every f32 (about a minute in release): `cargo test -p drivelm-core --release --lib
    /// softmax -- --ignored`.
    #[test]
    #[ignore = "exhaustive, about a minute in release"]
    fn the_lanes_are_libms_expf_on_every_float() {
        sweep(0, u32::MAX, 4);
    }

    #[test]
    fn the_lanes_are_libms_expf_at_every_branch_edge() {
        // Each threshold of libm's branches, both signs, with its neighbours.
        let edges = [
            0x42ae_ac50u32,
            0x42b1_7218,
            0x3f85_1592,
            0x3eb1_7218,
            0x3900_0000,
            0x42cf_f1b5,
        ];
        for edge in edges {
            for sign in [0, 0x8000_0000] {
                sweep((edge | sign) - 4, (edge | sign) + 4, 1);
            }
        }
    }

    #[test]
    fn exp_shifted_is_the_reference() {
        // Lengths around the lane count, a special lane (a score 100 below the maximum),
        // and NaN.
        for n in 0..13 {
            let mut a: [f32; 12] = core::array::from_fn(|i| (i as f32 * 0.77).sin() * 9.0 - 3.0);
            if n > 5 {
                a[5] = -110.0;
            }
            if n > 9 {
                a[9] = f32::NAN;
            }
            let n = n.min(a.len());
            let mut b = a;
            let sa = exp_shifted(&mut a[..n], 2.5);
            let sb = reference(&mut b[..n], 2.5);
            assert_eq!(sa.to_bits(), sb.to_bits(), "sum, n = {n}");
            for (x, y) in a.iter().zip(&b) {
                assert!(
                    x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()),
                    "n = {n}"
                );
            }
        }
    }
}
