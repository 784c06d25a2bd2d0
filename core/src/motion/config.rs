//! The motion model's hyper-parameters, how they are stored in a container, and the names
//! of its tensors. The host trainer and the onboard runtime share this type, so a model is
//! described once.

use crate::collision::EgoFootprint;
use crate::container::{Container, ContainerError, ParamValue};
use crate::trajectory::HORIZON;

/// Most transformer layers.
pub const MAX_LAYERS: usize = 4;
/// Most agent slots shown to the model.
pub const MAX_AGENT_SLOTS: usize = 6;
/// Conditioning tokens before the agents: speed and steering behaviour, route command, ego
/// speed, acceleration and yaw rate (the layout `prefix` writes; here so that the
/// configuration owns its sizes and `prefix` depends on it, not the other way round).
pub const EGO_TOKENS: usize = 6;
/// Tokens per agent slot: kind, lateral cell, longitudinal cell.
pub const AGENT_TOKENS: usize = 3;
/// Largest model width.
pub const MAX_D_MODEL: usize = 256;
/// Largest MLP width.
pub const MAX_D_FF: usize = 1024;
/// Container format of the model's parameters and tensors.
pub const MODEL_FORMAT: u32 = 4;

/// The architecture: a pre-norm decoder-only transformer with learned positions, fused QKV
/// projection, ReLU MLP, RMSNorm, and the output head tied to the token embeddings.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct MotionConfig {
    /// Width (a multiple of 32, for the quantized blocks).
    pub d_model: usize,
    /// Layers.
    pub n_layers: usize,
    /// Attention heads (dividing `d_model`).
    pub n_heads: usize,
    /// MLP width (a multiple of 32).
    pub d_ff: usize,
    /// Agents shown to the model (the nearest ones).
    pub agent_slots: usize,
    /// RMSNorm epsilon.
    pub rms_eps: f32,
    /// Whether the model sees the ego state (speed, acceleration, yaw rate); the paper
    /// trains its open-loop models without it.
    pub use_ego_state: bool,
    /// The ego box relative to the trajectory's reference point (for the guard).
    pub footprint: EgoFootprint,
}

/// Why a configuration is unusable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ConfigError {
    /// A dimension is zero, too large, or not a multiple of 32.
    BadDimension(&'static str),
    /// `d_model` is not a multiple of `n_heads`.
    BadHeads,
    /// The footprint is not positive and finite.
    BadFootprint,
}

impl core::error::Error for ConfigError {}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ConfigError::BadDimension(d) => write!(f, "model dimension `{d}` is invalid"),
            ConfigError::BadHeads => f.write_str("d_model must be a multiple of n_heads"),
            ConfigError::BadFootprint => f.write_str("ego footprint must be positive and finite"),
        }
    }
}

/// The tensors of one layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayerTensor {
    /// RMSNorm weight before attention (d).
    AttnNorm,
    /// Fused query, key, value projection (3d x d).
    Wqkv,
    /// Attention output projection (d x d).
    Wo,
    /// RMSNorm weight before the MLP (d).
    MlpNorm,
    /// MLP up projection (d_ff x d).
    W1,
    /// MLP down projection (d x d_ff).
    W2,
}

impl LayerTensor {
    /// All of them, in storage order.
    pub const ALL: [LayerTensor; 6] = [
        LayerTensor::AttnNorm,
        LayerTensor::Wqkv,
        LayerTensor::Wo,
        LayerTensor::MlpNorm,
        LayerTensor::W1,
        LayerTensor::W2,
    ];

    const fn suffix(self) -> &'static str {
        match self {
            LayerTensor::AttnNorm => "attn_norm",
            LayerTensor::Wqkv => "wqkv",
            LayerTensor::Wo => "wo",
            LayerTensor::MlpNorm => "mlp_norm",
            LayerTensor::W1 => "w1",
            LayerTensor::W2 => "w2",
        }
    }
}

/// Name of the token embedding matrix (vocab x d; also the output head).
pub const TOK_EMBEDDINGS: &str = "tok_embeddings";
/// Name of the position embedding matrix (positions x d).
pub const POS_EMBEDDINGS: &str = "pos_embeddings";
/// Name of the final RMSNorm weight (d).
pub const FINAL_NORM: &str = "final_norm";

/// A tensor name that fits on the stack.
pub type TensorName = heapless::String<24>;

/// `layers.{layer}.{tensor}`.
pub fn layer_tensor_name(layer: usize, t: LayerTensor) -> TensorName {
    let mut s = TensorName::new();
    let digit = char::from(b'0' + (layer % 10) as u8);
    let _ = s.push_str("layers.");
    let _ = s.push(digit);
    let _ = s.push('.');
    let _ = s.push_str(t.suffix());
    s
}

