//! The kernel workload: seeded weight matrices and activations of varied distributions
//! are quantized (Q8_0, Q4_0) and multiplied with the fastest kernel of the target and with
//! the reference kernel; the digest covers every quantized byte and every output bit, and
//! the timed shapes give instructions per multiply-accumulate on a device.

use super::{below, generator, uniform, Clock, CRC32};
use crate::quant::{q4_0, q8_0, quantize_activation, DType, Kernel, MatrixView};
use rand_pcg::Pcg32;

/// Seed of the reference kernel run.
pub const KERNEL_SEED: u64 = 0x0051_4B45;
/// Random matrices digested besides the timed shapes.
pub const RANDOM_MATRICES: u32 = 48;
/// The timed shapes (rows x cols), as the quantization issue asks.
pub const TIMED_SHAPES: [(usize, usize); 2] = [(64, 256), (256, 64)];

const MAX_VALUES: usize = 256 * 64;
const MAX_COLS: usize = 256;
const MAX_ROWS: usize = 256;

/// Memory of a kernel run (about 100 kB), kept outside the stack frame.
pub struct KernelScratch {
    weights: [f32; MAX_VALUES],
    bytes: [u8; MAX_VALUES / 32 * q8_0::BLOCK_BYTES],
    x: [f32; MAX_COLS],
    xq: [u8; MAX_COLS / 32 * q8_0::BLOCK_BYTES],
    out: [f32; MAX_ROWS],
    reference: [f32; MAX_ROWS],
    pair: PairScratch,
}

/// The batched product's second input, its reference, its scratch and both outputs.
struct PairScratch {
    x2: [f32; MAX_COLS],
    xq: [u8; 2 * (MAX_COLS / 32 * q8_0::BLOCK_BYTES)],
    reference2: [f32; MAX_ROWS],
    out: [[f32; MAX_ROWS]; 2],
}

impl KernelScratch {
    /// Zeroed scratch.
    pub const fn new() -> Self {
        KernelScratch {
            weights: [0.0; MAX_VALUES],
            bytes: [0; MAX_VALUES / 32 * q8_0::BLOCK_BYTES],
            x: [0.0; MAX_COLS],
            xq: [0; MAX_COLS / 32 * q8_0::BLOCK_BYTES],
            out: [0.0; MAX_ROWS],
            reference: [0.0; MAX_ROWS],
            pair: PairScratch {
                x2: [0.0; MAX_COLS],
                xq: [0; 2 * (MAX_COLS / 32 * q8_0::BLOCK_BYTES)],
                reference2: [0.0; MAX_ROWS],
                out: [[0.0; MAX_ROWS]; 2],
            },
        }
    }
}

impl Default for KernelScratch {
    fn default() -> Self {
        Self::new()
    }
}

/// Cost of one timed matrix-vector product.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KernelTiming {
    /// Weight type.
    pub dtype: DType,
    /// Rows (outputs).
    pub rows: usize,
    /// Columns (inputs).
    pub cols: usize,
    /// Clock counts of the fastest kernel, activation quantization included.
    pub best: u64,
    /// Clock counts of the reference kernel, activation quantization included.
    pub reference: u64,
}

impl KernelTiming {
    /// Multiply-accumulates of the product.
    pub fn macs(&self) -> u64 {
        (self.rows * self.cols) as u64
    }
}

/// What a kernel run produced.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KernelSummary {
    /// The kernel that ran as "best".
    pub kernel: Kernel,
    /// Matrix-vector products digested.
    pub matvecs: u32,
    /// CRC-32 over quantized weights, activations and outputs.
    pub digest: u32,
    /// Outputs where the best kernel and the reference differ (must be 0).
    pub mismatches: u32,
    /// Timed shapes: Q8_0 then Q4_0 for each of [`TIMED_SHAPES`].
    pub timings: [KernelTiming; 4],
}

/// Fills `out` with one of several value distributions (normal-like, uniform, zeros,
/// constant, one huge outlier, values near rounding boundaries).
fn fill(rng: &mut Pcg32, out: &mut [f32]) {
    let kind = below(rng, 6);
    let scale = uniform(rng, 0.01, 3.0);
    for (i, v) in out.iter_mut().enumerate() {
        *v = match kind {
            0 => {
                let s: f32 = (0..4).map(|_| uniform(rng, -1.0, 1.0)).sum();
                s * scale
            }
            1 => uniform(rng, -scale, scale),
            2 => 0.0,
            3 => scale,
            4 => {
                if i % 97 == 13 {
                    scale * 1000.0
                } else {
                    uniform(rng, -scale, scale)
                }
            }
            _ => (below(rng, 255) as f32 - 127.0 + 0.5) * scale / 127.0,
        };
    }
}

fn quantize(dtype: DType, values: &[f32], out: &mut [u8]) -> usize {
    let n = dtype.bytes_for(values.len()).unwrap_or(0);
    let Some(dst) = out.get_mut(..n) else {
        return 0;
    };
    let ok = match dtype {
        DType::Q4_0 => q4_0::quantize_into(values, dst).is_ok(),
        _ => q8_0::quantize_into(values, dst).is_ok(),
    };
    if ok {
        n
    } else {
        0
    }
}

/// The running digest and mismatch count of a run.
struct Tally<'a> {
    digest: crc::Digest<'a, u32>,
    mismatches: u32,
}

