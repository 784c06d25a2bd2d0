//! The quantized blocks as types: ggml's `block_q8_0` and `block_q4_0` (`ggml-common.h`:
//! an f16 scale `d`, then the quants), one `#[repr(C)]` struct each. Both are byte aligned,
//! so a block is read in place at any address (flash, a memory-mapped file, a network
//! buffer) without copying, and a slice of bytes is a slice of blocks when its length is.

// bytemuck's derives implement its marker traits (`unsafe impl Pod`); they refuse, at
// compile time, any struct with padding or a field that is not plain data.
#![allow(unsafe_code)]

use super::{f16, BLOCK};
use bytemuck::{Pod, Zeroable};

/// A Q8_0 block: 32 signed 8-bit quants, value = q x d.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Pod, Zeroable)]
pub struct BlockQ8_0 {
    /// The scale, f16 little-endian.
    pub d: [u8; 2],
    /// The quants, in element order.
    pub qs: [i8; BLOCK],
}

/// A Q4_0 block: byte j holds element j in its low nibble and element j + 16 in its high
/// nibble; value = (nibble - 8) x d.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Pod, Zeroable)]
pub struct BlockQ4_0 {
    /// The scale, f16 little-endian.
    pub d: [u8; 2],
    /// The nibbles.
    pub qs: [u8; BLOCK / 2],
}

// ggml's sizes (`static_assert(sizeof(block_q8_0) == sizeof(ggml_half) + QK8_0)` and the
// Q4_0 one): 34 and 18 bytes, and no alignment beyond a byte.
const _: () = assert!(core::mem::size_of::<BlockQ8_0>() == 2 + BLOCK);
const _: () = assert!(core::mem::size_of::<BlockQ4_0>() == 2 + BLOCK / 2);
const _: () = assert!(core::mem::align_of::<BlockQ8_0>() == 1);
const _: () = assert!(core::mem::align_of::<BlockQ4_0>() == 1);

/// What both block types share: their size, their scale, and reading them from bytes.
pub trait Block: Pod {
    /// Bytes per block.
    const BYTES: usize = core::mem::size_of::<Self>();

    /// The scale's f16 bytes.
    fn scale_bytes(&self) -> [u8; 2];

    /// The scale.
    fn scale(&self) -> f32 {
        f16::decode(self.scale_bytes())
    }

    /// The block at the start of `bytes`, if `bytes` holds one.
    fn first(bytes: &[u8]) -> Option<&Self> {
        bytes
            .get(..Self::BYTES)
            .and_then(|b| bytemuck::try_from_bytes(b).ok())
    }

    /// `bytes` as blocks, if its length is a whole number of blocks.
    fn slice(bytes: &[u8]) -> Option<&[Self]> {
        bytemuck::try_cast_slice(bytes).ok()
    }
}

impl Block for BlockQ8_0 {
    fn scale_bytes(&self) -> [u8; 2] {
        self.d
    }
}

impl Block for BlockQ4_0 {
    fn scale_bytes(&self) -> [u8; 2] {
        self.d
    }
}

impl BlockQ4_0 {
    /// The 32 signed quants (nibble - 8), in element order.
    pub fn quants(&self) -> [i8; BLOCK] {
        let mut out = [0i8; BLOCK];
        let (lo, hi) = out.split_at_mut(BLOCK / 2);
        for ((l, h), b) in lo.iter_mut().zip(hi.iter_mut()).zip(self.qs) {
            *l = (b & 0x0F) as i8 - 8;
            *h = (b >> 4) as i8 - 8;
        }
        out
    }
}

/// The scale of the block at the start of `bytes` (both formats open with it), or 0 when
/// `bytes` is shorter than a scale: the kernels' callers have checked the lengths, so that
/// case only keeps them free of panicking branches.
pub(crate) fn leading_scale(bytes: &[u8]) -> f32 {
    match bytes {
        [a, b, ..] => f16::decode([*a, *b]),
        _ => 0.0,
    }
}
