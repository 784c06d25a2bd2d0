//! Element types of tensors, numbered as ggml / GGUF number them.

use super::BLOCK;

/// A tensor element type. Discriminants are the ggml type ids (as stored in GGUF).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum DType {
    /// 32-bit float.
    F32 = 0,
    /// 16-bit float (IEEE binary16).
    F16 = 1,
    /// 4-bit blocks: f16 scale + 16 bytes of nibbles (18 bytes per 32 values).
    Q4_0 = 2,
    /// 8-bit blocks: f16 scale + 32 x i8 (34 bytes per 32 values).
    Q8_0 = 8,
}

impl DType {
    /// All supported types.
    pub const ALL: [DType; 4] = [DType::F32, DType::F16, DType::Q4_0, DType::Q8_0];

    /// The type with ggml id `id`.
    pub fn from_ggml(id: u32) -> Option<DType> {
        DType::ALL.into_iter().find(|d| *d as u32 == id)
    }

    /// The ggml id.
    pub const fn ggml_id(self) -> u32 {
        self as u32
    }

    /// Lower-case name (`q4_0`, `q8_0`, `f16`, `f32`).
    pub const fn name(self) -> &'static str {
        match self {
            DType::F32 => "f32",
            DType::F16 => "f16",
            DType::Q4_0 => "q4_0",
            DType::Q8_0 => "q8_0",
        }
    }

    /// The type named `name` (case-insensitive).
    pub fn from_name(name: &str) -> Option<DType> {
        DType::ALL
            .into_iter()
            .find(|d| d.name().eq_ignore_ascii_case(name))
    }

    /// Values per storage unit (a block for quantized types).
    pub const fn block_values(self) -> usize {
        match self {
            DType::F32 | DType::F16 => 1,
            DType::Q4_0 | DType::Q8_0 => BLOCK,
        }
    }

    /// Bytes per storage unit.
    pub const fn block_bytes(self) -> usize {
        match self {
            DType::F32 => 4,
            DType::F16 => 2,
            DType::Q4_0 => super::q4_0::BLOCK_BYTES,
            DType::Q8_0 => super::q8_0::BLOCK_BYTES,
        }
    }

    /// Whether this is a block-quantized type.
    pub const fn is_quantized(self) -> bool {
        matches!(self, DType::Q4_0 | DType::Q8_0)
    }

    /// Bytes needed for `values` values, or `None` when `values` is not a whole number of
    /// blocks or the size overflows.
    pub fn bytes_for(self, values: usize) -> Option<usize> {
        if !values.is_multiple_of(self.block_values()) {
            return None;
        }
        (values / self.block_values()).checked_mul(self.block_bytes())
    }
}
