//! IEEE binary16 conversions (round to nearest even), through the `half` crate: the same
//! rounding ggml's `GGML_FP32_TO_FP16` and candle use. The one place scales and F16 tensors
//! are encoded and decoded (the x86 F16C path is checked against it).

/// f32 to the bits of the nearest f16.
pub fn f32_to_f16_bits(v: f32) -> u16 {
    half::f16::from_f32(v).to_bits()
}

/// The f32 value of f16 bits (exact).
pub fn f16_bits_to_f32(bits: u16) -> f32 {
    half::f16::from_bits(bits).to_f32()
}

/// f32 to the nearest f16, as stored: little-endian bytes.
pub fn encode(v: f32) -> [u8; 2] {
    f32_to_f16_bits(v).to_le_bytes()
}

/// The f32 value of a stored (little-endian) f16 (exact).
pub fn decode(bytes: [u8; 2]) -> f32 {
    f16_bits_to_f32(u16::from_le_bytes(bytes))
}
