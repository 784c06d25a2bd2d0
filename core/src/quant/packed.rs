//! Weight matrices repacked once (on a host, at load time) into a layout that wide SIMD
//! reads in straight lines: sixteen rows side by side, so that one vector holds the same
//! four-element lane of sixteen rows and every instruction works for all of them.
//!
//! The products are the reference's, bit for bit (see `kernels::reference`): per row, lane
//! `l` collects `fma(d_w x d_x, s, lane)` over the blocks, with `s` the exact integer sum of
//! elements `4l .. 4l + 3`, and the row result is the canonical sum of the eight lanes. Only
//! the memory order changes, so a packed matrix and its [`MatrixView`] give identical
//! outputs. Packing is what candle's and ggml's fastest CPU paths also do ("repacked" Q8_0 /
//! Q4_0x8); ours keeps the ggml bytes as the interchange format and the flash format.
//!
//! Layout, for `g` in row groups of [`GROUP_ROWS`] and `b` in blocks, one
//! [`GROUP_BLOCK_BYTES`] record at `(g x blocks + b) x GROUP_BLOCK_BYTES`:
//! - 16 little-endian f32: the block scale of each row of the group;
//! - 8 lanes x 16 rows x 4 bytes: for lane `l`, row `i`, the weights of elements
//!   `4l .. 4l + 3` as unsigned bytes, `w + offset` (Q8_0: `q + 128`; Q4_0: the nibble,
//!   whose offset 8 is already in it).
//!
//! Rows past the last (the tail of the final group) have scale 0 and weight 0.

use super::block::leading_scale;
use super::kernels::{packed_matvec_unchecked, Kernel};
pub use super::layout::{ALIGN, GROUP_BLOCK_BYTES, GROUP_ROWS};
use super::matrix::MatrixView;
use super::{q4_0, q8_0, DType, QuantError, QuantizedActivation, BLOCK};

/// A matrix in the packed layout, borrowed from caller memory.
#[derive(Clone, Copy, Debug)]
pub struct PackedMatrix<'a> {
    dtype: DType,
    rows: usize,
    cols: usize,
    data: &'a [u8],
}

impl MatrixView<'_> {
    /// Bytes [`MatrixView::pack_into`] needs (Q8_0 and Q4_0 matrices; 0 for others):
    /// the records, plus room to align them to [`ALIGN`] wherever the buffer starts.
    pub fn packed_bytes(&self) -> usize {
        if !self.dtype().is_quantized() {
            return 0;
        }
        self.records_bytes().saturating_add(ALIGN - 1)
    }

    fn records_bytes(&self) -> usize {
        self.rows()
            .div_ceil(GROUP_ROWS)
            .saturating_mul(self.cols() / BLOCK)
            .saturating_mul(GROUP_BLOCK_BYTES)
    }

    /// Repacks this quantized matrix into `buf` (exactly [`MatrixView::packed_bytes`]
    /// long) and returns the packed view.
    pub fn pack_into<'b>(&self, buf: &'b mut [u8]) -> Result<PackedMatrix<'b>, QuantError> {
        let dtype = self.dtype();
        let block_bytes = match dtype {
            DType::Q8_0 => q8_0::BLOCK_BYTES,
            DType::Q4_0 => q4_0::BLOCK_BYTES,
            other => return Err(QuantError::Unsupported(other)),
        };
        super::expect_len(buf.len(), self.packed_bytes())?;
        // `align_offset` may decline (it never does for u8 on these targets); unaligned
        // records are still correct, only slower.
        let skip = buf.as_ptr().align_offset(ALIGN).min(ALIGN - 1);
        let buf = buf
            .get_mut(skip..skip + self.records_bytes())
            .ok_or(QuantError::BadShape)?;
        let blocks = self.cols() / BLOCK;
        let src = self.bytes();
        let row_bytes = blocks * block_bytes;
        let zero = if dtype == DType::Q4_0 { 8 } else { 128 };
        for (rec, out) in buf.chunks_exact_mut(GROUP_BLOCK_BYTES).enumerate() {
            let (g, b) = (rec / blocks, rec % blocks);
            let (scales, weights) = out.split_at_mut(GROUP_ROWS * 4);
            for i in 0..GROUP_ROWS {
                let r = g * GROUP_ROWS + i;
                let block = src
                    .get(r * row_bytes + b * block_bytes..)
                    .and_then(|s| s.get(..block_bytes))
                    .filter(|_| r < self.rows());
                let (d, quants) = match block {
                    Some(block) => unsigned_quants(dtype, block),
                    None => (0.0, [zero; BLOCK]),
                };
                if let Some(s) = scales.get_mut(i * 4..i * 4 + 4) {
                    s.copy_from_slice(&d.to_le_bytes());
                }
                for (l, q4) in quants.chunks_exact(4).enumerate() {
                    let at = (l * GROUP_ROWS + i) * 4;
                    if let Some(dst) = weights.get_mut(at..at + 4) {
                        dst.copy_from_slice(q4);
                    }
                }
            }
        }
        Ok(PackedMatrix {
            dtype,
            rows: self.rows(),
            cols: self.cols(),
            data: buf,
        })
    }
}

