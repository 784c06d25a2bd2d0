//! Reading tensors to quantize: safetensors (f32, f16, bf16) or GGUF (any type candle reads).
//!
//! Model metadata travels with the weights: `drivelm.tokenizer` (the trajectory tokenizer
//! as JSON) and the hyper-parameters, as `drivelm.params` (a JSON object of numbers) in
//! safetensors metadata, or as `drivelm.param.<name>` u32 / f32 entries in GGUF.

use crate::policy::InputDType;
use anyhow::{anyhow, bail, Context, Result};
use candle_core::quantized::{gguf_file, GgmlDType};
use drivelm_core::container::ParamValue;
use drivelm_core::quant::DType;
use drivelm_core::TrajectoryTokenizer;
use std::path::{Path, PathBuf};

/// Metadata key of the trajectory tokenizer.
pub const TOKENIZER_KEY: &str = "drivelm.tokenizer";
/// Safetensors metadata key of the hyper-parameters (JSON object).
pub const PARAMS_KEY: &str = "drivelm.params";
/// GGUF metadata key prefix of one hyper-parameter.
pub const PARAM_PREFIX: &str = "drivelm.param.";

/// One input tensor, as f32 values (and its original bytes when already in a type the
/// core stores, so that an unchanged type is copied bit for bit).
#[derive(Debug, Clone)]
pub struct SourceTensor {
    /// Name.
    pub name: String,
    /// Dimensions, outermost first.
    pub shape: Vec<usize>,
    /// The input type.
    pub input_dtype: InputDType,
    /// The values.
    pub values: Vec<f32>,
    /// Original bytes, when the input type is one of the core's.
    pub raw: Option<(DType, Vec<u8>)>,
}

/// Where the tensors came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SourceFormat {
    /// safetensors
    Safetensors,
    /// GGUF
    Gguf,
}

/// Everything read from an input file.
#[derive(Debug, Clone)]
pub struct Source {
    /// The file.
    pub path: PathBuf,
    /// Its format.
    pub format: SourceFormat,
    /// Tensors in file order.
    pub tensors: Vec<SourceTensor>,
    /// The trajectory tokenizer, when the file carries one.
    pub tokenizer: Option<TrajectoryTokenizer>,
    /// Hyper-parameters, in file order.
    pub params: Vec<(String, ParamValue)>,
    /// Other GGUF metadata (written back to GGUF outputs).
    pub gguf_metadata: Vec<(String, gguf_file::Value)>,
}

/// Reads `path`, telling the format by its first bytes.
pub fn read_source(path: &Path) -> Result<Source> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    if bytes.starts_with(b"GGUF") {
        read_gguf(path, &bytes)
    } else {
        read_safetensors(path, &bytes)
    }
}

fn param_from_json(path: &Path, name: &str, v: &serde_json::Value) -> Result<ParamValue> {
    if let Some(u) = v.as_u64() {
        let u = u32::try_from(u)
            .map_err(|_| anyhow!("{}: parameter `{name}`: {u} exceeds u32", path.display()))?;
        return Ok(ParamValue::U32(u));
    }
    match v.as_f64() {
        Some(f) if (f as f32).is_finite() => Ok(ParamValue::F32(f as f32)),
        _ => bail!(
            "{}: parameter `{name}`: expected a number, found {v}",
            path.display()
        ),
    }
}

/// Parses `drivelm.params` JSON into parameters.
pub fn params_from_json(path: &Path, text: &str) -> Result<Vec<(String, ParamValue)>> {
    let v: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| anyhow!("{}: metadata `{PARAMS_KEY}`: {e}", path.display()))?;
    let obj = v.as_object().ok_or_else(|| {
        anyhow!(
            "{}: metadata `{PARAMS_KEY}` must be a JSON object",
            path.display()
        )
    })?;
    obj.iter()
        .map(|(k, v)| Ok((k.clone(), param_from_json(path, k, v)?)))
        .collect()
}

/// Parses a tokenizer from JSON.
pub fn tokenizer_from_json(path: &Path, text: &str) -> Result<TrajectoryTokenizer> {
    serde_json::from_str(text).map_err(|e| anyhow!("{}: `{TOKENIZER_KEY}`: {e}", path.display()))
}

