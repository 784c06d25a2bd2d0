//! `drivelm-quantize inspect FILE`: the header of a device container or a GGUF file.

use anyhow::{anyhow, Context, Result};
use candle_core::quantized::gguf_file;
use drivelm_core::container::{Container, ParamValue};
use std::fmt::Write;
use std::path::Path;

/// A human-readable description of the header of `path`.
pub fn inspect(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    if bytes.starts_with(b"GGUF") {
        inspect_gguf(path, &bytes)
    } else if bytes.starts_with(&drivelm_core::container::MAGIC) {
        inspect_container(path, &bytes)
    } else {
        Err(anyhow!(
            "{}: neither a GGUF file nor a DriveLM-RS container",
            path.display()
        ))
    }
}

fn inspect_container(path: &Path, bytes: &[u8]) -> Result<String> {
    let c = Container::parse(bytes).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    let mut s = String::new();
    let tok = c.tokenizer();
    let (x, y) = (tok.x_axis(), tok.y_axis());
    writeln!(
        s,
        "{}: DriveLM-RS model container v{}",
        path.display(),
        drivelm_core::container::VERSION
    )?;
    writeln!(s, "  bytes      {}", bytes.len())?;
    writeln!(s, "  crc32      {:#010x}", c.crc())?;
    writeln!(
        s,
        "  tokenizer  x [{}, {}] m in {} bins, y [{}, {}] m in {} bins, ids from {}",
        x.min(),
        x.max(),
        x.bins(),
        y.min(),
        y.max(),
        y.bins(),
        tok.layout().offset
    )?;
    writeln!(s, "  params     {}", c.param_count())?;
    for p in c.params() {
        match p.value {
            ParamValue::U32(v) => writeln!(s, "    {:<28} u32 {v}", p.name)?,
            ParamValue::F32(v) => writeln!(s, "    {:<28} f32 {v}", p.name)?,
        }
    }
    writeln!(s, "  tensors    {}", c.tensor_count())?;
    writeln!(
        s,
        "    {:<36} {:<6} {:<14} {:>10}",
        "name", "dtype", "shape", "bytes"
    )?;
    for t in c.tensors() {
        writeln!(
            s,
            "    {:<36} {:<6} {:<14} {:>10}",
            t.name,
            t.dtype.name(),
            format!("{:?}", t.shape()),
            t.data.len()
        )?;
    }
    Ok(s)
}

fn inspect_gguf(path: &Path, bytes: &[u8]) -> Result<String> {
    let mut cursor = std::io::Cursor::new(bytes);
    let content = gguf_file::Content::read(&mut cursor)
        .map_err(|e| anyhow!("{}: bad GGUF: {e}", path.display()))?;
    let version = match content.magic {
        gguf_file::VersionedMagic::GgufV1 => 1,
        gguf_file::VersionedMagic::GgufV2 => 2,
        gguf_file::VersionedMagic::GgufV3 => 3,
    };
    let mut s = String::new();
    writeln!(s, "{}: GGUF v{version}", path.display())?;
    writeln!(s, "  bytes      {}", bytes.len())?;
    let mut meta: Vec<_> = content.metadata.iter().collect();
    meta.sort_by(|a, b| a.0.cmp(b.0));
    writeln!(s, "  metadata   {}", meta.len())?;
    for (k, v) in meta {
        let shown = match v {
            gguf_file::Value::String(t) if t.len() > 80 => format!(
                "\"{}...\" ({} bytes)",
                &t[..t.floor_char_boundary(80)],
                t.len()
            ),
            gguf_file::Value::Array(a) => format!("[{} values]", a.len()),
            other => format!("{other:?}"),
        };
        writeln!(s, "    {k:<36} {shown}")?;
    }
    let mut infos: Vec<_> = content.tensor_infos.iter().collect();
    infos.sort_by_key(|(_, i)| i.offset);
    writeln!(s, "  tensors    {}", infos.len())?;
    writeln!(
        s,
        "    {:<36} {:<6} {:<14} {:>10}",
        "name", "dtype", "shape", "offset"
    )?;
    for (name, info) in infos {
        writeln!(
            s,
            "    {:<36} {:<6} {:<14} {:>10}",
            name,
            format!("{:?}", info.ggml_dtype).to_lowercase(),
            format!("{:?}", info.shape.dims()),
            info.offset
        )?;
    }
    Ok(s)
}
