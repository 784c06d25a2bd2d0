//! The plain-buffer kernels the local model's CPU passes share (answering in `cpu`,
//! training in `backprop`): `gemm` products on strided operands, a vectorizable `exp`, the
//! softmax, the RMS norm and GELU.

use super::config::{VlmConfig, RMS_EPS};
use anyhow::{bail, Result};

/// `sqrt(2 / pi)`, of the tanh form of GELU (candle's `gelu`, which training used).
pub(super) const SQRT_TWO_OVER_PI: f32 = 0.797_884_6;
/// The cubic coefficient of that form (Hendrycks and Gimpel, 2016).
pub(super) const GELU_CUBIC: f32 = 0.044_715;

/// `log2(e)` and `ln(2)` in two parts (Cody and Waite's range reduction: the high part has
/// few mantissa bits, so `n * LN2_HI` is exact), as in Cephes' `expf`.
const LOG2_E: f32 = std::f32::consts::LOG2_E;
const LN2_HI: f32 = 0.693_359_4;
const LN2_LO: f32 = -2.121_944_4e-4;
/// 1.5 * 2^23: adding and subtracting it rounds an f32 of magnitude below 2^22 to the
/// nearest integer without a call (`f32::round` is one on baseline x86-64, and stops the
/// loops from vectorizing).
const ROUNDER: f32 = 12_582_912.0;
/// The range where `e^x` is a normal f32.
const EXP_MIN: f32 = -87.0;
const EXP_MAX: f32 = 88.0;
/// Partial sums of a reduction: independent chains the CPU overlaps (one add's latency is
/// several cycles).
const LANES: usize = 8;

/// A matrix operand of [`gemm_into`]: element `(r, c)` is `data[r * row + c * col]`.
#[derive(Clone, Copy)]
pub(super) struct Strided<'a> {
    pub(super) data: &'a [f32],
    pub(super) row: usize,
    pub(super) col: usize,
}

/// A row-major matrix whose rows are `stride` apart.
pub(super) fn row_major(data: &[f32], stride: usize) -> Strided<'_> {
    Strided {
        data,
        row: stride,
        col: 1,
    }
}

/// The transpose of a row-major matrix whose rows are `stride` apart: element `(r, c)` is
/// the matrix's `(c, r)`.
pub(super) fn transposed(data: &[f32], stride: usize) -> Strided<'_> {
    Strided {
        data,
        row: 1,
        col: stride,
    }
}

impl Strided<'_> {
    /// Whether every element of a `(rows, cols)` matrix lies inside `data`.
    fn holds(&self, rows: usize, cols: usize) -> bool {
        rows == 0 || cols == 0 || (rows - 1) * self.row + (cols - 1) * self.col < self.data.len()
    }
}

