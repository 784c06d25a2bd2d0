//! A weight matrix as the motion model reads it: the container's ggml bytes in place (the
//! onboard way: nothing copied, flash read directly), or a copy repacked at load time into
//! the layout wide SIMD reads in straight lines (hosts; see `quant::packed`). Both give the
//! same bits, so a model's outputs do not depend on which one it holds.

use crate::quant::{Kernel, MatrixView, PackedMatrix, QuantError};

/// One weight matrix of the model.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Weights<'a> {
    /// The container's bytes.
    Plain(MatrixView<'a>),
    /// Repacked into caller memory.
    Packed(PackedMatrix<'a>),
}

impl<'a> Weights<'a> {
    /// `out = self x x` (see [`MatrixView::matvec_with`]).
    pub(crate) fn matvec_with(
        &self,
        kernel: Kernel,
        x: &[f32],
        scratch: &mut [u8],
        out: &mut [f32],
    ) -> Result<(), QuantError> {
        match self {
            Weights::Plain(m) => m.matvec_with(kernel, x, scratch, out),
            Weights::Packed(m) => m.matvec_with(kernel, x, scratch, out),
        }
    }

    /// `outs[t] = self x xs[t]` for two inputs (see [`MatrixView::matvec2_with`]; packed
    /// matrices run two products, with the same bits).
    pub(crate) fn matvec2_with(
        &self,
        kernel: Kernel,
        xs: [&[f32]; 2],
        scratch: &mut [u8],
        outs: [&mut [f32]; 2],
    ) -> Result<(), QuantError> {
        match self {
            Weights::Plain(m) => m.matvec2_with(kernel, xs, scratch, outs),
            Weights::Packed(m) => {
                let [out0, out1] = outs;
                m.matvec_with(kernel, xs[0], scratch, out0)?;
                m.matvec_with(kernel, xs[1], scratch, out1)
            }
        }
    }

    /// The `count` rows starting at `start` (for a packed matrix, whole row groups only).
    pub(crate) fn rows_view(&self, start: usize, count: usize) -> Option<Weights<'a>> {
        match self {
            Weights::Plain(m) => m.rows_view(start, count).map(Weights::Plain),
            Weights::Packed(m) => m.rows_view(start, count).map(Weights::Packed),
        }
    }

    /// The matrix as the container holds it, when this is still it.
    fn plain(&self) -> Option<&MatrixView<'a>> {
        match self {
            Weights::Plain(m) => Some(m),
            Weights::Packed(_) => None,
        }
    }

    /// Bytes [`Weights::pack`] takes from the buffer (0: kept as it is: float matrices,
    /// and matrices already packed).
    pub(crate) fn packed_bytes(&self) -> usize {
        self.plain().map_or(0, MatrixView::packed_bytes)
    }

    /// This matrix repacked into the front of `*buf` (which then holds the rest), or as it
    /// is when it has no packed form.
    pub(crate) fn pack<'b>(&self, buf: &mut &'b mut [u8]) -> Result<Weights<'b>, QuantError>
    where
        'a: 'b,
    {
        let Some(m) = self.plain() else {
            return Ok(*self);
        };
        let n = m.packed_bytes();
        if n == 0 {
            return Ok(Weights::Plain(*m));
        }
        let found = buf.len();
        let (mine, rest) = core::mem::take(buf)
            .split_at_mut_checked(n)
            .ok_or(QuantError::Length { expected: n, found })?;
        *buf = rest;
        Ok(Weights::Packed(m.pack_into(mine)?))
    }
}
