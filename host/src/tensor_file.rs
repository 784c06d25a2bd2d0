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
    sorted_metadata(safetensors::serialize(views, Some(meta))?)
}

/// The safetensors bytes `bytes` with the header's metadata in key order. safetensors 0.8
/// writes its metadata map in `HashMap` order, which differs from run to run, so the same
/// tensors and metadata gave different files; a checkpoint should be the same bytes when
/// its contents are (a digest then names it, and a rebuild can be compared with the file).
fn sorted_metadata(bytes: Vec<u8>) -> anyhow::Result<Vec<u8>> {
    // The format: the header's length (u64, little endian), the JSON header, the data.
    const LEN: usize = 8;
    let n = bytes
        .get(..LEN)
        .and_then(|b| b.try_into().ok())
        .map(u64::from_le_bytes)
        .and_then(|n| usize::try_from(n).ok())
        .filter(|n| LEN + n <= bytes.len())
        .ok_or_else(|| anyhow::anyhow!("safetensors wrote no header"))?;
    let mut header: serde_json::Map<String, serde_json::Value> =
        serde_json::from_slice(&bytes[LEN..LEN + n])?;
    if let Some(serde_json::Value::Object(meta)) = header.get_mut("__metadata__") {
        meta.sort_keys();
    }
    let mut text = serde_json::to_vec(&header)?;
    // The data starts 8-byte aligned, as the crate pads it (with spaces).
    text.resize(text.len().next_multiple_of(8), b' ');
    let mut out = Vec::with_capacity(LEN + text.len() + bytes.len() - LEN - n);
    out.extend_from_slice(&(text.len() as u64).to_le_bytes());
    out.extend_from_slice(&text);
    out.extend_from_slice(&bytes[LEN + n..]);
    Ok(out)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_contents_give_the_same_bytes() {
        let t = |v: &[f32]| Tensor::from_vec(v.to_vec(), v.len(), &Device::Cpu).unwrap();
        let tensors: BTreeMap<String, Tensor> = [
            ("b".to_string(), t(&[1.0, -2.5, 3.25])),
            ("a".to_string(), t(&[0.5])),
        ]
        .into();
        // Two maps of the same pairs, filled in opposite orders (and each with its own
        // hash seed): the files they give were rarely equal before the header was sorted.
        let pairs: Vec<(String, String)> = (0..12)
            .map(|i| (format!("key{i:02}"), format!("value {i}")))
            .collect();
        let forward: HashMap<String, String> = pairs.iter().cloned().collect();
        let backward: HashMap<String, String> = pairs.iter().rev().cloned().collect();
        let one = to_bytes(&tensors, forward.clone()).unwrap();
        assert_eq!(one, to_bytes(&tensors, backward).unwrap());
        let header_len = u64::from_le_bytes(one[..8].try_into().unwrap()) as usize;
        assert_eq!(header_len % 8, 0);
        let header = std::str::from_utf8(&one[8..8 + header_len]).unwrap();
        let at: Vec<usize> = pairs.iter().map(|(k, _)| header.find(k).unwrap()).collect();
        assert!(at.windows(2).all(|w| w[0] < w[1]), "{header}");
        let (read, meta) = parse("t.safetensors", &one).unwrap();
        assert_eq!(meta, forward);
        assert_eq!(read.keys().collect::<Vec<_>>(), ["a", "b"]);
        assert_eq!(read["b"].to_vec1::<f32>().unwrap(), [1.0, -2.5, 3.25]);
    }
}
