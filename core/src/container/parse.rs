//! Zero-copy parsing and validation of a container held in memory (flash on a device).

use super::error::{name_buf, ContainerError};
use super::CRC32;
use super::{
    ALIGN, HEADER_LEN, MAGIC, MAX_NAME_LEN, MAX_PARAMS, MAX_RANK, MAX_TENSORS, PARAM_RECORD_LEN,
    TENSOR_RECORD_LEN, TRAILER_LEN, VERSION,
};
use crate::bytes::{array, f32_le, u16_le, u32_le};
use crate::quant::{DType, MatrixView, VectorView};
use crate::tokenizer::{AxisBins, TrajectoryTokenizer};

/// A validated container, borrowing the bytes it was parsed from.
#[derive(Clone, Copy, Debug)]
pub struct Container<'a> {
    tensor_table: &'a [u8],
    param_table: &'a [u8],
    strings: &'a [u8],
    payload: &'a [u8],
    tokenizer: TrajectoryTokenizer,
    crc: u32,
}

/// One tensor of a container: its name, type, shape and bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TensorInfo<'a> {
    /// Name.
    pub name: &'a str,
    /// Element type.
    pub dtype: DType,
    /// Rank (1 to 4).
    pub rank: u8,
    /// Dimensions, outermost first; entries past `rank` are 0.
    pub dims: [u32; MAX_RANK],
    /// The data (borrowed from the container).
    pub data: &'a [u8],
}

/// A parameter's value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamValue {
    /// An unsigned integer.
    U32(u32),
    /// A finite float.
    F32(f32),
}

/// One named model hyper-parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Param<'a> {
    /// Name.
    pub name: &'a str,
    /// Value.
    pub value: ParamValue,
}

fn field_u32(data: &[u8], at: usize) -> Result<u32, ContainerError> {
    u32_le(data, at).ok_or(ContainerError::Truncated {
        needed: at + 4,
        found: data.len(),
    })
}

fn to_usize(v: u32) -> usize {
    // u32 always fits in usize on the 32- and 64-bit targets this crate supports.
    v as usize
}

/// A name from the string table.
fn name_at<'a>(
    strings: &'a [u8],
    off: u32,
    len: u16,
    kind: &'static str,
    index: usize,
) -> Result<&'a str, ContainerError> {
    let bad = ContainerError::BadName {
        kind,
        index: index as u16,
    };
    let (off, len) = (to_usize(off), usize::from(len));
    if len == 0 || len > MAX_NAME_LEN {
        return Err(bad);
    }
    let bytes = off
        .checked_add(len)
        .and_then(|end| strings.get(off..end))
        .ok_or(bad.clone())?;
    core::str::from_utf8(bytes).map_err(|_| bad)
}

