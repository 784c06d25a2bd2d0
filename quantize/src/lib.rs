//! # drivelm-quantize
//!
//! Turns float weights into the quantized tensors the onboard runtime executes: reads
//! safetensors (f32, f16, bf16) or GGUF, chooses a type per tensor ([`policy`]), quantizes
//! with the no_std core's ggml-exact block formats ([`encode`]), measures the error
//! ([`stats`]) and writes GGUF or the device container ([`sink`]).
//! [`inspect`] prints the header of either output format.

#![deny(missing_docs)]

pub mod encode;
pub mod inspect;
pub mod policy;
pub mod report;
pub mod sink;
pub mod source;
pub mod stats;

pub use policy::{Choice, Policy};
pub use source::{read_source, Source, SourceTensor};

use anyhow::Result;
use std::path::Path;

/// One tensor after quantization.
#[derive(Debug, Clone)]
pub struct QuantizedTensor {
    /// Name (kept from the input).
    pub name: String,
    /// Dimensions, outermost first.
    pub shape: Vec<usize>,
    /// The type chosen and why.
    pub choice: Choice,
    /// Encoded bytes.
    pub bytes: Vec<u8>,
    /// Error of the encoding against the input values.
    pub stats: stats::ErrorStats,
}

/// Quantizes every tensor of `source` by `policy`, reporting progress through `progress`
/// (called with the tensor index after each tensor).
pub fn quantize_all(
    source: &Source,
    policy: &Policy,
    mut progress: impl FnMut(usize),
) -> Result<Vec<QuantizedTensor>> {
    let mut out = Vec::with_capacity(source.tensors.len());
    for (i, t) in source.tensors.iter().enumerate() {
        let choice = policy.choose(&t.name, &t.shape, t.input_dtype)?;
        let bytes = match &t.raw {
            // Same type in and out: keep the bytes exactly.
            Some((dtype, raw)) if *dtype == choice.dtype => raw.clone(),
            _ => encode::encode(&t.values, choice.dtype)
                .map_err(|e| anyhow::anyhow!("tensor `{}`: {e}", t.name))?,
        };
        let decoded = encode::decode(&bytes, choice.dtype, t.values.len())
            .map_err(|e| anyhow::anyhow!("tensor `{}`: {e}", t.name))?;
        let stats = stats::ErrorStats::measure(&t.values, &decoded);
        out.push(QuantizedTensor {
            name: t.name.clone(),
            shape: t.shape.clone(),
            choice,
            bytes,
            stats,
        });
        progress(i);
    }
    Ok(out)
}

/// The output format, from the file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputFormat {
    /// `.gguf`
    Gguf,
    /// `.dlmc`: the device container.
    Container,
}

impl OutputFormat {
    /// The format of `path` by its extension.
    pub fn of(path: &Path) -> Result<OutputFormat> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
        {
            Some(e) if e == "gguf" => Ok(OutputFormat::Gguf),
            Some(e) if e == "dlmc" => Ok(OutputFormat::Container),
            _ => anyhow::bail!(
                "{}: output must end in .gguf (GGUF) or .dlmc (device container)",
                path.display()
            ),
        }
    }
}
