//! Plane geometry in the ego frame.
//!
//! Every operation here is a plain IEEE-754 `f32` operation (no fused multiply-add, no
//! platform math library), which is what makes results bit-identical on x86-64 (SSE) and on
//! a Cortex-M4F/M7 FPU. `sqrt` comes from `libm`, which is correctly rounded everywhere.

use core::ops::{Add, Mul, Neg, Sub};

/// A point or vector in the ego frame: metres, +x to the right, +y forward (nuScenes / UniAD).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(from = "[f32; 2]", into = "[f32; 2]")
)]
pub struct Vec2 {
    /// Lateral coordinate, metres, positive to the right.
    pub x: f32,
    /// Longitudinal coordinate, metres, positive forward.
    pub y: f32,
}

impl Vec2 {
    /// The origin (the ego vehicle now).
    pub const ZERO: Vec2 = Vec2 { x: 0.0, y: 0.0 };
    /// Unit vector pointing forward: the ego heading at time zero.
    pub const FORWARD: Vec2 = Vec2 { x: 0.0, y: 1.0 };

    /// A vector from its coordinates.
    pub const fn new(x: f32, y: f32) -> Self {
        Vec2 { x, y }
    }

    /// Dot product.
    pub fn dot(self, other: Vec2) -> f32 {
        self.x * other.x + self.y * other.y
    }

    /// Z component of the 3-D cross product (positive when `other` is counter-clockwise).
    pub fn cross(self, other: Vec2) -> f32 {
        self.x * other.y - self.y * other.x
    }

    /// Squared Euclidean length.
    pub fn length_squared(self) -> f32 {
        self.dot(self)
    }

    /// Euclidean length.
    pub fn length(self) -> f32 {
        libm::sqrtf(self.length_squared())
    }

    /// The vector rotated by +90 degrees (counter-clockwise).
    pub fn perp(self) -> Vec2 {
        Vec2::new(-self.y, self.x)
    }

    /// Both coordinates are finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }

    /// The unit vector along `self`, or `None` when it is shorter than `min_length`
    /// (a direction from a near-zero displacement is noise, not a heading).
    pub fn normalized(self, min_length: f32) -> Option<Vec2> {
        let len = self.length();
        if len.is_finite() && len >= min_length && len > 0.0 {
            Some(Vec2::new(self.x / len, self.y / len))
        } else {
            None
        }
    }

    /// Euclidean distance, computed in `f64` from the `f32` coordinates: the precision a
    /// metric needs, and still exact IEEE arithmetic on a soft-float `f64` target.
    pub fn distance_f64(self, other: Vec2) -> f64 {
        let dx = f64::from(self.x) - f64::from(other.x);
        let dy = f64::from(self.y) - f64::from(other.y);
        libm::sqrt(dx * dx + dy * dy)
    }
}

impl Add for Vec2 {
    type Output = Vec2;
    fn add(self, rhs: Vec2) -> Vec2 {
        Vec2::new(self.x + rhs.x, self.y + rhs.y)
    }
}

impl Sub for Vec2 {
    type Output = Vec2;
    fn sub(self, rhs: Vec2) -> Vec2 {
        Vec2::new(self.x - rhs.x, self.y - rhs.y)
    }
}

impl Mul<f32> for Vec2 {
    type Output = Vec2;
    fn mul(self, rhs: f32) -> Vec2 {
        Vec2::new(self.x * rhs, self.y * rhs)
    }
}

impl Neg for Vec2 {
    type Output = Vec2;
    fn neg(self) -> Vec2 {
        Vec2::new(-self.x, -self.y)
    }
}

impl From<[f32; 2]> for Vec2 {
    fn from(v: [f32; 2]) -> Self {
        Vec2::new(v[0], v[1])
    }
}

impl From<Vec2> for [f32; 2] {
    fn from(v: Vec2) -> Self {
        [v.x, v.y]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn perp_is_counter_clockwise() {
        assert_eq!(Vec2::FORWARD.perp(), Vec2::new(-1.0, 0.0));
        assert!(Vec2::new(1.0, 0.0).cross(Vec2::FORWARD) > 0.0);
    }

    #[test]
    fn normalized_rejects_short_vectors() {
        assert_eq!(
            Vec2::new(3.0, 4.0).normalized(0.1),
            Some(Vec2::new(0.6, 0.8))
        );
        assert_eq!(Vec2::new(1e-4, 0.0).normalized(1e-3), None);
        assert_eq!(Vec2::ZERO.normalized(0.0), None);
    }

    #[test]
    fn distance_is_euclidean() {
        assert_eq!(Vec2::new(0.0, 0.0).distance_f64(Vec2::new(3.0, 4.0)), 5.0);
    }
}
