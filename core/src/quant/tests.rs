use super::kernels::Kernel;
extern crate std;

use super::*;
use proptest::prelude::*;

/// Random block bytes made into weights with ordinary scales (0.02 to 0.51, from each
/// block's first byte), so that products stay finite while the quants stay arbitrary.
pub(crate) fn weights_from(dtype: DType, bytes: &[u8]) -> std::vec::Vec<u8> {
    let per = dtype.block_bytes();
    let mut w = bytes.to_vec();
    for block in w.chunks_exact_mut(per) {
        let sc = f32_to_f16_bits(0.02 + (block[0] % 50) as f32 / 100.0);
        block[..2].copy_from_slice(&sc.to_le_bytes());
    }
    w
}

fn block(f: impl Fn(usize) -> f32) -> [f32; BLOCK] {
    core::array::from_fn(f)
}

#[test]
fn q8_0_layout_and_rounding() {
    // d = 127 / 127 = 1: quants are round(x), halves away from zero.
    let mut x = block(|_| 0.0);
    x[0] = 127.0;
    x[1] = 2.5;
    x[2] = -2.5;
    x[3] = 0.5;
    x[4] = -0.5;
    x[5] = 1.49;
    let b = q8_0::quantize_block(&x);
    assert_eq!(q8_0::scale(&b), 1.0);
    assert_eq!(&b[..2], &f32_to_f16_bits(1.0).to_le_bytes());
    assert_eq!(&b[2..8], &[127u8, 3, (-3i8) as u8, 1, (-1i8) as u8, 1]);
    assert_eq!(q8_0::dequantize_block(&b)[1], 3.0);
    let zero = q8_0::quantize_block(&[0.0; BLOCK]);
    assert_eq!(zero, [0u8; 34]);
}

#[test]
fn q4_0_layout_and_rounding() {
    // The largest magnitude is +8 (first), so d = -1 and q = min(15, trunc(-x + 8.5)).
    let mut x = block(|_| 0.0);
    x[0] = 8.0;
    x[1] = -8.0;
    x[2] = 0.5;
    x[3] = -0.5;
    x[16] = 7.9;
    x[17] = 1.5;
    let b = q4_0::quantize_block(&x);
    assert_eq!(q4_0::scale(&b), -1.0);
    let q = q4_0::quants(&b);
    assert_eq!(q[0], -8, "+max maps to nibble 0");
    assert_eq!(q[1], 7, "-8 maps to 16, clamped to 15");
    assert_eq!(q[2], 0, "0.5 -> trunc(8.0) = 8 -> 0");
    assert_eq!(q[3], 1, "-0.5 -> trunc(9.0) = 9 -> +1");
    assert_eq!(q[16], -8);
    assert_eq!(q[17], -1);
    // Element j in the low nibble of byte j, element j + 16 in its high nibble.
    assert_eq!(b[2] & 0x0F, 0);
    assert_eq!(b[2] >> 4, 0);
    assert_eq!(b[3] >> 4, 7, "element 17 = 1.5 -> trunc(7.0) = 7");
}

#[test]
fn lengths_are_checked() {
    let x = [1.0f32; 40];
    let mut out = [0u8; 34];
    assert_eq!(
        q8_0::quantize_into(&x, &mut out),
        Err(QuantError::NotBlockAligned { len: 40 })
    );
    let mut small = [0u8; 10];
    assert!(quantize_activation(&x[..32], &mut small).is_err());
    assert!(MatrixView::new(DType::Q8_0, 2, 32, &[0u8; 67]).is_err());
    assert!(MatrixView::new(DType::Q4_0, 2, 48, &[0u8; 54]).is_err());
    assert_eq!(
        MatrixView::new(DType::F32, 0, 4, &[]),
        Err(QuantError::BadShape)
    );
}

fn random_weights(dtype: DType, blocks: usize, bytes: &[u8]) -> [u8; 34 * 8] {
    // Raw bytes with valid (finite) scales, so that kernels see every byte value, -128 too.
    let mut out = [0u8; 34 * 8];
    let per = dtype.block_bytes();
    for b in 0..blocks {
        for i in 0..per {
            out[b * per + i] = bytes[(b * per + i) % bytes.len()];
        }
        let scale = f32_to_f16_bits(0.01 + (bytes[b % bytes.len()] as f32) / 255.0);
        out[b * per..b * per + 2].copy_from_slice(&scale.to_le_bytes());
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1500))]

    /// Every available fast kernel equals the reference bit for bit, on any weight bytes.
    #[test]
    fn kernels_equal_reference(
        blocks in 1usize..=8,
        wbytes in prop::collection::vec(any::<u8>(), 34 * 8),
        x in prop::collection::vec(-100.0f32..100.0, 256),
    ) {
        let x = &x[..blocks * BLOCK];
        let mut scratch = [0u8; 34 * 8];
        let xq = quantize_activation(x, &mut scratch).unwrap();
        for dtype in [DType::Q8_0, DType::Q4_0] {
            let w = random_weights(dtype, blocks, &wbytes);
            let w = &w[..blocks * dtype.block_bytes()];
            let want = xq.dot(Kernel::Reference, dtype, w).unwrap();
            for k in Kernel::ALL.into_iter().filter(|k| k.is_available()) {
                let got = xq.dot(k, dtype, w).unwrap();
                prop_assert_eq!(got.to_bits(), want.to_bits(), "{:?} {:?}", k, dtype);
            }
        }
    }

    /// Dequantization error is bounded by half a quantization step.
    #[test]
    fn quantization_error_is_bounded(x in prop::array::uniform32(-1000.0f32..1000.0)) {
        let b8 = q8_0::quantize_block(&x);
        let d8 = q8_0::scale(&b8).abs();
        let b4 = q4_0::quantize_block(&x);
        let d4 = q4_0::scale(&b4).abs();
        for (v, (a, b)) in x.iter().zip(q8_0::dequantize_block(&b8).iter().zip(q4_0::dequantize_block(&b4).iter())) {
            // f16 rounding of d moves the grid by at most 2^-11 relative.
            prop_assert!((v - a).abs() <= d8 * 0.5 + d8 * 127.0 * 1e-3 + 1e-6);
            prop_assert!((v - b).abs() <= d4 * 1.0 + d4 * 8.0 * 1e-3 + 1e-6);
        }
    }
}

