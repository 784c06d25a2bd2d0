//! Zero-copy views of weight matrices and vectors stored as bytes (in flash on a device),
//! and matrix-vector products.

use super::block::{Block, BlockQ4_0, BlockQ8_0};
use super::kernels::{matvec_unchecked, Kernel};
use super::{
    activation, f16, f16_bits_to_f32, q4_0, q8_0, DType, QuantError, QuantizedActivation, BLOCK,
};

/// A `rows x cols` row-major matrix of `dtype`, borrowed as bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MatrixView<'a> {
    dtype: DType,
    rows: usize,
    cols: usize,
    data: &'a [u8],
}

/// A vector of `dtype`, borrowed as bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VectorView<'a> {
    dtype: DType,
    len: usize,
    data: &'a [u8],
}

fn element(dtype: DType, data: &[u8], i: usize) -> Option<f32> {
    match dtype {
        DType::F32 => crate::bytes::f32_le(data, i.checked_mul(4)?),
        DType::F16 => crate::bytes::u16_le(data, i.checked_mul(2)?).map(f16_bits_to_f32),
        DType::Q8_0 => {
            let block = BlockQ8_0::first(data.get(i / BLOCK * q8_0::BLOCK_BYTES..)?)?;
            Some(f32::from(*block.qs.get(i % BLOCK)?) * block.scale())
        }
        DType::Q4_0 => {
            let block = BlockQ4_0::first(data.get(i / BLOCK * q4_0::BLOCK_BYTES..)?)?;
            Some(f32::from(*block.quants().get(i % BLOCK)?) * block.scale())
        }
    }
}

impl<'a> VectorView<'a> {
    /// A view of `len` values; `data` must hold exactly that many.
    pub fn new(dtype: DType, len: usize, data: &'a [u8]) -> Result<Self, QuantError> {
        let need = dtype
            .bytes_for(len)
            .ok_or(QuantError::NotBlockAligned { len })?;
        super::expect_len(data.len(), need)?;
        Ok(VectorView { dtype, len, data })
    }

    /// Element type.
    pub fn dtype(&self) -> DType {
        self.dtype
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True for an empty vector.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Value `i`, dequantized.
    pub fn get(&self, i: usize) -> Option<f32> {
        (i < self.len)
            .then(|| element(self.dtype, self.data, i))
            .flatten()
    }

    /// The little-endian bytes of each value of an f32 vector (the norm weights), or
    /// `None` for other types: a loop over them needs no per-element type dispatch.
    pub fn f32_bytes(&self) -> Option<&'a [[u8; 4]]> {
        (self.dtype == DType::F32).then_some(self.data.as_chunks::<4>().0)
    }

    /// Dequantizes every value into `out` (`len` values), a block at a time.
    pub fn to_f32(&self, out: &mut [f32]) -> Result<(), QuantError> {
        super::expect_len(out.len(), self.len)?;
        match self.dtype {
            DType::Q8_0 => q8_0::dequantize_into(self.data, out),
            DType::Q4_0 => q4_0::dequantize_into(self.data, out),
            DType::F32 => {
                for (o, b) in out.iter_mut().zip(self.data.chunks_exact(4)) {
                    if let [a, b, c, d] = b {
                        *o = f32::from_le_bytes([*a, *b, *c, *d]);
                    }
                }
                Ok(())
            }
            DType::F16 => {
                for (o, b) in out.iter_mut().zip(self.data.chunks_exact(2)) {
                    if let [a, b] = b {
                        *o = f16::decode([*a, *b]);
                    }
                }
                Ok(())
            }
        }
    }
}

impl<'a> MatrixView<'a> {
    /// A view of a `rows x cols` matrix; `data` must hold exactly that, and quantized rows
    /// must be whole blocks.
    pub fn new(dtype: DType, rows: usize, cols: usize, data: &'a [u8]) -> Result<Self, QuantError> {
        if rows == 0 || cols == 0 {
            return Err(QuantError::BadShape);
        }
        let row_bytes = dtype
            .bytes_for(cols)
            .ok_or(QuantError::NotBlockAligned { len: cols })?;
        let need = row_bytes.checked_mul(rows).ok_or(QuantError::BadShape)?;
        super::expect_len(data.len(), need)?;
        Ok(MatrixView {
            dtype,
            rows,
            cols,
            data,
        })
    }

    /// Element type.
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

