//! Small models, tokenizers and images the local model's unit tests share.

use super::config::VlmConfig;
use super::tokenizer::{DriveTokenizer, TokenizerConfig};
use candle_core::Tensor;

/// A byte-level tokenizer trained on one yes/no question (about 280 tokens).
pub(crate) fn tokenizer() -> DriveTokenizer {
    let texts = vec!["Is the road clear? Yes. No.".to_string(); 4];
    DriveTokenizer::train(
        &texts,
        TokenizerConfig {
            vocab_size: 280,
            min_frequency: 2,
        },
    )
    .unwrap()
}

/// A model shape over 16 x 16 px images of four 8 px patches, two heads.
pub(crate) fn config(vocab: usize, d_model: usize, n_layers: usize, max_text: usize) -> VlmConfig {
    VlmConfig {
        image_size: 16,
        patch: 8,
        d_model,
        n_layers,
        n_heads: 2,
        d_ff: 2 * d_model,
        vocab,
        max_text,
    }
}

/// A deterministic pseudo-random image `(3, side, side)` with values in [-0.5, 0.5).
pub(crate) fn pixels(side: usize, seed: u32) -> Vec<f32> {
    (0..3 * side * side)
        .map(|i| {
            // Knuth's multiplicative hash of the index: cheap, well spread bits.
            let h = (i as u32 ^ seed).wrapping_mul(2_654_435_761);
            (h >> 8) as f32 / (1u32 << 24) as f32 - 0.5
        })
        .collect()
}

/// An 8-bit RGB PNG of `side` x `side` pixels, pixel `i`'s colour `rgb(i)`.
pub(crate) fn png(side: u32, rgb: impl Fn(u32) -> [u8; 3]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut e = png::Encoder::new(&mut out, side, side);
    e.set_color(png::ColorType::Rgb);
    e.set_depth(png::BitDepth::Eight);
    let data: Vec<u8> = (0..side * side).flat_map(rgb).collect();
    e.write_header().unwrap().write_image_data(&data).unwrap();
    out
}

/// The largest absolute difference between two tensors of one shape.
pub(crate) fn max_abs_diff(a: &Tensor, b: &Tensor) -> f32 {
    (a - b)
        .unwrap()
        .abs()
        .unwrap()
        .flatten_all()
        .unwrap()
        .max(0)
        .unwrap()
        .to_scalar()
        .unwrap()
}
