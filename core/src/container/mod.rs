//! The model container: how a quantized model sits in a device's flash.
//!
//! Version 1, all integers little-endian:
//!
//! ```text
//! offset  size  field
//!      0     4  magic "DLMC"
//!      4     2  version (1)
//!      6     2  flags (0; reserved)
//!      8     4  file_len: total bytes, CRC trailer included
//!     12     4  tensor_count (<= 256)
//!     16     4  param_count (<= 128)
//!     20     4  strings_len: bytes of the name table
//!     24     4  payload_offset (a multiple of 32)
//!     28     4  payload_len
//!     32    32  trajectory tokenizer: x_min f32, x_max f32, x_bins u16, y_bins u16,
//!               y_min f32, y_max f32, token offset u32, 8 zero bytes
//!     64  32*T  tensor records: name_off u32, name_len u16, dtype u8 (ggml id), rank u8,
//!               dims [u32; 4] (outermost first, unused dims 0), data_off u32 (from the
//!               payload start, a multiple of 32), data_len u32
//!      .  12*P  parameter records: name_off u32, name_len u16, kind u8 (0 u32, 1 f32),
//!               0 u8, value u32 (bits)
//!      .     S  name table (UTF-8, concatenated)
//!      .        zero padding to payload_offset
//! payload_offset  tensor data in record order, each 32-byte aligned, zero padding between
//! file_len-4  4  CRC-32 (ISO-HDLC) of bytes [0, file_len - 4)
//! ```
//!
//! Tensors are stored in record order and may not overlap; names are unique. The parser
//! ([`Container::parse`]) checks every field and every bound before handing out a view,
//! and never reads outside the slice or loops over an unchecked count.

mod error;
mod parse;
mod write;

pub(crate) use error::name_buf;
pub use error::{ContainerError, NameBuf};
pub use parse::{Container, Param, ParamValue, TensorInfo};
pub use write::{encoded_len, write_container, ParamSpec, TensorSpec};

/// File magic.
pub const MAGIC: [u8; 4] = *b"DLMC";
/// Format version this code reads and writes.
pub const VERSION: u16 = 1;
/// Fixed header size.
pub const HEADER_LEN: usize = 64;
/// Size of one tensor record.
pub const TENSOR_RECORD_LEN: usize = 32;
/// Size of one parameter record.
pub const PARAM_RECORD_LEN: usize = 12;
/// Alignment of the payload and of every tensor.
pub const ALIGN: usize = 32;
/// Most tensors a container may list.
pub const MAX_TENSORS: usize = 256;
/// Most parameters a container may list.
pub const MAX_PARAMS: usize = 128;
/// Longest tensor or parameter name, bytes.
pub const MAX_NAME_LEN: usize = 128;
/// Highest tensor rank.
pub const MAX_RANK: usize = 4;
/// Size of the CRC trailer.
pub const TRAILER_LEN: usize = 4;
/// The trailer's checksum: CRC-32/ISO-HDLC (the zlib polynomial), which every tool can
/// recompute (`zlib.crc32`, `crc32` on the command line).
pub const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// Rounds `n` up to a multiple of [`ALIGN`].
pub(crate) fn align_up(n: usize) -> Option<usize> {
    n.checked_add(ALIGN - 1).map(|v| v / ALIGN * ALIGN)
}

#[cfg(test)]
mod tests;