    /// The raw bytes.
    pub fn bytes(&self) -> &'a [u8] {
        self.data
    }

    fn row_bytes(&self) -> usize {
        // `rows` is never 0 (refused by `new`); `max` keeps the division panic-free anyway.
        self.data.len() / self.rows.max(1)
    }

    /// Row `r` as a vector view.
    pub fn row(&self, r: usize) -> Option<VectorView<'a>> {
        let n = self.row_bytes();
        let data = self
            .data
            .get(r.checked_mul(n)?..r.checked_mul(n)?.checked_add(n)?)?;
        Some(VectorView {
            dtype: self.dtype,
            len: self.cols,
            data,
        })
    }

    /// The `count` rows starting at row `start`, as a matrix (rows are contiguous).
    pub fn rows_view(&self, start: usize, count: usize) -> Option<MatrixView<'a>> {
        let n = self.row_bytes();
        let end = start
            .checked_add(count)
            .filter(|e| *e <= self.rows && count > 0)?;
        let data = self.data.get(start * n..end * n)?;
        Some(MatrixView {
            dtype: self.dtype,
            rows: count,
            cols: self.cols,
            data,
        })
    }

    /// Scratch bytes [`MatrixView::matvec`] needs to quantize its input.
    pub fn scratch_bytes(&self) -> usize {
        if self.dtype.is_quantized() {
            activation::activation_bytes(self.cols)
        } else {
            0
        }
    }

    /// `out = self x x` with the fastest kernel here. Quantized matrices quantize `x` to
    /// Q8_0 in `scratch` first ([`MatrixView::scratch_bytes`]), as ggml does; F32 and F16
    /// matrices accumulate in f32, left to right.
    pub fn matvec(&self, x: &[f32], scratch: &mut [u8], out: &mut [f32]) -> Result<(), QuantError> {
        self.matvec_with(Kernel::best(), x, scratch, out)
    }

    /// `outs[t] = self x xs[t]` for two inputs, each with the bits of
    /// [`MatrixView::matvec_with`]; `scratch` holds both quantized inputs (twice
    /// [`MatrixView::scratch_bytes`]). Where a kernel has a batched product (the Cortex-M
    /// DSP one for Q4_0) each weight block is read and unpacked once for both.
    pub fn matvec2_with(
        &self,
        kernel: Kernel,
        xs: [&[f32]; 2],
        scratch: &mut [u8],
        outs: [&mut [f32]; 2],
    ) -> Result<(), QuantError> {
        let [x0, x1] = xs;
        let [out0, out1] = outs;
        if !self.dtype.is_quantized() {
            self.matvec_with(kernel, x0, scratch, out0)?;
            return self.matvec_with(kernel, x1, scratch, out1);
        }
        for (x, out) in [(x0, &*out0), (x1, &*out1)] {
            super::expect_len(x.len(), self.cols)?;
            super::expect_len(out.len(), self.rows)?;
        }
        let half = activation::activation_bytes(self.cols);
        let found = scratch.len();
        let (s0, rest) = scratch
            .split_at_mut_checked(half)
            .ok_or(QuantError::Length {
                expected: 2 * half,
                found,
            })?;
        let xq0 = super::quantize_activation(x0, s0)?;
        let xq1 = super::quantize_activation(x1, rest)?;
        super::kernels::matvec2_unchecked(
            kernel.usable(),
            self.dtype,
            self.data,
            self.rows,
            [xq0.bytes(), xq1.bytes()],
            xq0.blocks(),
            [out0, out1],
        );
        Ok(())
    }

    /// [`MatrixView::matvec`] with a chosen kernel (the reference when it is unavailable).
    pub fn matvec_with(
        &self,
        kernel: Kernel,
        x: &[f32],
        scratch: &mut [u8],
        out: &mut [f32],
    ) -> Result<(), QuantError> {
        super::expect_len(x.len(), self.cols)?;
        super::expect_len(out.len(), self.rows)?;
        if self.dtype.is_quantized() {
            let xq = super::quantize_activation(x, scratch)?;
            self.matvec_quantized(kernel, &xq, out)
        } else {
            for (r, o) in out.iter_mut().enumerate() {
                let mut acc = 0.0f32;
                for (c, v) in x.iter().enumerate() {
                    acc += element(self.dtype, self.data, r * self.cols + c).unwrap_or(0.0) * v;
                }
                *o = acc;
            }
            Ok(())
        }
    }

    /// `out = self x xq` for a quantized matrix and an already quantized input (reuse one
    /// quantized input for several matrices of the same width).
    pub fn matvec_quantized(
        &self,
        kernel: Kernel,
        xq: &QuantizedActivation<'_>,
        out: &mut [f32],
    ) -> Result<(), QuantError> {
        if !self.dtype.is_quantized() {
            return Err(QuantError::Unsupported(self.dtype));
        }
        super::expect_len(xq.len(), self.cols)?;
        super::expect_len(out.len(), self.rows)?;
        matvec_unchecked(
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

    /// The float reference: dequantized weights times the unquantized `x`, accumulated in
    /// f64 (the figure quantization error is measured against).
    pub fn matvec_f64_reference(&self, x: &[f32], out: &mut [f64]) -> Result<(), QuantError> {
        super::expect_len(x.len(), self.cols)?;
        super::expect_len(out.len(), self.rows)?;
        for (r, o) in out.iter_mut().enumerate() {
            let mut acc = 0.0f64;
            for (c, v) in x.iter().enumerate() {
                let w = element(self.dtype, self.data, r * self.cols + c).unwrap_or(0.0);
                acc += f64::from(w) * f64::from(*v);
            }
            *o = acc;
        }
        Ok(())
    }
}
