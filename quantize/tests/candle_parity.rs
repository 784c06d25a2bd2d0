//! Bit compatibility with candle-core (the ggml formats as the Rust ecosystem reads them):
//! block bytes from `QTensor::quantize`, and products from `QMatMul`.

use candle_core::quantized::{GgmlDType, QMatMul, QTensor};
use candle_core::{Device, Module, Tensor};
use drivelm_core::quant::{q4_0, q8_0, DType, Kernel, MatrixView};
use std::sync::Once;

/// candle picks a different Q8_0 matvec on AVX-512 VNNI / AVX-VNNI CPUs (activations in
/// 256-value Q8_K blocks instead of ggml's Q8_0); the ggml-standard path, which is what
/// these tests compare with, is forced by this variable, read once at the first matmul.
fn init() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| std::env::set_var("MISTRALRS_FORCE_AVX2", "1"));
}

/// A small deterministic generator (xorshift), enough for test data.
struct Gen(u64);
impl Gen {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn unit(&mut self) -> f32 {
        (self.next() >> 40) as f32 / (1u64 << 24) as f32
    }
    fn uniform(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }
    fn normal(&mut self) -> f32 {
        // Box-Muller.
        let (u1, u2) = (self.unit().max(1e-7), self.unit());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f32::consts::PI * u2).cos()
    }
}

/// `blocks` blocks of one distribution.
fn distribution(kind: usize, blocks: usize, g: &mut Gen) -> Vec<f32> {
    let mut v = Vec::with_capacity(blocks * 32);
    for b in 0..blocks {
        let scale = g.uniform(1e-3, 10.0);
        for i in 0..32 {
            v.push(match kind {
                0 => g.normal() * scale,
                1 => g.uniform(-scale, scale),
                2 => 0.0,
                3 => scale * if b % 2 == 0 { 1.0 } else { -1.0 },
                4 => {
                    if i == b % 32 {
                        scale * 1.0e4
                    } else {
                        g.normal() * scale * 1e-3
                    }
                }
                5 => {
                    // Exactly on Q8_0 rounding boundaries: (k + 0.5) x amax / 127, amax fixed
                    // by the first element.
                    if i == 0 {
                        127.0 * scale
                    } else {
                        ((g.next() % 254) as f32 - 127.0 + 0.5) * scale
                    }
                }
                6 => {
                    // Exactly on Q4_0 boundaries: (k + 0.5) x d with d = max / -8.
                    if i == 0 {
                        8.0 * scale
                    } else {
                        ((g.next() % 16) as f32 - 8.0 + 0.5) * scale
                    }
                }
                7 => g.uniform(-65504.0, 65504.0),
                8 => {
                    if i % 2 == 0 {
                        65504.0
                    } else {
                        -65504.0 * g.unit()
                    }
                }
                _ => g.normal() * 1e-6,
            });
        }
    }
    v
}

fn candle_bytes(values: &[f32], dtype: GgmlDType) -> Vec<u8> {
    let t = Tensor::from_vec(values.to_vec(), (values.len() / 32, 32), &Device::Cpu).unwrap();
    QTensor::quantize(&t, dtype)
        .unwrap()
        .data()
        .unwrap()
        .into_owned()
}

#[test]
fn blocks_are_byte_identical_to_candle() {
    init();
    let mut g = Gen(0x9E37_79B9_7F4A_7C15);
    let mut total = 0;
    for kind in 0..10 {
        let values = distribution(kind, 1200, &mut g);
        total += values.len() / 32;
        let mut ours8 = vec![0u8; DType::Q8_0.bytes_for(values.len()).unwrap()];
        q8_0::quantize_into(&values, &mut ours8).unwrap();
        assert!(
            ours8 == candle_bytes(&values, GgmlDType::Q8_0),
            "Q8_0 differs for distribution {kind}"
        );
        let mut ours4 = vec![0u8; DType::Q4_0.bytes_for(values.len()).unwrap()];
        q4_0::quantize_into(&values, &mut ours4).unwrap();
        assert!(
            ours4 == candle_bytes(&values, GgmlDType::Q4_0),
            "Q4_0 differs for distribution {kind}"
        );
    }
    assert!(total >= 10_000, "{total} blocks");
}

/// Dot products and matrix-vector products against candle's QMatMul on the same blocks.
#[test]
fn matvecs_agree_with_candle_qmatmul() {
    init();
    let mut g = Gen(42);
    let mut checked = 0usize;
    let mut bit_exact = 0usize;
    for (rows, cols) in [
        (64, 256),
        (256, 64),
        (128, 512),
        (1, 32),
        (7, 96),
        (33, 160),
    ] {
        for (dtype, gdt) in [
            (DType::Q8_0, GgmlDType::Q8_0),
            (DType::Q4_0, GgmlDType::Q4_0),
        ] {
            for kind in [0usize, 1, 4] {
                let w = distribution(kind, rows * cols / 32, &mut g);
                let x: Vec<f32> = (0..cols).map(|_| g.normal()).collect();
                let wt = Tensor::from_vec(w.clone(), (rows, cols), &Device::Cpu).unwrap();
                let q = QTensor::quantize(&wt, gdt).unwrap();
                let bytes = q.data().unwrap().into_owned();
                let mm = QMatMul::from_qtensor(q).unwrap();
                let xt = Tensor::from_vec(x.clone(), (1, cols), &Device::Cpu).unwrap();
                let theirs: Vec<f32> = mm
                    .forward(&xt)
                    .unwrap()
                    .flatten_all()
                    .unwrap()
                    .to_vec1()
                    .unwrap();

                let m = MatrixView::new(dtype, rows, cols, &bytes).unwrap();
                let mut scratch = vec![0u8; m.scratch_bytes()];
                let mut packed_buf = vec![0u8; m.packed_bytes()];
                let packed = m.pack_into(&mut packed_buf).unwrap();
                let runs = Kernel::ALL
                    .into_iter()
                    .filter(|k| k.is_available())
                    .flat_map(|k| [(k, false), (k, true)]);
                for (kernel, use_packed) in runs {
                    let mut ours = vec![0.0f32; rows];
                    if use_packed {
                        packed
                            .matvec_with(kernel, &x, &mut scratch, &mut ours)
                            .unwrap();
                    } else {
                        m.matvec_with(kernel, &x, &mut scratch, &mut ours).unwrap();
                    }
                    for (r, (a, b)) in ours.iter().zip(&theirs).enumerate() {
                        let diff = (a - b).abs();
                        let ok = diff <= 1e-6 * b.abs() || diff <= 1e-5;
                        assert!(ok, "{dtype:?} {rows}x{cols} kind {kind} {kernel:?} packed {use_packed} row {r}: ours {a} candle {b}");
                        checked += 1;
                        bit_exact += usize::from(a.to_bits() == b.to_bits());
                    }
                }
            }
        }
    }
    println!("{checked} outputs within tolerance, {bit_exact} bit-identical to candle");
}
