//! Motion checkpoints: safetensors with the configuration, the tokenizer and the training
//! record in the metadata (the keys `drivelm-quantize` reads), written atomically.

use super::net::MotionNet;
use drivelm_core::container::ParamValue;
use drivelm_core::motion::MotionConfig;
use drivelm_core::tokenizer::TrajectoryTokenizer;
use std::collections::HashMap;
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
    crate::tensor_file::save(path, &net.tensors(), meta)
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
    let (tensors, md) = crate::tensor_file::load(path)?;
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
    let net =
        MotionNet::from_tensors(cfg, tok, &tensors).map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
    Ok(Checkpoint { net, training })
}