fn read_safetensors(path: &Path, bytes: &[u8]) -> Result<Source> {
    use safetensors::{tensor::Metadata, Dtype, SafeTensors};
    let file = path.display();
    let (_, meta): (usize, Metadata) = SafeTensors::read_metadata(bytes)
        .map_err(|e| anyhow!("{file}: not a safetensors or GGUF file: {e}"))?;
    let st = SafeTensors::deserialize(bytes).map_err(|e| anyhow!("{file}: {e}"))?;
    let mut tensors = Vec::new();
    for name in meta.offset_keys() {
        let view = st
            .tensor(&name)
            .map_err(|e| anyhow!("{file}: tensor `{name}`: {e}"))?;
        let data = view.data();
        let (input_dtype, values, raw) = match view.dtype() {
            Dtype::F32 => (
                InputDType::F32,
                data.chunks_exact(4)
                    .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                    .collect(),
                Some((DType::F32, data.to_vec())),
            ),
            Dtype::F16 => (
                InputDType::F16,
                data.chunks_exact(2)
                    .map(|b| drivelm_core::quant::f16::decode([b[0], b[1]]))
                    .collect(),
                Some((DType::F16, data.to_vec())),
            ),
            Dtype::BF16 => (
                InputDType::Bf16,
                data.chunks_exact(2)
                    .map(|b| half::bf16::from_le_bytes([b[0], b[1]]).to_f32())
                    .collect::<Vec<f32>>(),
                None,
            ),
            other => bail!(
                "{file}: tensor `{name}` (dtype): {other:?} is not supported (f32, f16, bf16 are)"
            ),
        };
        tensors.push(SourceTensor {
            name,
            shape: view.shape().to_vec(),
            input_dtype,
            values,
            raw,
        });
    }
    let md = meta.metadata().clone().unwrap_or_default();
    let tokenizer = md
        .get(TOKENIZER_KEY)
        .map(|t| tokenizer_from_json(path, t))
        .transpose()?;
    let params = md
        .get(PARAMS_KEY)
        .map(|t| params_from_json(path, t))
        .transpose()?
        .unwrap_or_default();
    Ok(Source {
        path: path.to_path_buf(),
        format: SourceFormat::Safetensors,
        tensors,
        tokenizer,
        params,
        gguf_metadata: Vec::new(),
    })
}

/// The core type of a ggml type, when the core stores it.
pub fn core_dtype(t: GgmlDType) -> Option<DType> {
    match t {
        GgmlDType::F32 => Some(DType::F32),
        GgmlDType::F16 => Some(DType::F16),
        GgmlDType::Q4_0 => Some(DType::Q4_0),
        GgmlDType::Q8_0 => Some(DType::Q8_0),
        _ => None,
    }
}

/// The ggml type of a core type.
pub fn ggml_dtype(t: DType) -> GgmlDType {
    match t {
        DType::F32 => GgmlDType::F32,
        DType::F16 => GgmlDType::F16,
        DType::Q4_0 => GgmlDType::Q4_0,
        DType::Q8_0 => GgmlDType::Q8_0,
    }
}

fn read_gguf(path: &Path, bytes: &[u8]) -> Result<Source> {
    let file = path.display();
    let mut cursor = std::io::Cursor::new(bytes);
    let content =
        gguf_file::Content::read(&mut cursor).map_err(|e| anyhow!("{file}: bad GGUF: {e}"))?;
    let mut infos: Vec<(&String, &gguf_file::TensorInfo)> = content.tensor_infos.iter().collect();
    infos.sort_by_key(|(_, i)| i.offset);
    let dev = candle_core::Device::Cpu;
    let mut tensors = Vec::new();
    for (name, info) in infos {
        let q = info
            .read(&mut cursor, content.tensor_data_offset, &dev)
            .map_err(|e| anyhow!("{file}: tensor `{name}`: {e}"))?;
        let values: Vec<f32> = q
            .dequantize(&dev)
            .and_then(|t| t.flatten_all())
            .and_then(|t| t.to_vec1())
            .map_err(|e| anyhow!("{file}: tensor `{name}`: cannot dequantize: {e}"))?;
        let core = core_dtype(info.ggml_dtype);
        let raw = match core {
            Some(d) => Some((
                d,
                q.data()
                    .map_err(|e| anyhow!("{file}: tensor `{name}`: {e}"))?
                    .into_owned(),
            )),
            None => None,
        };
        let input_dtype = match core {
            Some(DType::F16) => InputDType::F16,
            Some(d) if d.is_quantized() => InputDType::Quantized(d),
            _ => InputDType::F32,
        };
        tensors.push(SourceTensor {
            name: name.clone(),
            shape: info.shape.dims().to_vec(),
            input_dtype,
            values,
            raw,
        });
    }
    let mut meta: Vec<(String, gguf_file::Value)> = content
        .metadata
        .iter()
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    meta.sort_by(|a, b| a.0.cmp(&b.0));
    let mut tokenizer = None;
    let mut params = Vec::new();
    let mut rest = Vec::new();
    for (k, v) in meta {
        if k == TOKENIZER_KEY {
            let text = v.to_string().map_err(|e| anyhow!("{file}: `{k}`: {e}"))?;
            tokenizer = Some(tokenizer_from_json(path, text)?);
        } else if let Some(name) = k.strip_prefix(PARAM_PREFIX) {
            let value = match &v {
                gguf_file::Value::U32(u) => ParamValue::U32(*u),
                gguf_file::Value::F32(f) if f.is_finite() => ParamValue::F32(*f),
                other => {
                    bail!("{file}: metadata `{k}`: expected u32 or finite f32, found {other:?}")
                }
            };
            params.push((name.to_string(), value));
        } else if k != "general.alignment" {
            rest.push((k, v));
        }
    }
    Ok(Source {
        path: path.to_path_buf(),
        format: SourceFormat::Gguf,
        tensors,
        tokenizer,
        params,
        gguf_metadata: rest,
    })
}
