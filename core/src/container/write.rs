//! Writing a container into caller memory (no allocation), the exact inverse of the parser.

use super::error::ContainerError;
use super::parse::ParamValue;
use super::CRC32;
use super::{
    align_up, ALIGN, HEADER_LEN, MAGIC, MAX_NAME_LEN, MAX_PARAMS, MAX_RANK, MAX_TENSORS,
    PARAM_RECORD_LEN, TENSOR_RECORD_LEN, TRAILER_LEN, VERSION,
};
use crate::quant::DType;
use crate::tokenizer::TrajectoryTokenizer;

/// A tensor to store.
#[derive(Clone, Copy, Debug)]
pub struct TensorSpec<'a> {
    /// Unique name (1 to 128 bytes).
    pub name: &'a str,
    /// Element type of `data`.
    pub dtype: DType,
    /// Dimensions, outermost first (rank 1 to 4).
    pub shape: &'a [u32],
    /// Encoded data (`dtype.bytes_for(elements)` bytes).
    pub data: &'a [u8],
}

/// A parameter to store.
#[derive(Clone, Copy, Debug)]
pub struct ParamSpec<'a> {
    /// Unique name (1 to 128 bytes).
    pub name: &'a str,
    /// Value (an f32 must be finite).
    pub value: ParamValue,
}

fn spec_err(what: &'static str) -> ContainerError {
    ContainerError::InvalidSpec(what)
}

fn check_name(name: &str) -> Result<(), ContainerError> {
    if name.is_empty() || name.len() > MAX_NAME_LEN {
        Err(spec_err("a name is empty or longer than 128 bytes"))
    } else {
        Ok(())
    }
}

fn check(tensors: &[TensorSpec<'_>], params: &[ParamSpec<'_>]) -> Result<(), ContainerError> {
    if tensors.len() > MAX_TENSORS {
        return Err(spec_err("more than 256 tensors"));
    }
    if params.len() > MAX_PARAMS {
        return Err(spec_err("more than 128 parameters"));
    }
    for (i, t) in tensors.iter().enumerate() {
        check_name(t.name)?;
        if tensors.iter().take(i).any(|o| o.name == t.name) {
            return Err(spec_err("two tensors share a name"));
        }
        if t.shape.is_empty() || t.shape.len() > MAX_RANK || t.shape.contains(&0) {
            return Err(spec_err(
                "tensor rank must be 1..=4 with non-zero dimensions",
            ));
        }
        let elements = t
            .shape
            .iter()
            .try_fold(1usize, |a, d| a.checked_mul(*d as usize))
            .ok_or(spec_err("tensor element count overflows"))?;
        if t.dtype.is_quantized()
            && t.shape
                .last()
                .is_some_and(|d| !(*d as usize).is_multiple_of(32))
        {
            return Err(spec_err(
                "quantized tensor's last dimension is not a multiple of 32",
            ));
        }
        if t.dtype.bytes_for(elements) != Some(t.data.len()) {
            return Err(spec_err("tensor data size does not match shape and dtype"));
        }
    }
    for (i, p) in params.iter().enumerate() {
        check_name(p.name)?;
        if params.iter().take(i).any(|o| o.name == p.name) {
            return Err(spec_err("two parameters share a name"));
        }
        if let ParamValue::F32(v) = p.value {
            if !v.is_finite() {
                return Err(spec_err("f32 parameter is not finite"));
            }
        }
    }
    Ok(())
}

/// Where everything goes.
struct Layout {
    strings_len: usize,
    payload_offset: usize,
    payload_len: usize,
    file_len: usize,
}

fn layout(tensors: &[TensorSpec<'_>], params: &[ParamSpec<'_>]) -> Result<Layout, ContainerError> {
    check(tensors, params)?;
    let strings_len: usize = tensors.iter().map(|t| t.name.len()).sum::<usize>()
        + params.iter().map(|p| p.name.len()).sum::<usize>();
    let tables_end = HEADER_LEN
        + TENSOR_RECORD_LEN * tensors.len()
        + PARAM_RECORD_LEN * params.len()
        + strings_len;
    let payload_offset = align_up(tables_end).ok_or(spec_err("too large"))?;
    let mut payload_len = 0usize;
    for t in tensors {
        payload_len = align_up(payload_len)
            .and_then(|p| p.checked_add(t.data.len()))
            .ok_or(spec_err("too large"))?;
    }
    let file_len = payload_offset
        .checked_add(payload_len)
        .and_then(|n| n.checked_add(TRAILER_LEN))
        .filter(|n| u32::try_from(*n).is_ok())
        .ok_or(spec_err("container larger than 4 GiB"))?;
    Ok(Layout {
        strings_len,
        payload_offset,
        payload_len,
        file_len,
    })
}