impl<'a> Container<'a> {
    /// Validates `data` completely (layout, every record, every bound, the CRC) and returns
    /// a view of it. Nothing is copied.
    pub fn parse(data: &'a [u8]) -> Result<Self, ContainerError> {
        let min = HEADER_LEN + TRAILER_LEN;
        if data.len() < min {
            return Err(ContainerError::Truncated {
                needed: min,
                found: data.len(),
            });
        }
        if array::<4>(data, 0) != Some(MAGIC) {
            return Err(ContainerError::BadMagic);
        }
        let version = u16_le(data, 4).unwrap_or(0);
        if version != VERSION {
            return Err(ContainerError::UnsupportedVersion(version));
        }
        if u16_le(data, 6) != Some(0) {
            return Err(ContainerError::ReservedNotZero { offset: 6 });
        }
        let file_len = to_usize(field_u32(data, 8)?);
        if data.len() < file_len {
            return Err(ContainerError::Truncated {
                needed: file_len,
                found: data.len(),
            });
        }
        if data.len() > file_len {
            return Err(ContainerError::TrailingBytes {
                declared: file_len,
                found: data.len(),
            });
        }
        let tensor_count = field_u32(data, 12)?;
        if to_usize(tensor_count) > MAX_TENSORS {
            return Err(ContainerError::TooManyTensors(tensor_count));
        }
        let param_count = field_u32(data, 16)?;
        if to_usize(param_count) > MAX_PARAMS {
            return Err(ContainerError::TooManyParams(param_count));
        }
        let strings_len = to_usize(field_u32(data, 20)?);
        let payload_offset_raw = field_u32(data, 24)?;
        let payload_offset = to_usize(payload_offset_raw);
        let payload_len = to_usize(field_u32(data, 28)?);
        if !payload_offset.is_multiple_of(ALIGN) {
            return Err(ContainerError::MisalignedPayload(payload_offset_raw));
        }

        let tensors_at = HEADER_LEN;
        let params_at = tensors_at + TENSOR_RECORD_LEN * to_usize(tensor_count);
        let strings_at = params_at + PARAM_RECORD_LEN * to_usize(param_count);
        let tables_end = strings_at
            .checked_add(strings_len)
            .ok_or(ContainerError::BadLayout {
                what: "name table too large",
            })?;
        if tables_end > payload_offset {
            return Err(ContainerError::BadLayout {
                what: "header tables overlap the payload",
            });
        }
        let body_end = file_len - TRAILER_LEN;
        if payload_offset.checked_add(payload_len) != Some(body_end) {
            return Err(ContainerError::BadLayout {
                what: "payload does not end at the CRC trailer",
            });
        }
        if data
            .get(tables_end..payload_offset)
            .is_none_or(|pad| pad.iter().any(|b| *b != 0))
        {
            return Err(ContainerError::ReservedNotZero { offset: tables_end });
        }
        let slice = |from: usize, to: usize| {
            data.get(from..to).ok_or(ContainerError::BadLayout {
                what: "table out of bounds",
            })
        };
        let tensor_table = slice(tensors_at, params_at)?;
        let param_table = slice(params_at, strings_at)?;
        let strings = slice(strings_at, tables_end)?;
        let payload = slice(payload_offset, body_end)?;

        let tokenizer = parse_tokenizer(data)?;
        let c = Container {
            tensor_table,
            param_table,
            strings,
            payload,
            tokenizer,
            crc: 0,
        };
        c.validate_tensors()?;
        c.validate_params()?;

        let stored = u32_le(data, body_end).unwrap_or(0);
        let computed = CRC32.checksum(data.get(..body_end).unwrap_or(&[]));
        if stored != computed {
            return Err(ContainerError::CrcMismatch { stored, computed });
        }
        Ok(Container { crc: stored, ..c })
    }

    /// The CRC-32 of the contents (an identity for logs).
    pub fn crc(&self) -> u32 {
        self.crc
    }

    /// The trajectory tokenizer the model was trained with.
    pub fn tokenizer(&self) -> TrajectoryTokenizer {
        self.tokenizer
    }

    /// Number of tensors.
    pub fn tensor_count(&self) -> usize {
        self.tensor_table.len() / TENSOR_RECORD_LEN
    }

    /// Number of parameters.
    pub fn param_count(&self) -> usize {
        self.param_table.len() / PARAM_RECORD_LEN
    }

