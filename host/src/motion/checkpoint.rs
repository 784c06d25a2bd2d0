//! Motion checkpoints: safetensors with the configuration, the tokenizer and the training
//! record in the metadata (the keys `drivelm-quantize` reads), written atomically.

use super::net::MotionNet;
use candle_core::{Device, Tensor};
use drivelm_core::container::ParamValue;
use drivelm_core::motion::MotionConfig;
use drivelm_core::tokenizer::TrajectoryTokenizer;
use safetensors::tensor::{Dtype, TensorView};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// Metadata key of the tokenizer (JSON).
pub const TOKENIZER_KEY: &str = "drivelm.tokenizer";
/// Metadata key of the container parameters (JSON object).
pub const PARAMS_KEY: &str = "drivelm.params";
/// Metadata key of the motion configuration (JSON).
pub const CONFIG_KEY: &str = "drivelm.motion_config";
/// Metadata key of the training record (JSON).
pub const TRAINING_KEY: &str = "drivelm.training";

/// Saves the model (f32) with its metadata.
pub fn save(path: &Path, net: &MotionNet, training: &serde_json::Value) -> anyhow::Result<()> {
    let tensors = net.tensors();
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
    let params: serde_json::Map<String, serde_json::Value> = net
        .config()
        .params()
        .iter()
        .map(|(k, v)| {
            let j = match v {
                ParamValue::U32(u) => serde_json::json!(u),
                ParamValue::F32(f) => serde_json::json!(f),
            };
            (k.to_string(), j)
        })
        .collect();
    let mut meta = HashMap::new();
    meta.insert(
        TOKENIZER_KEY.to_string(),
        serde_json::to_string(net.tokenizer())?,
    );
    meta.insert(
        PARAMS_KEY.to_string(),
        serde_json::Value::Object(params).to_string(),
    );
    meta.insert(CONFIG_KEY.to_string(), serde_json::to_string(net.config())?);
    meta.insert(TRAINING_KEY.to_string(), training.to_string());
    let bytes = safetensors::serialize(views, Some(meta))?;
    crate::atomic::write_atomic(path, |w| Ok(std::io::Write::write_all(w, &bytes)?))
}

/// A loaded checkpoint.
pub struct Checkpoint {
    /// The model.
    pub net: MotionNet,
    /// The training record.
    pub training: serde_json::Value,
}

/// Loads a checkpoint written by [`save`].
pub fn load(path: &Path) -> anyhow::Result<Checkpoint> {
    let file = path.display();
    let bytes = std::fs::read(path).map_err(|e| anyhow::anyhow!("{file}: cannot read: {e}"))?;
    let (_, meta) = safetensors::SafeTensors::read_metadata(&bytes)
        .map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
    let md = meta.metadata().clone().unwrap_or_default();
    let get = |k: &str| {
        md.get(k).ok_or_else(|| {
            anyhow::anyhow!("{file}: metadata `{k}` is missing (not a motion checkpoint)")
        })
    };
    let cfg: MotionConfig = serde_json::from_str(get(CONFIG_KEY)?)
        .map_err(|e| anyhow::anyhow!("{file}: `{CONFIG_KEY}`: {e}"))?;
    let tok: TrajectoryTokenizer = serde_json::from_str(get(TOKENIZER_KEY)?)
        .map_err(|e| anyhow::anyhow!("{file}: `{TOKENIZER_KEY}`: {e}"))?;
    let training = md
        .get(TRAINING_KEY)
        .and_then(|t| serde_json::from_str(t).ok())
        .unwrap_or(serde_json::Value::Null);
    let st = safetensors::SafeTensors::deserialize(&bytes)
        .map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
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
        tensors.insert(
            name.to_string(),
            Tensor::from_vec(v, view.shape(), &Device::Cpu)?,
        );
    }
    let net =
        MotionNet::from_tensors(cfg, tok, &tensors).map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
    Ok(Checkpoint { net, training })
}