#[test]
fn matvec_matches_float_reference_closely() {
    let rows = 16;
    let cols = 128;
    let w: [f32; 16 * 128] =
        core::array::from_fn(|i| ((i * 7919 % 1000) as f32 / 500.0 - 1.0) * 0.3);
    let x: [f32; 128] = core::array::from_fn(|i| (i * 104_729 % 997) as f32 / 498.5 - 1.0);
    for dtype in [DType::Q8_0, DType::Q4_0] {
        let mut bytes = [0u8; 16 * 4 * 34];
        let len = dtype.bytes_for(rows * cols).unwrap();
        match dtype {
            DType::Q8_0 => q8_0::quantize_into(&w, &mut bytes[..len]).unwrap(),
            _ => q4_0::quantize_into(&w, &mut bytes[..len]).unwrap(),
        }
        let m = MatrixView::new(dtype, rows, cols, &bytes[..len]).unwrap();
        let mut scratch = [0u8; 4 * 34];
        let mut out = [0.0f32; 16];
        m.matvec(&x, &mut scratch, &mut out).unwrap();
        let mut exact = [0.0f64; 16];
        m.matvec_f64_reference(&x, &mut exact).unwrap();
        for (o, e) in out.iter().zip(exact.iter()) {
            // Only the activation's Q8_0 rounding separates the two.
            assert!((f64::from(*o) - e).abs() < 0.05, "{dtype:?}: {o} vs {e}");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(20_000))]

    /// The truncation-based rounding equals `roundf` then `as i8` on every input class.
    #[test]
    fn round_to_i8_equals_roundf(bits in any::<u32>(), small in -200.0f32..200.0, k in -130i32..130) {
        for p in [f32::from_bits(bits), small, k as f32 + 0.5, k as f32 - 0.5, k as f32,
                  f32::from_bits((k as f32 + 0.5).to_bits() - 1), f32::from_bits((k as f32 + 0.5).to_bits() + 1)] {
            prop_assert_eq!(q8_0::round_to_i8(p), libm::roundf(p) as i8, "{}", p);
        }
    }
}

#[test]
fn round_to_i8_special_values() {
    for p in [
        0.0f32,
        -0.0,
        0.49999997,
        -0.49999997,
        0.5,
        -0.5,
        126.5,
        -127.5,
        127.49,
        1e30,
        -1e30,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NAN,
        f32::MIN_POSITIVE,
        8388609.0,
        -8388609.0,
    ] {
        assert_eq!(q8_0::round_to_i8(p), libm::roundf(p) as i8, "{p}");
    }
}