/// `dst (m, n) = [dst +] beta * lhs (m, k) . rhs (k, n)` on one thread, `dst` row-major
/// with rows `dst_row` apart. The one place `gemm` is called: its extents are checked here.
pub(super) fn gemm_into(
    (m, n, k): (usize, usize, usize),
    dst: &mut [f32],
    dst_row: usize,
    add: bool,
    lhs: Strided<'_>,
    rhs: Strided<'_>,
    beta: f32,
) {
    if m == 0 || n == 0 {
        return;
    }
    let out = row_major(dst, dst_row);
    assert!(out.holds(m, n) && lhs.holds(m, k) && rhs.holds(k, n));
    // SAFETY: every element gemm reads or writes lies inside its slice (asserted above);
    // `dst` is borrowed mutably, so nothing else aliases it.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            dst_row as isize,
            add,
            lhs.data.as_ptr(),
            lhs.col as isize,
            lhs.row as isize,
            rhs.data.as_ptr(),
            rhs.col as isize,
            rhs.row as isize,
            1.0,
            beta,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// `out (rows, n) [+]= x (rows, k) . w^T` for a weight `w` `(n, k)`.
pub(super) fn matmul_t(
    x: &[f32],
    rows: usize,
    w: &[f32],
    n: usize,
    k: usize,
    out: &mut [f32],
    add: bool,
) {
    let lhs = row_major(x, k);
    // w^T (k, n): element (c, j) is w[j k + c].
    let rhs = transposed(w, k);
    gemm_into((rows, n, k), out, n, add, lhs, rhs, 1.0);
}

/// `e^x`, written to vectorize (the softmax of a long prompt's attention takes tens of
/// millions): `x = n ln 2 + r` with `|r| <= ln(2) / 2`, `e^r` by its Taylor polynomial to
/// degree 6 (truncation below 1.2e-7 relative), `2^n` built in the exponent bits. Clamped
/// to the normal range, so far below zero it gives about 1e-38 rather than 0.
#[inline]
pub(super) fn exp(x: f32) -> f32 {
    let x = x.clamp(EXP_MIN, EXP_MAX);
    let n = (x * LOG2_E + ROUNDER) - ROUNDER;
    let r = x - n * LN2_HI - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (1.0 / 2.0
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    p * f32::from_bits(((n as i32 + 127) as u32) << 23)
}

/// The largest value of a slice (`-inf` when empty), in [`LANES`] chains.
pub(super) fn max(v: &[f32]) -> f32 {
    let mut acc = [f32::NEG_INFINITY; LANES];
    let chunks = v.chunks_exact(LANES);
    let rest = chunks.remainder();
    for c in chunks {
        for (a, x) in acc.iter_mut().zip(c) {
            *a = a.max(*x);
        }
    }
    rest.iter()
        .chain(&acc)
        .copied()
        .fold(f32::NEG_INFINITY, f32::max)
}

/// The sum of a slice, in [`LANES`] chains.
pub(super) fn sum(v: &[f32]) -> f32 {
    let mut acc = [0f32; LANES];
    let chunks = v.chunks_exact(LANES);
    let rest = chunks.remainder();
    for c in chunks {
        for (a, x) in acc.iter_mut().zip(c) {
            *a += x;
        }
    }
    rest.iter().chain(&acc).sum()
}

/// Softmax over the first `n` scores of a row; the rest (keys the query may not see) are
/// set to zero weight.
pub(super) fn softmax_prefix(row: &mut [f32], n: usize) {
    let (seen, hidden) = row.split_at_mut(n);
    hidden.fill(0.0);
    let top = max(seen);
    for s in seen.iter_mut() {
        *s = exp(*s - top);
    }
    let inv = 1.0 / sum(seen);
    for s in seen.iter_mut() {
        *s *= inv;
    }
}

/// RMS norm of each row of `x` `(rows, d)` into `out`, scaled by `w`.
pub(super) fn rms_norm(x: &[f32], w: &[f32], out: &mut [f32]) {
    let d = w.len();
    for (row, o) in x.chunks_exact(d).zip(out.chunks_exact_mut(d)) {
        let ms = row.iter().map(|v| v * v).sum::<f32>() / d as f32;
        let norm = (ms + RMS_EPS).sqrt();
        for ((o, v), w) in o.iter_mut().zip(row).zip(w) {
            *o = v / norm * w;
        }
    }
}

/// GELU in its tanh form, in place; `tanh(y) = 1 - 2 / (e^(2y) + 1)` through [`exp`].
pub(super) fn gelu(x: &mut [f32]) {
    for v in x {
        let u = *v;
        let y = SQRT_TWO_OVER_PI * u * (1.0 + GELU_CUBIC * u * u);
        let tanh = 1.0 - 2.0 / (exp(2.0 * y) + 1.0);
        *v = 0.5 * u * (1.0 + tanh);
    }
}

/// The patches of one image `(3, H, W)` (as [`super::image::bev_tensor`] gives it,
/// flattened) as rows `(visual_tokens, 3 * patch * patch)`: patch `gy * grid + gx` holds
/// channel-major rows of its pixels (value `c p^2 + dy p + dx`), the candle net's order.
pub(super) fn patches(cfg: &VlmConfig, image: &[f32]) -> Result<Vec<f32>> {
    let (g, p, side) = (cfg.grid(), cfg.patch, cfg.image_size);
    if image.len() != 3 * side * side {
        bail!(
            "image of {} values, the model reads 3 x {side} x {side}",
            image.len()
        );
    }
    let pv = cfg.patch_values();
    let mut patches = vec![0f32; g * g * pv];
    for gy in 0..g {
        for gx in 0..g {
            let patch = &mut patches[(gy * g + gx) * pv..][..pv];
            for c in 0..3 {
                for dy in 0..p {
                    let src = &image[(c * side + gy * p + dy) * side + gx * p..][..p];
                    patch[(c * p + dy) * p..][..p].copy_from_slice(src);
                }
            }
        }
    }
    Ok(patches)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_is_within_rounding_of_libm_over_the_range_used() {
        let mut worst = 0f32;
        for i in -8_700..=8_790 {
            let x = i as f32 / 100.0 + 0.003;
            let want = x.exp();
            worst = worst.max(((exp(x) - want) / want).abs());
        }
        assert!(worst < 4e-7, "relative error {worst}");
        assert!(exp(-1e4) < 1e-37 && exp(-1e4) >= 0.0);
        assert_eq!(max(&[]), f32::NEG_INFINITY);
        let v: Vec<f32> = (0..21).map(|i| i as f32).collect();
        assert_eq!((max(&v), sum(&v)), (20.0, 210.0));
    }
}
