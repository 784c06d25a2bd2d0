//! The shape of the local model, one type for training and inference.

use anyhow::{bail, Result};
use serde::{Deserialize, Serialize};

/// The local vision-language model's hyper-parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct VlmConfig {
    /// Side of the square bird's-eye image, pixels (the generator's `bev::IMAGE_SIZE`).
    pub image_size: usize,
    /// Side of an image patch, pixels: each patch becomes one visual token.
    pub patch: usize,
    /// Width of every token's vector.
    pub d_model: usize,
    /// Transformer layers (shared by visual and text tokens: one decoder, a visual prefix).
    pub n_layers: usize,
    /// Attention heads.
    pub n_heads: usize,
    /// Hidden width of the feed-forward blocks.
    pub d_ff: usize,
    /// Text vocabulary (the tokenizer's size).
    pub vocab: usize,
    /// Text tokens a sequence may hold after the visual tokens (prompt and answer).
    pub max_text: usize,
}

/// Layers the shared tensor names can number (`layers.{0-9}.*`, the core's
/// `layer_tensor_name`).
pub const MAX_LAYERS: usize = 10;

/// RMS norm epsilon (as the motion model's).
pub const RMS_EPS: f32 = 1e-5;

impl VlmConfig {
    /// The model this project trains: 16 px patches give 256 visual tokens of 4 m x 4 m of
    /// road each; a behaviour question's graph context runs to about 2,000 text tokens.
    /// Sized for the budget of an hour of training on two CPU cores: a step of 4,096
    /// text positions takes about 2 s at this width (6 s at d = 192, 4 layers).
    pub fn small(vocab: usize) -> VlmConfig {
        VlmConfig {
            image_size: crate::gvqa_gen::bev::IMAGE_SIZE,
            patch: 16,
            d_model: 128,
            n_layers: 3,
            n_heads: 4,
            d_ff: 512,
            vocab,
            max_text: 2304,
        }
    }

    /// Patches per side.
    pub fn grid(&self) -> usize {
        self.image_size / self.patch
    }

    /// Visual tokens per image.
    pub fn visual_tokens(&self) -> usize {
        self.grid() * self.grid()
    }

    /// Values of one patch (3 colour channels).
    pub fn patch_values(&self) -> usize {
        3 * self.patch * self.patch
    }

    /// Width of one attention head.
    pub fn head_dim(&self) -> usize {
        self.d_model / self.n_heads
    }

    /// Checks that the shapes fit together.
    pub fn validate(&self) -> Result<()> {
        if self.patch == 0 || self.image_size == 0 || !self.image_size.is_multiple_of(self.patch) {
            bail!(
                "image size {} is not a whole number of {} px patches",
                self.image_size,
                self.patch
            );
        }
        if self.n_heads == 0 || !self.d_model.is_multiple_of(self.n_heads) {
            bail!(
                "d_model {} is not a multiple of {} heads",
                self.d_model,
                self.n_heads
            );
        }
        if self.n_layers > MAX_LAYERS {
            bail!(
                "{} layers: tensor names hold one digit (at most {MAX_LAYERS})",
                self.n_layers
            );
        }
        if self.n_layers == 0 || self.d_ff == 0 || self.vocab == 0 || self.max_text == 0 {
            bail!("layers, d_ff, vocabulary and max_text must be positive: {self:?}");
        }
        Ok(())
    }
}
