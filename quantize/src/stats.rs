//! How far quantized values are from the originals.

/// Error of an encoding.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorStats {
    /// Values compared.
    pub count: usize,
    /// Root mean square error.
    pub rmse: f64,
    /// Largest absolute error.
    pub max_abs: f64,
    /// Signal-to-noise ratio, dB (`inf` when exact).
    pub snr_db: f64,
    /// Sum of squared originals (to combine tensors).
    pub signal: f64,
    /// Sum of squared errors (to combine tensors).
    pub noise: f64,
}

impl ErrorStats {
    /// Compares `decoded` with `original` (same length).
    pub fn measure(original: &[f32], decoded: &[f32]) -> Self {
        let mut signal = 0.0f64;
        let mut noise = 0.0f64;
        let mut max_abs = 0.0f64;
        for (a, b) in original.iter().zip(decoded) {
            let (a, b) = (f64::from(*a), f64::from(*b));
            signal += a * a;
            noise += (a - b) * (a - b);
            max_abs = max_abs.max((a - b).abs());
        }
        Self::from_sums(original.len(), signal, noise, max_abs)
    }

    fn from_sums(count: usize, signal: f64, noise: f64, max_abs: f64) -> Self {
        let rmse = if count == 0 {
            0.0
        } else {
            (noise / count as f64).sqrt()
        };
        let snr_db = if noise == 0.0 {
            f64::INFINITY
        } else {
            10.0 * (signal / noise).log10()
        };
        ErrorStats {
            count,
            rmse,
            max_abs,
            snr_db,
            signal,
            noise,
        }
    }

    /// The statistics of several tensors taken together.
    pub fn combine<'a>(all: impl IntoIterator<Item = &'a ErrorStats>) -> Self {
        let (mut count, mut signal, mut noise, mut max_abs) = (0usize, 0.0, 0.0, 0.0f64);
        for s in all {
            count += s.count;
            signal += s.signal;
            noise += s.noise;
            max_abs = max_abs.max(s.max_abs);
        }
        Self::from_sums(count, signal, noise, max_abs)
    }
}