    /// Decodes tensor record `index` without the cross-record checks (done by `parse`).
    fn tensor_at(&self, index: usize) -> Result<TensorInfo<'a>, ContainerError> {
        self.tensor_record(index).map(|(t, _)| t)
    }

    /// Tensor record `index` and the offset of its data in the payload.
    fn tensor_record(&self, index: usize) -> Result<(TensorInfo<'a>, usize), ContainerError> {
        let rec = self
            .tensor_table
            .get(index * TENSOR_RECORD_LEN..(index + 1) * TENSOR_RECORD_LEN)
            .ok_or(ContainerError::BadLayout {
                what: "tensor index",
            })?;
        let r32 = |at: usize| u32_le(rec, at).unwrap_or(0);
        let name_len = u16_le(rec, 4).unwrap_or(0);
        let name = name_at(self.strings, r32(0), name_len, "tensor", index)?;
        let dtype_id = rec.get(6).copied().unwrap_or(0xFF);
        let dtype = DType::from_ggml(u32::from(dtype_id)).ok_or(ContainerError::UnknownDType {
            tensor: name_buf(name),
            id: dtype_id,
        })?;
        let rank = rec.get(7).copied().unwrap_or(0);
        let dims = [r32(8), r32(12), r32(16), r32(20)];
        let bad_shape = || ContainerError::BadShape(name_buf(name));
        let r = usize::from(rank);
        if r == 0 || r > MAX_RANK {
            return Err(bad_shape());
        }
        let (used, unused) = dims.split_at(r);
        if used.contains(&0) || unused.iter().any(|d| *d != 0) {
            return Err(bad_shape());
        }
        let elements = used
            .iter()
            .try_fold(1usize, |acc, d| acc.checked_mul(to_usize(*d)))
            .ok_or_else(bad_shape)?;
        let last = used.last().copied().unwrap_or(0);
        if dtype.is_quantized() && !to_usize(last).is_multiple_of(crate::quant::BLOCK) {
            return Err(ContainerError::NotBlockAligned(name_buf(name)));
        }
        let expected = dtype.bytes_for(elements).ok_or_else(bad_shape)?;
        let (off, len) = (to_usize(r32(24)), to_usize(r32(28)));
        if len != expected {
            return Err(ContainerError::SizeMismatch {
                tensor: name_buf(name),
                expected,
                found: len,
            });
        }
        if off % ALIGN != 0 {
            return Err(ContainerError::MisalignedTensor(name_buf(name)));
        }
        let data = off
            .checked_add(len)
            .and_then(|end| self.payload.get(off..end))
            .ok_or_else(|| ContainerError::TensorOutOfBounds(name_buf(name)))?;
        Ok((
            TensorInfo {
                name,
                dtype,
                rank,
                dims,
                data,
            },
            off,
        ))
    }

    fn validate_tensors(&self) -> Result<(), ContainerError> {
        let mut end_of_previous = 0usize;
        for i in 0..self.tensor_count() {
            let (t, start) = self.tensor_record(i)?;
            if start < end_of_previous {
                return Err(ContainerError::OverlappingTensors(name_buf(t.name)));
            }
            end_of_previous = start + t.data.len();
            for j in 0..i {
                if self.tensor_at(j)?.name == t.name {
                    return Err(ContainerError::DuplicateName(name_buf(t.name)));
                }
            }
        }
        Ok(())
    }

    fn param_at(&self, index: usize) -> Result<Param<'a>, ContainerError> {
        let rec = self
            .param_table
            .get(index * PARAM_RECORD_LEN..(index + 1) * PARAM_RECORD_LEN)
            .ok_or(ContainerError::BadLayout {
                what: "parameter index",
            })?;
        let name = name_at(
            self.strings,
            u32_le(rec, 0).unwrap_or(0),
            u16_le(rec, 4).unwrap_or(0),
            "param",
            index,
        )?;
        let bits = u32_le(rec, 8).unwrap_or(0);
        let value = match (rec.get(6).copied(), rec.get(7).copied()) {
            (Some(0), Some(0)) => ParamValue::U32(bits),
            (Some(1), Some(0)) if f32::from_bits(bits).is_finite() => {
                ParamValue::F32(f32::from_bits(bits))
            }
            _ => return Err(ContainerError::BadParam(name_buf(name))),
        };
        Ok(Param { name, value })
    }

    fn validate_params(&self) -> Result<(), ContainerError> {
        for i in 0..self.param_count() {
            let p = self.param_at(i)?;
            for j in 0..i {
                if self.param_at(j)?.name == p.name {
                    return Err(ContainerError::DuplicateName(name_buf(p.name)));
                }
            }
        }
        Ok(())
    }

    /// Every tensor, in storage order.
    pub fn tensors(&self) -> impl Iterator<Item = TensorInfo<'a>> + '_ {
        (0..self.tensor_count()).filter_map(|i| self.tensor_at(i).ok())
    }

    /// Every parameter.
    pub fn params(&self) -> impl Iterator<Item = Param<'a>> + '_ {
        (0..self.param_count()).filter_map(|i| self.param_at(i).ok())
    }

    /// The tensor named `name`.
    pub fn tensor(&self, name: &str) -> Result<TensorInfo<'a>, ContainerError> {
        self.tensors()
            .find(|t| t.name == name)
            .ok_or_else(|| ContainerError::MissingTensor(name_buf(name)))
    }

    /// Checks that every tensor in `names` is present.
    pub fn require(&self, names: &[&str]) -> Result<(), ContainerError> {
        names.iter().try_for_each(|n| self.tensor(n).map(|_| ()))
    }

    /// The u32 parameter named `name`.
    pub fn param_u32(&self, name: &str) -> Result<u32, ContainerError> {
        match self.params().find(|p| p.name == name).map(|p| p.value) {
            Some(ParamValue::U32(v)) => Ok(v),
            _ => Err(ContainerError::MissingParam(name_buf(name))),
        }
    }

    /// The f32 parameter named `name`.
    pub fn param_f32(&self, name: &str) -> Result<f32, ContainerError> {
        match self.params().find(|p| p.name == name).map(|p| p.value) {
            Some(ParamValue::F32(v)) => Ok(v),
            _ => Err(ContainerError::MissingParam(name_buf(name))),
        }
    }
}

