//! The sizes of the packed weight layout (see `packed` for the layout itself), shared by the
//! packer and by the kernels that read it, so that neither depends on the other.

use super::{DType, BLOCK};

/// Rows side by side in one group.
pub const GROUP_ROWS: usize = 16;

/// Bytes of one row group's record for one block: 16 scales, then the weights.
pub const GROUP_BLOCK_BYTES: usize = GROUP_ROWS * 4 + GROUP_ROWS * BLOCK;

/// Alignment of the packed records inside the caller's buffer: a cache line, so that no
/// 64-byte vector load straddles two (which costs about 15 % at 128 x 512).
pub const ALIGN: usize = 64;

/// The offset that makes weights unsigned: Q8_0 128, Q4_0 8 (as `log2`).
pub(crate) fn offset_shift(dtype: DType) -> u32 {
    if dtype == DType::Q4_0 {
        3
    } else {
        7
    }
}
