//! f32 safetensors files with string metadata, written atomically: the checkpoints of the
//! motion model and of the local vision-language model.

use candle_core::{Device, Tensor};
use safetensors::tensor::{Dtype, TensorView};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// Writes `tensors` (as f32) with `meta` to `path`, atomically.
pub fn save(
    path: &Path,
    tensors: &BTreeMap<String, Tensor>,
    meta: HashMap<String, String>,
) -> anyhow::Result<()> {
    let bytes = to_bytes(tensors, meta)?;
    crate::atomic::write_atomic(path, |w| Ok(std::io::Write::write_all(w, &bytes)?))
}

/// The safetensors bytes of `tensors` (as f32) with `meta`.
pub fn to_bytes(
    tensors: &BTreeMap<String, Tensor>,
    meta: HashMap<String, String>,
) -> anyhow::Result<Vec<u8>> {
    let data: Vec<(String, Vec<usize>, Vec<u8>)> = tensors
        .iter()
        .map(|(n, t)| -> anyhow::Result<_> {
            let v: Vec<f32> = t.flatten_all()?.to_vec1()?;
            Ok((
                n.clone(),
                t.dims().to_vec(),
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ))
        })
        .collect::<anyhow::Result<_>>()?;
    let views: Vec<(String, TensorView<'_>)> = data
        .iter()
        .map(|(n, s, b)| Ok((n.clone(), TensorView::new(Dtype::F32, s.clone(), b)?)))
        .collect::<Result<_, safetensors::SafeTensorError>>()?;
    Ok(safetensors::serialize(views, Some(meta))?)
}

/// Reads a file written by [`save`]: its tensors and metadata; errors name the file and,
/// where one is at fault, the tensor.
pub fn load(path: &Path) -> anyhow::Result<(BTreeMap<String, Tensor>, HashMap<String, String>)> {
    let file = path.display();
    let bytes = std::fs::read(path).map_err(|e| anyhow::anyhow!("{file}: cannot read: {e}"))?;
    parse(&file.to_string(), &bytes)
}

/// [`load`] of bytes already read from `file` (named in the errors).
pub fn parse(
    file: &str,
    bytes: &[u8],
) -> anyhow::Result<(BTreeMap<String, Tensor>, HashMap<String, String>)> {
    let (_, meta) = safetensors::SafeTensors::read_metadata(bytes)
        .map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
    let md = meta.metadata().clone().unwrap_or_default();
    let st =
        safetensors::SafeTensors::deserialize(bytes).map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
    let mut tensors = BTreeMap::new();
    for (name, view) in st.iter() {
        if view.dtype() != Dtype::F32 {
            anyhow::bail!("{file}: tensor `{name}`: expected f32");
        }
        let v: Vec<f32> = view
            .data()
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        let t = Tensor::from_vec(v, view.shape(), &Device::Cpu)
            .map_err(|e| anyhow::anyhow!("{file}: tensor `{name}`: {e}"))?;
        tensors.insert(name.to_string(), t);
    }
    Ok((tensors, md))
}