/// A block's f32 scale and its 32 weights as unsigned bytes (`w + offset`).
fn unsigned_quants(dtype: DType, block: &[u8]) -> (f32, [u8; BLOCK]) {
    let d = leading_scale(block);
    let mut q = [0u8; BLOCK];
    if dtype == DType::Q4_0 {
        if let Ok(block) = <&[u8; q4_0::BLOCK_BYTES]>::try_from(block) {
            for (o, w) in q.iter_mut().zip(q4_0::quants(block)) {
                *o = (w + 8) as u8;
            }
        }
    } else {
        for (o, w) in q.iter_mut().zip(block.iter().skip(2)) {
            *o = w ^ 0x80;
        }
    }
    (d, q)
}

impl<'a> PackedMatrix<'a> {
    /// Element type of the weights before packing.
    pub fn dtype(&self) -> DType {
        self.dtype
    }

    /// Number of rows (outputs of a product).
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns (inputs of a product).
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Scratch bytes the products need to quantize their input.
    pub fn scratch_bytes(&self) -> usize {
        super::activation::activation_bytes(self.cols)
    }

    /// The `count` rows starting at row `start`, as a packed matrix: `start` must begin a
    /// row group and the rows end a group or the matrix (a group's rows share records).
    pub fn rows_view(&self, start: usize, count: usize) -> Option<PackedMatrix<'a>> {
        let end = start
            .checked_add(count)
            .filter(|e| *e <= self.rows && count > 0)?;
        if !start.is_multiple_of(GROUP_ROWS)
            || !(end.is_multiple_of(GROUP_ROWS) || end == self.rows)
        {
            return None;
        }
        let group_bytes = (self.cols / BLOCK) * GROUP_BLOCK_BYTES;
        let data = self
            .data
            .get(start / GROUP_ROWS * group_bytes..end.div_ceil(GROUP_ROWS) * group_bytes)?;
        Some(PackedMatrix {
            dtype: self.dtype,
            rows: count,
            cols: self.cols,
            data,
        })
    }

    /// `out = self x x`, quantizing `x` to Q8_0 in `scratch` first, with the fastest kernel
    /// here; bit-identical to [`MatrixView::matvec`] of the unpacked matrix.
    pub fn matvec(&self, x: &[f32], scratch: &mut [u8], out: &mut [f32]) -> Result<(), QuantError> {
        self.matvec_with(Kernel::best(), x, scratch, out)
    }

    /// [`PackedMatrix::matvec`] with a chosen kernel. Kernels without a packed fast path
    /// (all but `Avx512Vnni` and `Avx2Fma`), and inputs wider than 2,048 columns, run the
    /// portable packed loop; the bits are the same.
    pub fn matvec_with(
        &self,
        kernel: Kernel,
        x: &[f32],
        scratch: &mut [u8],
        out: &mut [f32],
    ) -> Result<(), QuantError> {
        super::expect_len(x.len(), self.cols)?;
        let xq = super::quantize_activation(x, scratch)?;
        self.matvec_quantized(kernel, &xq, out)
    }

    /// `out = self x xq` for an already quantized input.
    pub fn matvec_quantized(
        &self,
        kernel: Kernel,
        xq: &QuantizedActivation<'_>,
        out: &mut [f32],
    ) -> Result<(), QuantError> {
        super::expect_len(xq.len(), self.cols)?;
        super::expect_len(out.len(), self.rows)?;
        packed_matvec_unchecked(
            kernel.usable(),
            self.dtype,
            self.data,
            self.rows,
            xq.bytes(),
            xq.blocks(),
            out,
        );
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::quant::tests::weights_from;
    use proptest::prelude::*;
    use std::vec;

    #[test]
    fn pack_refuses_wrong_sizes_and_float_matrices() {
        let w = [0u8; 3 * 34];
        let m = MatrixView::new(DType::Q8_0, 3, 32, &w).unwrap();
        assert_eq!(m.packed_bytes(), GROUP_BLOCK_BYTES + ALIGN - 1);
        let mut short = [0u8; GROUP_BLOCK_BYTES + ALIGN - 2];
        assert!(matches!(
            m.pack_into(&mut short),
            Err(QuantError::Length { .. })
        ));
        let f = [0u8; 4 * 32];
        let mf = MatrixView::new(DType::F32, 1, 32, &f).unwrap();
        assert_eq!(mf.packed_bytes(), 0);
        assert_eq!(
            mf.pack_into(&mut []).unwrap_err(),
            QuantError::Unsupported(DType::F32)
        );
        let mut buf = vec![0u8; m.packed_bytes()];
        let p = m.pack_into(&mut buf).unwrap();
        let mut scratch = [0u8; 34];
        let mut out = [0.0f32; 2];
        assert!(p.matvec(&[0.0; 32], &mut scratch, &mut out).is_err());
        assert!(p.matvec(&[0.0; 31], &mut scratch, &mut [0.0; 3]).is_err());
    }

    #[test]
    fn row_views_keep_whole_groups_and_their_rows_bits() {
        let (rows, cols) = (40, 64);
        let bytes: std::vec::Vec<u8> = (0..rows * 2 * 18).map(|i| (i * 37 % 251) as u8).collect();
        let w = weights_from(DType::Q4_0, &bytes);
        let m = MatrixView::new(DType::Q4_0, rows, cols, &w).unwrap();
        let mut store = vec![0u8; m.packed_bytes()];
        let p = m.pack_into(&mut store).unwrap();
        let x: std::vec::Vec<f32> = (0..cols).map(|i| (i as f32 * 0.37).sin()).collect();
        let mut scratch = [0u8; 2 * 34];
        let mut all = [0.0f32; 40];
        m.matvec_with(Kernel::Reference, &x, &mut scratch, &mut all)
            .unwrap();
        // Whole groups, and the tail group up to the last row.
        for (start, count) in [(0, 16), (16, 16), (16, 24), (32, 8), (0, 40)] {
            let v = p.rows_view(start, count).unwrap();
            assert_eq!((v.rows(), v.cols()), (count, cols));
            for k in Kernel::ALL.into_iter().filter(|k| k.is_available()) {
                let mut got = [f32::NAN; 40];
                v.matvec_with(k, &x, &mut scratch, &mut got[..count])
                    .unwrap();
                for r in 0..count {
                    assert_eq!(
                        got[r].to_bits(),
                        all[start + r].to_bits(),
                        "{k:?} {start}+{r}"
                    );
                }
            }
        }
        // A group split, or rows past the end.
        for (start, count) in [(8, 8), (0, 20), (16, 0), (32, 9), (48, 16)] {
            assert!(p.rows_view(start, count).is_none(), "{start} {count}");
        }
    }

    proptest! {
        /// A packed matrix gives the unpacked reference's bits with every kernel, for row
        /// counts that fill one group, two groups, and leave tails, and widths on both
        /// sides of the kernels' small per-product state (8 blocks); weights include -128
        /// (Q8_0) and activations +-127 / -128.
        #[test]
        fn packed_equals_reference(
            rows in 1usize..=53,
            blocks in 1usize..=10,
            wbytes in prop::collection::vec(any::<u8>(), 53 * 10 * 34),
            x in prop::collection::vec(-50.0f32..50.0, 320),
            tiny in any::<bool>(),
            skew in 0usize..64,
        ) {
            let cols = blocks * BLOCK;
            let x: std::vec::Vec<f32> =
                x[..cols].iter().map(|v| if tiny { v * 1e-40 } else { *v }).collect();
            for dtype in [DType::Q8_0, DType::Q4_0] {
                let w = weights_from(dtype, &wbytes[..rows * blocks * dtype.block_bytes()]);
                let m = MatrixView::new(dtype, rows, cols, &w).unwrap();
                let mut scratch = [0u8; 10 * 34];
                let mut want = [0.0f32; 53];
                m.matvec_with(Kernel::Reference, &x, &mut scratch, &mut want[..rows]).unwrap();
                // Any start of the caller's buffer: the records align themselves.
                let mut store = vec![0u8; m.packed_bytes() + skew];
                let p = m.pack_into(&mut store[skew..]).unwrap();
                for k in Kernel::ALL.into_iter().filter(|k| k.is_available()) {
                    let mut got = [f32::NAN; 53];
                    p.matvec_with(k, &x, &mut scratch, &mut got[..rows]).unwrap();
                    for r in 0..rows {
                        prop_assert_eq!(got[r].to_bits(), want[r].to_bits(), "{:?} {:?} row {}", k, dtype, r);
                    }
                }
            }
        }
    }
}
