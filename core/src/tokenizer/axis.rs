//! Uniform bins over one coordinate axis.

use crate::trajectory::MAX_COORDINATE_M;

/// Largest bin count an axis may have (token ids stay small, tables stay in flash).
pub const MAX_BINS: u16 = 4096;

/// Why an axis table was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum AxisError {
    /// The range bounds are NaN, infinite or beyond the trajectory coordinate bound.
    BadRange,
    /// `max` is not above `min`.
    EmptyRange,
    /// Fewer than 2 or more than [`MAX_BINS`] bins.
    BadBinCount,
    /// No finite sample to fit a range to.
    NoSamples,
}

impl core::error::Error for AxisError {}

impl core::fmt::Display for AxisError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            AxisError::BadRange => "axis range must be finite and within the coordinate bound",
            AxisError::EmptyRange => "axis range maximum must exceed its minimum",
            AxisError::BadBinCount => "axis bin count must be between 2 and 4096",
            AxisError::NoSamples => "no finite samples to fit the axis range to",
        })
    }
}

/// `bins` uniform bins over `[min, max]` metres: bin `k` covers
/// `[min + k w, min + (k + 1) w)` with `w = (max - min) / bins`, and decodes to its centre.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(try_from = "AxisBinsRaw"))]
pub struct AxisBins {
    min: f32,
    max: f32,
    bins: u16,
}

/// Unvalidated form used by deserialisation.
#[cfg(feature = "serde")]
#[derive(serde::Deserialize)]
struct AxisBinsRaw {
    min: f32,
    max: f32,
    bins: u16,
}

#[cfg(feature = "serde")]
impl TryFrom<AxisBinsRaw> for AxisBins {
    type Error = AxisError;
    fn try_from(r: AxisBinsRaw) -> Result<Self, AxisError> {
        AxisBins::new(r.min, r.max, r.bins)
    }
}

/// Result of binning one value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Binned {
    /// Bin index in `0..bins`.
    pub bin: u16,
    /// The value lay outside `[min, max]` and was clamped to the nearest end bin.
    pub clamped: bool,
}

impl AxisBins {
    /// A validated axis table.
    pub fn new(min: f32, max: f32, bins: u16) -> Result<Self, AxisError> {
        let in_bound = |v: f32| v.is_finite() && v.abs() <= MAX_COORDINATE_M;
        if !in_bound(min) || !in_bound(max) {
            return Err(AxisError::BadRange);
        }
        if max <= min {
            return Err(AxisError::EmptyRange);
        }
        if !(2..=MAX_BINS).contains(&bins) {
            return Err(AxisError::BadBinCount);
        }
        Ok(AxisBins { min, max, bins })
    }

    /// An axis from parts already known valid (the built-in defaults).
    pub(crate) const fn from_parts_unchecked(min: f32, max: f32, bins: u16) -> Self {
        AxisBins { min, max, bins }
    }

    /// Fits the range to the smallest and largest finite sample, widened on each side by
    /// `margin` times the span (training statistics, as RT-2 and DriveLM-Agent do).
    pub fn fit<I: IntoIterator<Item = f32>>(
        samples: I,
        bins: u16,
        margin: f32,
    ) -> Result<Self, AxisError> {
        let mut lo = f32::INFINITY;
        let mut hi = f32::NEG_INFINITY;
        for v in samples.into_iter().filter(|v| v.is_finite()) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if lo > hi {
            return Err(AxisError::NoSamples);
        }
        let span = (hi - lo).max(1.0e-3);
        let pad = if margin.is_finite() && margin > 0.0 {
            span * margin
        } else {
            0.0
        };
        let max = if hi - lo < 1.0e-3 { lo + span } else { hi };
        Self::new(lo - pad, max + pad, bins)
    }

    /// [`AxisBins::fit`], then shifted (and widened by at most one bin) so that 0 is the
    /// centre of a bin: a trajectory standing still or driving straight then decodes to
    /// exactly 0 on that axis instead of half a bin beside it.
    pub fn fit_zero_centred<I: IntoIterator<Item = f32>>(
        samples: I,
        bins: u16,
        margin: f32,
    ) -> Result<Self, AxisError> {
        let f = Self::fit(samples, bins, margin)?;
        let (lo, hi) = (f64::from(f.min), f64::from(f.max));
        if lo >= 0.0 || hi <= 0.0 {
            // 0 is outside the range: nothing to centre.
            return Ok(f);
        }
        // One bin more of width keeps [lo, hi] covered after the shift.
        let w = (hi - lo) / (f64::from(bins) - 1.0);
        // The bin whose centre is 0: min = -(k + 0.5) w with k = ceil(-lo / w - 0.5).
        let k = libm::ceil(-lo / w - 0.5).clamp(0.0, f64::from(bins) - 1.0);
        let min = -(k + 0.5) * w;
        let max = min + f64::from(bins) * w;
        Self::new(min as f32, max as f32, bins)
    }

