//! Writing quantized tensors: GGUF (through candle-core's writer, so that candle and ggml
//! tools read it) or the device container (through the core's writer). Both are written to
//! a temporary file and renamed, so a failed run leaves no partial output.

use crate::source::{ggml_dtype, PARAM_PREFIX, TOKENIZER_KEY};
use crate::QuantizedTensor;
use anyhow::{anyhow, Result};
use candle_core::quantized::{gguf_file, QStorage, QTensor};
use drivelm_core::container::{encoded_len, write_container, ParamSpec, ParamValue, TensorSpec};
use drivelm_core::TrajectoryTokenizer;
use std::borrow::Cow;
use std::io::Write;
use std::path::Path;

/// Writes a device container.
pub fn write_container_file(
    path: &Path,
    tensors: &[QuantizedTensor],
    params: &[(String, ParamValue)],
    tokenizer: &TrajectoryTokenizer,
) -> Result<usize> {
    let shapes: Vec<Vec<u32>> = tensors
        .iter()
        .map(|t| {
            t.shape
                .iter()
                .map(|d| {
                    u32::try_from(*d)
                        .map_err(|_| anyhow!("tensor `{}`: dimension {d} too large", t.name))
                })
                .collect()
        })
        .collect::<Result<_>>()?;
    let specs: Vec<TensorSpec<'_>> = tensors
        .iter()
        .zip(&shapes)
        .map(|(t, shape)| TensorSpec {
            name: &t.name,
            dtype: t.choice.dtype,
            shape,
            data: &t.bytes,
        })
        .collect();
    let pspecs: Vec<ParamSpec<'_>> = params
        .iter()
        .map(|(name, value)| ParamSpec {
            name,
            value: *value,
        })
        .collect();
    let n = encoded_len(&specs, &pspecs).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    let mut buf = vec![0u8; n];
    write_container(&mut buf, &specs, &pspecs, tokenizer)
        .map_err(|e| anyhow!("{}: {e}", path.display()))?;
    drivelm::atomic::write_atomic(path, |w| Ok(w.write_all(&buf)?))?;
    Ok(n)
}

/// Writes a GGUF file (version 2, 32-byte alignment, as candle-core writes it).
pub fn write_gguf_file(
    path: &Path,
    tensors: &[QuantizedTensor],
    params: &[(String, ParamValue)],
    tokenizer: Option<&TrajectoryTokenizer>,
    extra_metadata: &[(String, gguf_file::Value)],
) -> Result<()> {
    let dev = candle_core::Device::Cpu;
    let mut qtensors = Vec::with_capacity(tensors.len());
    for t in tensors {
        let storage =
            QStorage::from_data(Cow::Borrowed(&t.bytes), &dev, ggml_dtype(t.choice.dtype))
                .map_err(|e| anyhow!("tensor `{}`: {e}", t.name))?;
        let q = QTensor::new(storage, t.shape.as_slice())
            .map_err(|e| anyhow!("tensor `{}`: {e}", t.name))?;
        qtensors.push(q);
    }
    let mut meta: Vec<(String, gguf_file::Value)> = extra_metadata.to_vec();
    if let Some(tok) = tokenizer {
        meta.push((
            TOKENIZER_KEY.into(),
            gguf_file::Value::String(serde_json::to_string(tok)?),
        ));
    }
    for (name, v) in params {
        let value = match v {
            ParamValue::U32(u) => gguf_file::Value::U32(*u),
            ParamValue::F32(f) => gguf_file::Value::F32(*f),
        };
        meta.push((format!("{PARAM_PREFIX}{name}"), value));
    }
    let meta_refs: Vec<(&str, &gguf_file::Value)> =
        meta.iter().map(|(k, v)| (k.as_str(), v)).collect();
    let tensor_refs: Vec<(&str, &QTensor)> = tensors
        .iter()
        .map(|t| t.name.as_str())
        .zip(qtensors.iter())
        .collect();
    drivelm::atomic::write_atomic(path, |w| {
        // candle's writer needs Seek; build in memory, then stream out.
        let mut cursor = std::io::Cursor::new(Vec::new());
        gguf_file::write(&mut cursor, &meta_refs, &tensor_refs).map_err(|e| anyhow!("{e}"))?;
        w.write_all(cursor.get_ref())?;
        Ok(())
    })
}
