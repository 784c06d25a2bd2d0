//! IEEE binary16 conversions (round to nearest even), through the `half` crate: the same
//! rounding ggml's `GGML_FP32_TO_FP16` and candle use.

/// f32 to the bits of the nearest f16.
pub fn f32_to_f16_bits(v: f32) -> u16 {
    half::f16::from_f32(v).to_bits()
}

/// The f32 value of f16 bits (exact).
pub fn f16_bits_to_f32(bits: u16) -> f32 {
    half::f16::from_bits(bits).to_f32()
}