impl Default for MotionConfig {
    fn default() -> Self {
        MotionConfig::DEFAULT
    }
}

impl MotionConfig {
    /// The shipped configuration: about 110 k parameters, sized for a Cortex-M4F at 20 Hz.
    pub const DEFAULT: MotionConfig = MotionConfig {
        d_model: 64,
        n_layers: 2,
        n_heads: 4,
        d_ff: 128,
        agent_slots: 2,
        rms_eps: 1e-5,
        use_ego_state: true,
        footprint: EgoFootprint::NUSCENES,
    };

    /// Checks dimensions and footprint.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let aligned = |v: usize, max: usize| v > 0 && v <= max && v.is_multiple_of(32);
        if !aligned(self.d_model, MAX_D_MODEL) {
            return Err(ConfigError::BadDimension("d_model"));
        }
        if !aligned(self.d_ff, MAX_D_FF) {
            return Err(ConfigError::BadDimension("d_ff"));
        }
        if self.n_layers == 0 || self.n_layers > MAX_LAYERS {
            return Err(ConfigError::BadDimension("n_layers"));
        }
        if self.agent_slots > MAX_AGENT_SLOTS {
            return Err(ConfigError::BadDimension("agent_slots"));
        }
        if self.n_heads == 0 || !self.d_model.is_multiple_of(self.n_heads) {
            return Err(ConfigError::BadHeads);
        }
        if !(self.rms_eps.is_finite() && self.rms_eps > 0.0) {
            return Err(ConfigError::BadDimension("rms_eps"));
        }
        let f = self.footprint;
        let ok = |v: f32| v.is_finite() && v > 0.0 && v < 50.0;
        if !ok(f.length)
            || !ok(f.width)
            || !f.center_offset.is_finite()
            || f.center_offset.abs() > 50.0
        {
            return Err(ConfigError::BadFootprint);
        }
        Ok(())
    }

    /// Width of one attention head.
    pub fn head_dim(&self) -> usize {
        self.d_model / self.n_heads.max(1)
    }

    /// Conditioning tokens before SOT: speed, steering, command, ego speed, acceleration,
    /// yaw rate, then three per agent slot.
    pub fn prefix_len(&self) -> usize {
        EGO_TOKENS + AGENT_TOKENS * self.agent_slots
    }

    /// Positions the model ever sees: the prefix, SOT and the first 11 bin tokens (the last
    /// bin is predicted, never fed back).
    pub fn positions(&self) -> usize {
        self.prefix_len() + 2 * HORIZON
    }

    /// The parameters stored in a container for this configuration.
    pub fn params(&self) -> [(&'static str, ParamValue); 11] {
        let u = |v: usize| ParamValue::U32(v as u32);
        [
            ("format", ParamValue::U32(MODEL_FORMAT)),
            ("d_model", u(self.d_model)),
            ("n_layers", u(self.n_layers)),
            ("n_heads", u(self.n_heads)),
            ("d_ff", u(self.d_ff)),
            ("agent_slots", u(self.agent_slots)),
            ("use_ego_state", u(usize::from(self.use_ego_state))),
            ("rms_eps", ParamValue::F32(self.rms_eps)),
            ("ego_length", ParamValue::F32(self.footprint.length)),
            ("ego_width", ParamValue::F32(self.footprint.width)),
            (
                "ego_center_offset",
                ParamValue::F32(self.footprint.center_offset),
            ),
        ]
    }

    /// Reads and validates the configuration stored in a container.
    pub fn from_container(c: &Container<'_>) -> Result<MotionConfig, ContainerError> {
        let u = |n: &str| c.param_u32(n).map(|v| v as usize);
        if c.param_u32("format")? != MODEL_FORMAT {
            return Err(ContainerError::WrongTensor {
                tensor: crate::container::NameBuf::new(),
                expected: "motion model format 3",
            });
        }
        let cfg = MotionConfig {
            d_model: u("d_model")?,
            n_layers: u("n_layers")?,
            n_heads: u("n_heads")?,
            d_ff: u("d_ff")?,
            agent_slots: u("agent_slots")?,
            rms_eps: c.param_f32("rms_eps")?,
            use_ego_state: c.param_u32("use_ego_state")? != 0,
            footprint: EgoFootprint {
                length: c.param_f32("ego_length")?,
                width: c.param_f32("ego_width")?,
                center_offset: c.param_f32("ego_center_offset")?,
            },
        };
        cfg.validate()
            .map_err(|_| ContainerError::InvalidSpec("motion model parameters out of range"))?;
        Ok(cfg)
    }
}
