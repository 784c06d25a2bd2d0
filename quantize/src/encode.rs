//! Encoding f32 values to a type's bytes and back, with the core's ggml-exact formats.

use drivelm_core::quant::{f16, q4_0, q8_0, DType, QuantError};

/// `values` encoded as `dtype` (quantized types need a whole number of 32-value blocks).
pub fn encode(values: &[f32], dtype: DType) -> Result<Vec<u8>, QuantError> {
    let n = dtype
        .bytes_for(values.len())
        .ok_or(QuantError::NotBlockAligned { len: values.len() })?;
    let mut out = vec![0u8; n];
    match dtype {
        DType::Q8_0 => q8_0::quantize_into(values, &mut out)?,
        DType::Q4_0 => q4_0::quantize_into(values, &mut out)?,
        DType::F16 => {
            for (dst, v) in out.chunks_exact_mut(2).zip(values) {
                dst.copy_from_slice(&f16::encode(*v));
            }
        }
        DType::F32 => {
            for (dst, v) in out.chunks_exact_mut(4).zip(values) {
                dst.copy_from_slice(&v.to_le_bytes());
            }
        }
    }
    Ok(out)
}

/// The `len` values that `bytes` of `dtype` encode.
pub fn decode(bytes: &[u8], dtype: DType, len: usize) -> Result<Vec<f32>, QuantError> {
    let need = dtype
        .bytes_for(len)
        .ok_or(QuantError::NotBlockAligned { len })?;
    if bytes.len() != need {
        return Err(QuantError::Length {
            expected: need,
            found: bytes.len(),
        });
    }
    let mut out = vec![0.0f32; len];
    match dtype {
        DType::Q8_0 => q8_0::dequantize_into(bytes, &mut out)?,
        DType::Q4_0 => q4_0::dequantize_into(bytes, &mut out)?,
        DType::F16 => {
            for (o, b) in out.iter_mut().zip(bytes.chunks_exact(2)) {
                *o = f16::decode([b[0], b[1]]);
            }
        }
        DType::F32 => {
            for (o, b) in out.iter_mut().zip(bytes.chunks_exact(4)) {
                *o = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            }
        }
    }
    Ok(out)
}
