//! Oriented boxes and the separating-axis test.

use crate::geom::Vec2;
use crate::trajectory::{check_point, TrajectoryError};

/// A rectangle in the plane: centre, unit heading (along the length) and half extents.
///
/// Heading is a unit vector rather than an angle: placing a box along a path then needs no
/// trigonometry, which keeps the check exact and identical on every target.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(try_from = "BoxRaw"))]
pub struct OrientedBox {
    center: Vec2,
    heading: Vec2,
    half_length: f32,
    half_width: f32,
}

#[cfg(feature = "serde")]
#[derive(serde::Deserialize)]
struct BoxRaw {
    center: Vec2,
    heading: Vec2,
    half_length: f32,
    half_width: f32,
}

#[cfg(feature = "serde")]
impl TryFrom<BoxRaw> for OrientedBox {
    type Error = BoxError;
    fn try_from(r: BoxRaw) -> Result<Self, BoxError> {
        OrientedBox::new(r.center, r.heading, 2.0 * r.half_length, 2.0 * r.half_width)
    }
}

/// Largest box side accepted, metres (a road train is ~50 m).
pub const MAX_BOX_SIDE_M: f32 = 100.0;

/// Why a box was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum BoxError {
    /// The centre is not a valid ego-frame point.
    Center(TrajectoryError),
    /// The heading is not finite or has (almost) zero length.
    BadHeading,
    /// A side is not finite, not positive, or above [`MAX_BOX_SIDE_M`].
    BadExtent,
}

impl core::error::Error for BoxError {}

impl core::fmt::Display for BoxError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            BoxError::Center(e) => write!(f, "box centre: {e}"),
            BoxError::BadHeading => f.write_str("box heading must be a finite non-zero vector"),
            BoxError::BadExtent => {
                f.write_str("box length and width must be positive and at most 100 m")
            }
        }
    }
}

impl OrientedBox {
    /// A box of `length` along `heading` (normalised here) and `width` across it.
    pub fn new(center: Vec2, heading: Vec2, length: f32, width: f32) -> Result<Self, BoxError> {
        check_point(center, 0).map_err(BoxError::Center)?;
        let heading = if heading.is_finite() {
            heading.normalized(1.0e-6).ok_or(BoxError::BadHeading)?
        } else {
            return Err(BoxError::BadHeading);
        };
        let side_ok = |s: f32| s.is_finite() && s > 0.0 && s <= MAX_BOX_SIDE_M;
        if !side_ok(length) || !side_ok(width) {
            return Err(BoxError::BadExtent);
        }
        Ok(OrientedBox {
            center,
            heading,
            half_length: 0.5 * length,
            half_width: 0.5 * width,
        })
    }

    /// A box whose heading is the angle `yaw` (radians, counter-clockwise from +x, so
    /// `pi / 2` faces forward), as nuScenes boxes store it.
    pub fn from_yaw(center: Vec2, yaw: f32, length: f32, width: f32) -> Result<Self, BoxError> {
        if !yaw.is_finite() {
            return Err(BoxError::BadHeading);
        }
        let (s, c) = libm::sincosf(yaw);
        Self::new(center, Vec2::new(c, s), length, width)
    }

    /// An axis-aligned box (heading forward), for tests and grids.
    pub fn axis_aligned(center: Vec2, length_y: f32, width_x: f32) -> Result<Self, BoxError> {
        Self::new(center, Vec2::FORWARD, length_y, width_x)
    }

    /// Centre.
    pub fn center(&self) -> Vec2 {
        self.center
    }

    /// Unit heading.
    pub fn heading(&self) -> Vec2 {
        self.heading
    }

    /// Half the length (along the heading).
    pub fn half_length(&self) -> f32 {
        self.half_length
    }

    /// Half the width.
    pub fn half_width(&self) -> f32 {
        self.half_width
    }

    /// The same box moved to `center`.
    pub fn moved_to(&self, center: Vec2) -> Result<Self, BoxError> {
        check_point(center, 0).map_err(BoxError::Center)?;
        Ok(OrientedBox { center, ..*self })
    }

    /// Corners in counter-clockwise order, starting at the rear right.
    pub fn corners(&self) -> [Vec2; 4] {
        let f = self.heading * self.half_length;
        let s = self.heading.perp() * self.half_width;
        [
            self.center - f - s,
            self.center + f - s,
            self.center + f + s,
            self.center - f + s,
        ]
    }

    /// Radius of the circle around the centre that contains the box.
    pub fn bounding_radius(&self) -> f32 {
        libm::sqrtf(self.half_length * self.half_length + self.half_width * self.half_width)
    }