fn parse_tokenizer(data: &[u8]) -> Result<TrajectoryTokenizer, ContainerError> {
    let f = |at: usize| f32_le(data, at).unwrap_or(f32::NAN);
    let h = |at: usize| u16_le(data, at).unwrap_or(0);
    if data.get(56..64).is_none_or(|r| r.iter().any(|b| *b != 0)) {
        return Err(ContainerError::ReservedNotZero { offset: 56 });
    }
    let x =
        AxisBins::new(f(32), f(36), h(40)).map_err(|e| ContainerError::BadTokenizer(e.into()))?;
    let y =
        AxisBins::new(f(44), f(48), h(42)).map_err(|e| ContainerError::BadTokenizer(e.into()))?;
    TrajectoryTokenizer::new(x, y, u32_le(data, 52).unwrap_or(0))
        .map_err(ContainerError::BadTokenizer)
}

impl<'a> TensorInfo<'a> {
    /// The used dimensions.
    pub fn shape(&self) -> &[u32] {
        self.dims.get(..usize::from(self.rank)).unwrap_or(&[])
    }

    /// Number of values.
    pub fn elements(&self) -> usize {
        self.shape().iter().map(|d| to_usize(*d)).product()
    }

    /// The tensor as a matrix (rank 2: rows x cols).
    pub fn as_matrix(&self) -> Result<MatrixView<'a>, ContainerError> {
        let wrong = || ContainerError::WrongTensor {
            tensor: name_buf(self.name),
            expected: "a rank-2 matrix",
        };
        match self.shape() {
            [rows, cols] => {
                MatrixView::new(self.dtype, to_usize(*rows), to_usize(*cols), self.data)
                    .map_err(|_| wrong())
            }
            _ => Err(wrong()),
        }
    }

    /// The tensor as a vector (rank 1).
    pub fn as_vector(&self) -> Result<VectorView<'a>, ContainerError> {
        let wrong = || ContainerError::WrongTensor {
            tensor: name_buf(self.name),
            expected: "a rank-1 vector",
        };
        match self.shape() {
            [len] => VectorView::new(self.dtype, to_usize(*len), self.data).map_err(|_| wrong()),
            _ => Err(wrong()),
        }
    }
}