/// Bytes [`write_container`] will write.
pub fn encoded_len(
    tensors: &[TensorSpec<'_>],
    params: &[ParamSpec<'_>],
) -> Result<usize, ContainerError> {
    layout(tensors, params).map(|l| l.file_len)
}

/// Copies `src` to `out[at..]` (bounds were established by the layout).
fn put(out: &mut [u8], at: usize, src: &[u8]) {
    if let Some(dst) = out.get_mut(at..at + src.len()) {
        dst.copy_from_slice(src);
    }
}

/// Writes a container into `out` and returns its length. `out` must hold at least
/// [`encoded_len`] bytes; the rest is left untouched.
pub fn write_container(
    out: &mut [u8],
    tensors: &[TensorSpec<'_>],
    params: &[ParamSpec<'_>],
    tokenizer: &TrajectoryTokenizer,
) -> Result<usize, ContainerError> {
    let l = layout(tensors, params)?;
    let buf = out
        .get_mut(..l.file_len)
        .ok_or(ContainerError::BufferTooSmall { needed: l.file_len })?;
    buf.fill(0);
    let u32_of = |v: usize| (v as u32).to_le_bytes();

    put(buf, 0, &MAGIC);
    put(buf, 4, &VERSION.to_le_bytes());
    put(buf, 8, &u32_of(l.file_len));
    put(buf, 12, &u32_of(tensors.len()));
    put(buf, 16, &u32_of(params.len()));
    put(buf, 20, &u32_of(l.strings_len));
    put(buf, 24, &u32_of(l.payload_offset));
    put(buf, 28, &u32_of(l.payload_len));
    let (x, y) = (tokenizer.x_axis(), tokenizer.y_axis());
    put(buf, 32, &x.min().to_le_bytes());
    put(buf, 36, &x.max().to_le_bytes());
    put(buf, 40, &x.bins().to_le_bytes());
    put(buf, 42, &y.bins().to_le_bytes());
    put(buf, 44, &y.min().to_le_bytes());
    put(buf, 48, &y.max().to_le_bytes());
    put(buf, 52, &tokenizer.layout().offset.to_le_bytes());

    let strings_at =
        HEADER_LEN + TENSOR_RECORD_LEN * tensors.len() + PARAM_RECORD_LEN * params.len();
    let mut name_off = 0usize;
    let mut data_off = 0usize;
    for (i, t) in tensors.iter().enumerate() {
        let rec = HEADER_LEN + i * TENSOR_RECORD_LEN;
        put(buf, rec, &u32_of(name_off));
        put(buf, rec + 4, &(t.name.len() as u16).to_le_bytes());
        put(
            buf,
            rec + 6,
            &[t.dtype.ggml_id() as u8, t.shape.len() as u8],
        );
        for (k, d) in t.shape.iter().enumerate() {
            put(buf, rec + 8 + 4 * k, &d.to_le_bytes());
        }
        data_off = align_up(data_off).unwrap_or(data_off);
        put(buf, rec + 24, &u32_of(data_off));
        put(buf, rec + 28, &u32_of(t.data.len()));
        put(buf, strings_at + name_off, t.name.as_bytes());
        put(buf, l.payload_offset + data_off, t.data);
        name_off += t.name.len();
        data_off += t.data.len();
    }
    for (i, p) in params.iter().enumerate() {
        let rec = HEADER_LEN + tensors.len() * TENSOR_RECORD_LEN + i * PARAM_RECORD_LEN;
        put(buf, rec, &u32_of(name_off));
        put(buf, rec + 4, &(p.name.len() as u16).to_le_bytes());
        let (kind, bits) = match p.value {
            ParamValue::U32(v) => (0u8, v),
            ParamValue::F32(v) => (1u8, v.to_bits()),
        };
        put(buf, rec + 6, &[kind, 0]);
        put(buf, rec + 8, &bits.to_le_bytes());
        put(buf, strings_at + name_off, p.name.as_bytes());
        name_off += p.name.len();
    }
    debug_assert_eq!(ALIGN, 32);
    let body_end = l.file_len - TRAILER_LEN;
    let crc = CRC32.checksum(buf.get(..body_end).unwrap_or(&[]));
    put(buf, body_end, &crc.to_le_bytes());
    Ok(l.file_len)
}