    /// Half the box's extent along unit axis `n`.
    fn projected_radius(&self, n: Vec2) -> f32 {
        self.half_length * self.heading.dot(n).abs()
            + self.half_width * self.heading.perp().dot(n).abs()
    }

    /// Whether the boxes share at least one point (touching counts as a collision).
    ///
    /// Separating-axis theorem: two convex polygons are disjoint iff their projections on
    /// one of the edge normals are disjoint; a rectangle has two normals, so four axes.
    /// A bounding-circle test first rejects distant pairs cheaply.
    pub fn intersects(&self, other: &OrientedBox) -> bool {
        let d = other.center - self.center;
        let reach = self.bounding_radius() + other.bounding_radius();
        if d.length_squared() > reach * reach {
            return false;
        }
        let axes = [
            self.heading,
            self.heading.perp(),
            other.heading,
            other.heading.perp(),
        ];
        axes.iter()
            .all(|&n| d.dot(n).abs() <= self.projected_radius(n) + other.projected_radius(n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn aabb(x: f32, y: f32, len: f32, wid: f32) -> OrientedBox {
        OrientedBox::axis_aligned(Vec2::new(x, y), len, wid).unwrap()
    }

    #[test]
    fn separated_touching_overlapping_contained() {
        let a = aabb(0.0, 0.0, 4.0, 2.0);
        assert!(
            !a.intersects(&aabb(0.0, 4.5, 4.0, 2.0)),
            "separated along y"
        );
        assert!(
            !a.intersects(&aabb(2.5, 0.0, 4.0, 2.0)),
            "separated along x"
        );
        assert!(
            a.intersects(&aabb(0.0, 4.0, 4.0, 2.0)),
            "touching edge to edge"
        );
        assert!(
            a.intersects(&aabb(2.0, 4.0, 4.0, 2.0)),
            "touching corner to corner"
        );
        assert!(a.intersects(&aabb(0.5, 1.0, 4.0, 2.0)), "overlapping");
        assert!(a.intersects(&aabb(0.0, 0.0, 1.0, 0.5)), "contained");
        assert!(aabb(0.0, 0.0, 1.0, 0.5).intersects(&a), "containing");
    }

    #[test]
    fn rotated_boxes() {
        // A square rotated 45 degrees whose corner points at an axis-aligned square.
        let diamond = OrientedBox::new(Vec2::new(0.0, 0.0), Vec2::new(1.0, 1.0), 2.0, 2.0).unwrap();
        let half_diag = core::f32::consts::SQRT_2;
        assert!(!diamond.intersects(&aabb(half_diag + 1.0 + 1e-3, 0.0, 2.0, 2.0)));
        assert!(diamond.intersects(&aabb(half_diag + 1.0 - 1e-3, 0.0, 2.0, 2.0)));
        // Bounding boxes overlap but the rotated boxes do not: only SAT separates them.
        let thin = OrientedBox::new(Vec2::new(0.0, 0.0), Vec2::new(1.0, 1.0), 10.0, 0.2).unwrap();
        assert!(!thin.intersects(&aabb(3.0, -3.0, 1.0, 1.0)));
        assert!(thin.intersects(&aabb(3.0, 3.0, 1.0, 1.0)));
    }

    #[test]
    fn head_on_cars() {
        let ego = OrientedBox::new(Vec2::new(0.0, 0.0), Vec2::FORWARD, 4.084, 1.85).unwrap();
        let oncoming = |y| OrientedBox::new(Vec2::new(0.0, y), -Vec2::FORWARD, 4.5, 1.9).unwrap();
        assert!(!ego.intersects(&oncoming(4.3)));
        assert!(ego.intersects(&oncoming(4.2)));
    }

    #[test]
    fn yaw_convention_and_validation() {
        let b = OrientedBox::from_yaw(Vec2::ZERO, core::f32::consts::FRAC_PI_2, 4.0, 2.0).unwrap();
        assert!((b.heading().y - 1.0).abs() < 1e-6 && b.heading().x.abs() < 1e-6);
        assert_eq!(
            OrientedBox::new(Vec2::ZERO, Vec2::ZERO, 1.0, 1.0),
            Err(BoxError::BadHeading)
        );
        assert_eq!(
            OrientedBox::new(Vec2::ZERO, Vec2::FORWARD, 0.0, 1.0),
            Err(BoxError::BadExtent)
        );
        assert!(OrientedBox::new(Vec2::new(f32::NAN, 0.0), Vec2::FORWARD, 1.0, 1.0).is_err());
        let corners = aabb(0.0, 0.0, 4.0, 2.0).corners();
        assert_eq!(corners[0], Vec2::new(1.0, -2.0));
        assert_eq!(corners[2], Vec2::new(-1.0, 2.0));
    }
}
