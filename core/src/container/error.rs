//! Everything that can be wrong with a container.

use crate::tokenizer::TokenError;

/// The first bytes of a name, for error messages (names in a damaged file may be garbage).
pub type NameBuf = heapless::String<48>;

/// Copies up to 48 bytes of `name` (cut at a character boundary).
pub(crate) fn name_buf(name: &str) -> NameBuf {
    let mut out = NameBuf::new();
    for ch in name.chars() {
        if out.push(ch).is_err() {
            break;
        }
    }
    out
}

/// Why a container was refused, with the offending tensor or parameter index.
#[derive(Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ContainerError {
    /// The data ends before `needed` bytes.
    Truncated {
        /// Bytes required.
        needed: usize,
        /// Bytes present.
        found: usize,
    },
    /// Bytes follow the declared end of the file.
    TrailingBytes {
        /// Declared length.
        declared: usize,
        /// Bytes present.
        found: usize,
    },
    /// Not a container.
    BadMagic,
    /// A version this code does not read.
    UnsupportedVersion(u16),
    /// Reserved flags or bytes are not zero.
    ReservedNotZero {
        /// Byte offset of the field.
        offset: usize,
    },
    /// More tensors than [`super::MAX_TENSORS`].
    TooManyTensors(u32),
    /// More parameters than [`super::MAX_PARAMS`].
    TooManyParams(u32),
    /// The tables do not fit before the payload, or the payload does not end at the trailer.
    BadLayout {
        /// What does not fit.
        what: &'static str,
    },
    /// The payload does not start at a multiple of 32.
    MisalignedPayload(u32),
    /// The trajectory tokenizer table is invalid.
    BadTokenizer(TokenError),
    /// A name lies outside the name table, is empty, too long or not UTF-8.
    BadName {
        /// "tensor" or "param".
        kind: &'static str,
        /// Record index.
        index: u16,
    },
    /// Two tensors or two parameters share a name.
    DuplicateName(NameBuf),
    /// A tensor's dtype id is not F32, F16, Q4_0 or Q8_0.
    UnknownDType {
        /// Tensor name.
        tensor: NameBuf,
        /// The ggml id found.
        id: u8,
    },
    /// Rank 0 or above 4, a zero dimension, a non-zero unused dimension, or an element count
    /// that overflows.
    BadShape(NameBuf),
    /// A quantized tensor whose last dimension is not a multiple of 32.
    NotBlockAligned(NameBuf),
    /// The stored size differs from shape x dtype.
    SizeMismatch {
        /// Tensor name.
        tensor: NameBuf,
        /// Bytes the shape needs.
        expected: usize,
        /// Bytes the record declares.
        found: usize,
    },
    /// A tensor does not start at a multiple of 32.
    MisalignedTensor(NameBuf),
    /// A tensor runs past the payload.
    TensorOutOfBounds(NameBuf),
    /// A tensor starts before the previous one ends (tensors must be stored in order).
    OverlappingTensors(NameBuf),
    /// A parameter kind other than u32 (0) or f32 (1), or a non-finite f32.
    BadParam(NameBuf),
    /// The CRC does not match the contents.
    CrcMismatch {
        /// CRC stored in the trailer.
        stored: u32,
        /// CRC of the contents.
        computed: u32,
    },
    /// A tensor the model needs is absent.
    MissingTensor(NameBuf),
    /// A tensor has the wrong dtype or shape for its use.
    WrongTensor {
        /// Tensor name.
        tensor: NameBuf,
        /// What was expected.
        expected: &'static str,
    },
    /// A parameter the model needs is absent or of the other kind.
    MissingParam(NameBuf),
    /// The output buffer is too small (writer).
    BufferTooSmall {
        /// Bytes needed.
        needed: usize,
    },
    /// A spec given to the writer is invalid (same checks as the parser).
    InvalidSpec(&'static str),
}

impl core::error::Error for ContainerError {}

impl core::fmt::Display for ContainerError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        use ContainerError::*;
        match self {
            Truncated { needed, found } => {
                write!(f, "truncated: {found} bytes, at least {needed} needed")
            }
            TrailingBytes { declared, found } => {
                write!(f, "{found} bytes but the header declares {declared}")
            }
            BadMagic => f.write_str("not a DriveLM-RS model container (bad magic)"),
            UnsupportedVersion(v) => write!(f, "container version {v} is not supported (1 is)"),
            ReservedNotZero { offset } => write!(f, "byte {offset}: reserved field is not zero"),
            TooManyTensors(n) => write!(f, "{n} tensors listed, at most 256 allowed"),
            TooManyParams(n) => write!(f, "{n} parameters listed, at most 128 allowed"),
            BadLayout { what } => write!(f, "bad layout: {what}"),
            MisalignedPayload(o) => write!(f, "payload offset {o} is not a multiple of 32"),
            BadTokenizer(e) => write!(f, "tokenizer table: {e}"),
            BadName { kind, index } => write!(f, "{kind} {index}: invalid name"),
            DuplicateName(n) => write!(f, "name `{n}` appears twice"),
            UnknownDType { tensor, id } => write!(f, "tensor `{tensor}`: unknown dtype id {id}"),
            BadShape(n) => write!(f, "tensor `{n}`: invalid shape"),
            NotBlockAligned(n) => {
                write!(f, "tensor `{n}`: last dimension is not a multiple of 32")
            }
            SizeMismatch {
                tensor,
                expected,
                found,
            } => write!(
                f,
                "tensor `{tensor}`: {found} bytes stored, shape and dtype need {expected}"
            ),
            MisalignedTensor(n) => write!(f, "tensor `{n}`: data not aligned to 32 bytes"),
            TensorOutOfBounds(n) => write!(f, "tensor `{n}`: data runs past the payload"),
            OverlappingTensors(n) => {
                write!(f, "tensor `{n}`: data overlaps the previous tensor")
            }
            BadParam(n) => write!(f, "parameter `{n}`: bad kind or value"),
            CrcMismatch { stored, computed } => write!(
                f,
                "CRC mismatch: stored {stored:#010x}, contents give {computed:#010x}"
            ),
            MissingTensor(n) => write!(f, "required tensor `{n}` is missing"),
            WrongTensor { tensor, expected } => write!(f, "tensor `{tensor}`: expected {expected}"),
            MissingParam(n) => write!(
                f,
                "required parameter `{n}` is missing or of the wrong kind"
            ),
            BufferTooSmall { needed } => {
                write!(f, "output buffer too small: {needed} bytes needed")
            }
            InvalidSpec(what) => write!(f, "invalid container spec: {what}"),
        }
    }
}