/// Blocks that take the quantizers' special paths: subnormal maxima (the inverse scale
/// overflows), a scale that rounds to zero, rounding ties and the floats just below them (a
/// scale of exactly 1), huge values, zeros of both signs, infinities, NaN and the largest
/// floats. Each one alone, and at every position of a 19-block input (every lane of the
/// AVX2 path's two full eight-block chunks and of its partial one): the dispatched
/// quantizer (SIMD where available) equals the scalar reference.
#[test]
fn activation_quantizers_equal_reference_on_special_blocks() {
    let ramp = |scale: f32| -> [f32; 32] { core::array::from_fn(|i| (i as f32 - 15.5) * scale) };
    let tiny = f32::from_bits(1); // 2^-149
    let special: [[f32; 32]; 12] = [
        ramp(1e-40),
        ramp(-1e-44),
        // max 31 x 2^-149: max / 127 rounds to 0.
        core::array::from_fn(|i| i as f32 * tiny),
        // max 127, so the scale is 1 and every other value k + 0.5 is a tie.
        core::array::from_fn(|i| if i == 0 { 127.0 } else { i as f32 - 16.5 }),
        // Scale 1 again, and the floats just below k + 0.5 (0.49999997 + 0.5 rounds to 1).
        core::array::from_fn(|i| {
            if i == 0 {
                127.0
            } else {
                f32::from_bits((i as f32 - 16.5).abs().to_bits() - 1).copysign(i as f32 - 16.5)
            }
        }),
        ramp(3.0e36),
        [0.0; 32],
        [-0.0; 32],
        core::array::from_fn(|i| if i == 3 { f32::INFINITY } else { i as f32 }),
        core::array::from_fn(|i| if i == 9 { f32::NAN } else { -(i as f32) }),
        core::array::from_fn(|i| if i % 2 == 0 { f32::MAX } else { -f32::MAX }),
        core::array::from_fn(|i| if i == 0 { 1e-39 } else { 0.0 }),
    ];
    let check = |x: &[f32], what: &str| {
        let mut want = std::vec![0u8; 34 * (x.len() / 32)];
        q8_0::quantize_into(x, &mut want).unwrap();
        let mut buf = std::vec![0u8; want.len()];
        let got = quantize_activation(x, &mut buf).unwrap();
        assert_eq!(got.bytes(), &want[..], "{what}");
    };
    for (pick, block) in special.iter().enumerate() {
        check(block, &std::format!("special block {pick} alone"));
        for at in 0..19 {
            let x: std::vec::Vec<f32> = (0..19)
                .flat_map(|b| {
                    if b == at {
                        *block
                    } else {
                        ramp(0.25 + b as f32)
                    }
                })
                .collect();
            check(
                &x,
                &std::format!("special block {pick} at block {at} of 19"),
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    /// The activation quantizer (SIMD where available) is byte-identical to the scalar
    /// reference, on ordinary and special values.
    #[test]
    fn activation_quantization_equals_reference(
        vals in prop::collection::vec(prop_oneof![
            8 => -100.0f32..100.0,
            1 => any::<u32>().prop_map(f32::from_bits),
            1 => Just(0.0f32),
            1 => (-3i32..3).prop_map(|k| k as f32 + 0.5),
        ], 32 * 19),
        scale_exp in -140i32..20,
        blocks in 1usize..=19,
    ) {
        // Up to 19 blocks: two full eight-block chunks of the AVX2 path and a remainder.
        let s = 2f32.powi(scale_exp);
        let x: std::vec::Vec<f32> = vals[..32 * blocks].iter().map(|v| v * s).collect();
        let mut want = [0u8; 34 * 19];
        let want = &mut want[..34 * blocks];
        q8_0::quantize_into(&x, want).unwrap();
        let mut buf = [0u8; 34 * 19];
        let got = quantize_activation(&x, &mut buf).unwrap();
        prop_assert_eq!(got.bytes(), &want[..]);
    }

    /// Matrix-vector products equal the reference for every kernel, every row count (the
    /// multi-row paths and their remainders), widths on both sides of the kernels' small
    /// per-product state (8 blocks) and activations holding -128; so does the batched
    /// product of two inputs, each output against its own input's reference.
    #[test]
    fn matvec_kernels_equal_reference(
        rows in 1usize..=19,
        blocks in 1usize..=12,
        wbytes in prop::collection::vec(any::<u8>(), 19 * 12 * 34),
        x in prop::collection::vec(-50.0f32..50.0, 384),
        tiny in any::<bool>(),
    ) {
        let cols = blocks * BLOCK;
        // A subnormal block maximum makes the inverse scale overflow: quants of +-127/-128.
        let x: std::vec::Vec<f32> = x[..cols].iter().map(|v| if tiny { v * 1e-40 } else { *v }).collect();
        let x2: std::vec::Vec<f32> = x.iter().rev().map(|v| 0.5 - v).collect();
        for dtype in [DType::Q8_0, DType::Q4_0] {
            let w = weights_from(dtype, &wbytes[..rows * blocks * dtype.block_bytes()]);
            let m = MatrixView::new(dtype, rows, cols, &w).unwrap();
            let mut scratch = [0u8; 2 * 12 * 34];
            let mut want = [0.0f32; 19];
            let mut want2 = [0.0f32; 19];
            m.matvec_with(Kernel::Reference, &x, &mut scratch, &mut want[..rows]).unwrap();
            m.matvec_with(Kernel::Reference, &x2, &mut scratch, &mut want2[..rows]).unwrap();
            for k in Kernel::ALL.into_iter().filter(|k| k.is_available()) {
                let mut got = [0.0f32; 19];
                m.matvec_with(k, &x, &mut scratch, &mut got[..rows]).unwrap();
                let (mut p0, mut p1) = ([0.0f32; 19], [0.0f32; 19]);
                m.matvec2_with(k, [&x, &x2], &mut scratch, [&mut p0[..rows], &mut p1[..rows]]).unwrap();
                for r in 0..rows {
                    prop_assert_eq!(got[r].to_bits(), want[r].to_bits(), "{:?} {:?} row {}", k, dtype, r);
                    prop_assert_eq!(p0[r].to_bits(), want[r].to_bits(), "pair 0 {:?} {:?} row {}", k, dtype, r);
                    prop_assert_eq!(p1[r].to_bits(), want2[r].to_bits(), "pair 1 {:?} {:?} row {}", k, dtype, r);
                }
            }
        }
    }
}