/// Quantizes a fresh matrix and input, runs both kernels, digests everything; returns the
/// clock counts of (best, reference).
fn one_matvec<C: Clock>(
    rng: &mut Pcg32,
    (dtype, rows, cols): (DType, usize, usize),
    s: &mut KernelScratch,
    tally: &mut Tally<'_>,
    clock: &mut C,
) -> (u64, u64) {
    let d = &mut tally.digest;
    let values = rows * cols;
    let (Some(w), Some(x)) = (s.weights.get_mut(..values), s.x.get_mut(..cols)) else {
        return (0, 0);
    };
    fill(rng, w);
    fill(rng, x);
    let n = quantize(dtype, w, &mut s.bytes);
    let Some(bytes) = s.bytes.get(..n) else {
        return (0, 0);
    };
    d.update(bytes);
    let (Ok(m), Some(out), Some(reference)) = (
        MatrixView::new(dtype, rows, cols, bytes),
        s.out.get_mut(..rows),
        s.reference.get_mut(..rows),
    ) else {
        return (0, 0);
    };
    let best = Kernel::best();
    let t0 = clock.now();
    let ok_best = m.matvec_with(best, x, &mut s.xq, out).is_ok();
    let t1 = clock.now();
    let ok_ref = m
        .matvec_with(Kernel::Reference, x, &mut s.xq, reference)
        .is_ok();
    let t2 = clock.now();
    if let Ok(xq) = quantize_activation(x, &mut s.xq) {
        d.update(xq.bytes());
    }
    d.update(&[u8::from(ok_best), u8::from(ok_ref)]);
    for (a, b) in out.iter().zip(reference.iter()) {
        d.update(&a.to_bits().to_le_bytes());
        if a.to_bits() != b.to_bits() {
            tally.mismatches += 1;
        }
    }
    tally.mismatches += pair_mismatches(&m, best, x, reference, &mut s.xq, &mut s.pair);
    (t1.saturating_sub(t0), t2.saturating_sub(t1))
}

/// Outputs of the batched product (the prefill's two inputs at once, with `kernel`) whose
/// bits differ from the reference's single products (the digest is left as it is). The
/// second input is derived from the first, so the two differ.
fn pair_mismatches(
    m: &MatrixView<'_>,
    kernel: Kernel,
    x: &[f32],
    reference: &[f32],
    xq: &mut [u8],
    s: &mut PairScratch,
) -> u32 {
    let (cols, rows) = (m.cols(), m.rows());
    let (Some(x2), Some(r2)) = (s.x2.get_mut(..cols), s.reference2.get_mut(..rows)) else {
        return 1;
    };
    for (b, a) in x2.iter_mut().zip(x) {
        *b = 0.25 - 0.5 * a;
    }
    if m.matvec_with(Kernel::Reference, x2, xq, r2).is_err() {
        return 1;
    }
    let [p0, p1] = &mut s.out;
    let (Some(p0), Some(p1)) = (p0.get_mut(..rows), p1.get_mut(..rows)) else {
        return 1;
    };
    if m.matvec2_with(kernel, [x, x2], &mut s.xq, [p0, p1])
        .is_err()
    {
        return 1;
    }
    let bad = |p: &[f32], r: &[f32]| {
        p.iter()
            .zip(r)
            .filter(|(a, b)| a.to_bits() != b.to_bits())
            .count() as u32
    };
    bad(p0, reference) + bad(p1, r2)
}

/// Runs the kernel workload of `seed`.
pub fn run_kernel_workload<C: Clock>(
    seed: u64,
    clock: &mut C,
    s: &mut KernelScratch,
) -> KernelSummary {
    let mut rng = generator(seed);
    let mut tally = Tally {
        digest: CRC32.digest(),
        mismatches: 0,
    };
    let mut matvecs = 0u32;
    let mut timings = [KernelTiming {
        dtype: DType::Q8_0,
        rows: 0,
        cols: 0,
        best: 0,
        reference: 0,
    }; 4];
    let mut slot = 0;
    for (rows, cols) in TIMED_SHAPES {
        for dtype in [DType::Q8_0, DType::Q4_0] {
            let (best, reference) = one_matvec(&mut rng, (dtype, rows, cols), s, &mut tally, clock);
            if let Some(t) = timings.get_mut(slot) {
                *t = KernelTiming {
                    dtype,
                    rows,
                    cols,
                    best,
                    reference,
                };
            }
            slot += 1;
            matvecs += 1;
        }
    }
    for _ in 0..RANDOM_MATRICES {
        let dtype = if below(&mut rng, 2) == 0 {
            DType::Q8_0
        } else {
            DType::Q4_0
        };
        let rows = 1 + below(&mut rng, 48) as usize;
        let cols = 32 * (1 + below(&mut rng, 8) as usize);
        one_matvec(
            &mut rng,
            (dtype, rows, cols),
            s,
            &mut tally,
            &mut super::NoClock,
        );
        matvecs += 1;
    }
    KernelSummary {
        kernel: Kernel::best(),
        matvecs,
        digest: tally.digest.finalize(),
        mismatches: tally.mismatches,
        timings,
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::super::NoClock;
    use super::*;

    #[test]
    fn deterministic_and_exact() {
        let mut s = std::boxed::Box::new(KernelScratch::new());
        let a = run_kernel_workload(KERNEL_SEED, &mut NoClock, &mut s);
        let b = run_kernel_workload(KERNEL_SEED, &mut NoClock, &mut s);
        assert_eq!(a, b);
        assert_eq!(a.mismatches, 0);
        assert_eq!(a.matvecs, 4 + RANDOM_MATRICES);
        assert_ne!(
            run_kernel_workload(KERNEL_SEED + 1, &mut NoClock, &mut s).digest,
            a.digest
        );
    }
}