    /// Lower end of the range, metres.
    pub fn min(&self) -> f32 {
        self.min
    }

    /// Upper end of the range, metres.
    pub fn max(&self) -> f32 {
        self.max
    }

    /// Number of bins.
    pub fn bins(&self) -> u16 {
        self.bins
    }

    /// Bin width, metres.
    pub fn width(&self) -> f32 {
        (self.max - self.min) / f32::from(self.bins)
    }

    /// Centre of bin `bin` (clamped to the last bin), metres.
    pub fn centre(&self, bin: u16) -> f32 {
        let b = bin.min(self.bins.saturating_sub(1));
        self.min + (f32::from(b) + 0.5) * self.width()
    }

    /// The bin whose centre is nearest to a finite `v`, clamping values outside the range.
    ///
    /// The first guess `floor((v - min) / w)` can land one bin off next to an edge because
    /// of rounding; comparing with the neighbours' decoded centres makes the result the true
    /// nearest centre, so the round trip error never exceeds half a bin (plus the rounding
    /// of the centre itself).
    pub fn encode(&self, v: f32) -> Binned {
        let last = self.bins.saturating_sub(1);
        if v.is_nan() {
            return Binned {
                bin: 0,
                clamped: true,
            };
        }
        if v < self.min {
            return Binned {
                bin: 0,
                clamped: true,
            };
        }
        if v > self.max {
            return Binned {
                bin: last,
                clamped: true,
            };
        }
        let t = (v - self.min) / self.width();
        // `t` is within [0, bins] here, so the saturating cast is exact.
        let guess = (libm::floorf(t) as i32).clamp(0, i32::from(last));
        let mut best = guess;
        let mut best_err = f32::INFINITY;
        for cand in [guess - 1, guess, guess + 1] {
            if cand < 0 || cand > i32::from(last) {
                continue;
            }
            let err = (v - self.centre(cand as u16)).abs();
            if err < best_err {
                best = cand;
                best_err = err;
            }
        }
        Binned {
            bin: best as u16,
            clamped: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validates() {
        assert_eq!(AxisBins::new(0.0, 0.0, 256), Err(AxisError::EmptyRange));
        assert_eq!(
            AxisBins::new(0.0, f32::INFINITY, 256),
            Err(AxisError::BadRange)
        );
        assert_eq!(AxisBins::new(0.0, 1.0, 1), Err(AxisError::BadBinCount));
        assert_eq!(AxisBins::new(0.0, 1.0, 5000), Err(AxisError::BadBinCount));
        assert_eq!(
            AxisBins::fit([f32::NAN], 256, 0.0),
            Err(AxisError::NoSamples)
        );
    }

    #[test]
    fn edges_and_clamping() {
        let a = AxisBins::new(-1.0, 1.0, 4).unwrap();
        assert_eq!(a.width(), 0.5);
        assert_eq!(
            a.encode(-1.0),
            Binned {
                bin: 0,
                clamped: false
            }
        );
        assert_eq!(
            a.encode(1.0),
            Binned {
                bin: 3,
                clamped: false
            }
        );
        assert_eq!(
            a.encode(-2.0),
            Binned {
                bin: 0,
                clamped: true
            }
        );
        assert_eq!(
            a.encode(7.0),
            Binned {
                bin: 3,
                clamped: true
            }
        );
        assert_eq!(a.centre(0), -0.75);
        assert_eq!(a.centre(3), 0.75);
    }

    #[test]
    fn zero_centred_fit_decodes_zero_exactly() {
        for (lo, hi) in [(-33.0f32, 35.0f32), (-1.5, 61.0), (-0.3, 0.4), (2.0, 9.0)] {
            let a = AxisBins::fit_zero_centred([lo, hi], 256, 0.05).unwrap();
            assert!(a.min() <= lo && a.max() >= hi, "covers [{lo}, {hi}]: {a:?}");
            let b = a.encode(0.0);
            if a.min() < 0.0 && a.max() > 0.0 {
                assert!(
                    a.centre(b.bin).abs() < 1e-5,
                    "{a:?}: centre {}",
                    a.centre(b.bin)
                );
            }
        }
    }

    #[test]
    fn fit_covers_samples() {
        let a = AxisBins::fit([1.0, -3.0, 2.0], 256, 0.1).unwrap();
        assert!(a.min() < -3.0 && a.max() > 2.0);
        let flat = AxisBins::fit([2.0, 2.0], 16, 0.0).unwrap();
        assert!(flat.max() > flat.min());
    }
}
