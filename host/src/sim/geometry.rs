//! World-frame plane geometry of the simulator: metres, +x east, +y north, yaw in radians
//! counter-clockwise from +x. The simulator computes in `f64`; results cross into the
//! `f32` ego frame of the core only when a key frame is exported.

use std::ops::{Add, Mul, Neg, Sub};

/// A point or vector in the world frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct P2 {
    /// East, metres.
    pub x: f64,
    /// North, metres.
    pub y: f64,
}

impl P2 {
    /// A point from its coordinates.
    pub const fn new(x: f64, y: f64) -> Self {
        P2 { x, y }
    }
    /// The unit vector at angle `yaw`.
    pub fn from_angle(yaw: f64) -> Self {
        P2::new(yaw.cos(), yaw.sin())
    }
    /// Dot product.
    pub fn dot(self, o: P2) -> f64 {
        self.x * o.x + self.y * o.y
    }
    /// Z of the cross product (positive when `o` is counter-clockwise of `self`).
    pub fn cross(self, o: P2) -> f64 {
        self.x * o.y - self.y * o.x
    }
    /// Length.
    pub fn norm(self) -> f64 {
        self.dot(self).sqrt()
    }
    /// Distance to `o`.
    pub fn dist(self, o: P2) -> f64 {
        (self - o).norm()
    }
    /// Rotated +90 degrees (to the left of a heading).
    pub fn left(self) -> P2 {
        P2::new(-self.y, self.x)
    }
    /// Angle of the vector.
    pub fn angle(self) -> f64 {
        self.y.atan2(self.x)
    }
    /// Unit vector (or +x for a zero vector).
    pub fn unit(self) -> P2 {
        let n = self.norm();
        if n > 1e-12 {
            self * (1.0 / n)
        } else {
            P2::new(1.0, 0.0)
        }
    }
    /// Linear interpolation towards `o`.
    pub fn lerp(self, o: P2, t: f64) -> P2 {
        self + (o - self) * t
    }
}

impl Add for P2 {
    type Output = P2;
    fn add(self, o: P2) -> P2 {
        P2::new(self.x + o.x, self.y + o.y)
    }
}
impl Sub for P2 {
    type Output = P2;
    fn sub(self, o: P2) -> P2 {
        P2::new(self.x - o.x, self.y - o.y)
    }
}
impl Mul<f64> for P2 {
    type Output = P2;
    fn mul(self, k: f64) -> P2 {
        P2::new(self.x * k, self.y * k)
    }
}
impl Neg for P2 {
    type Output = P2;
    fn neg(self) -> P2 {
        P2::new(-self.x, -self.y)
    }
}

/// Wraps an angle into (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let mut a = a % std::f64::consts::TAU;
    if a <= -std::f64::consts::PI {
        a += std::f64::consts::TAU;
    } else if a > std::f64::consts::PI {
        a -= std::f64::consts::TAU;
    }
    a
}

/// A position with a heading.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    /// Position.
    pub pos: P2,
    /// Heading, radians counter-clockwise from +x.
    pub yaw: f64,
}

impl Pose {
    /// Unit heading vector.
    pub fn dir(&self) -> P2 {
        P2::from_angle(self.yaw)
    }
}

/// A rectangle in the world frame (centre, heading, full length and width).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldBox {
    /// Centre.
    pub center: P2,
    /// Heading of the length axis, radians.
    pub yaw: f64,
    /// Length, metres.
    pub length: f64,
    /// Width, metres.
    pub width: f64,
}

impl WorldBox {
    /// Corners counter-clockwise from the rear right.
    pub fn corners(&self) -> [P2; 4] {
        let f = P2::from_angle(self.yaw) * (0.5 * self.length);
        let l = P2::from_angle(self.yaw).left() * (0.5 * self.width);
        [
            self.center - f - l,
            self.center + f - l,
            self.center + f + l,
            self.center - f + l,
        ]
    }

    /// The box as the core's oriented box, in a frame whose origin is `origin` (world
    /// coordinates, no rotation): the core checks boxes in `f32`, so coordinates are taken
    /// relative to a nearby origin to keep full precision.
    pub fn to_core(&self, origin: P2) -> Option<drivelm_core::collision::OrientedBox> {
        let c = self.center - origin;
        drivelm_core::collision::OrientedBox::new(
            drivelm_core::Vec2::new(c.x as f32, c.y as f32),
            drivelm_core::Vec2::new(self.yaw.cos() as f32, self.yaw.sin() as f32),
            self.length as f32,
            self.width as f32,
        )
        .ok()
    }
}

/// The ego frame of a pose: metres, +x to the right, +y forward, origin at the pose; yaw
/// radians counter-clockwise from +x (so pi/2 faces forward), as the core and nuScenes use.
#[derive(Clone, Copy, Debug)]
pub struct EgoFrame {
    origin: P2,
    fwd: P2,
    yaw: f64,
}

impl EgoFrame {
    /// The frame of `pose`.
    pub fn new(pose: Pose) -> Self {
        EgoFrame {
            origin: pose.pos,
            fwd: pose.dir(),
            yaw: pose.yaw,
        }
    }
    /// A world point in the ego frame, `[x right, y forward]`.
    pub fn point(&self, p: P2) -> [f64; 2] {
        let d = p - self.origin;
        let right = P2::new(self.fwd.y, -self.fwd.x);
        [d.dot(right), d.dot(self.fwd)]
    }
    /// A world vector (e.g. a velocity) in the ego frame.
    pub fn vector(&self, v: P2) -> [f64; 2] {
        let right = P2::new(self.fwd.y, -self.fwd.x);
        [v.dot(right), v.dot(self.fwd)]
    }
    /// A world yaw in the ego frame (pi/2 = the ego's heading).
    pub fn yaw(&self, world_yaw: f64) -> f64 {
        wrap_angle(world_yaw - self.yaw + std::f64::consts::FRAC_PI_2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ego_frame_axes() {
        let f = EgoFrame::new(Pose {
            pos: P2::new(10.0, 5.0),
            yaw: std::f64::consts::FRAC_PI_2,
        });
        // Facing north: a point to the east is to the right, one to the north is ahead.
        let r = f.point(P2::new(12.0, 5.0));
        assert!((r[0] - 2.0).abs() < 1e-12 && r[1].abs() < 1e-12);
        let a = f.point(P2::new(10.0, 8.0));
        assert!(a[0].abs() < 1e-12 && (a[1] - 3.0).abs() < 1e-12);
        assert!((f.yaw(std::f64::consts::FRAC_PI_2) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!(f.yaw(0.0).abs() < 1e-12, "east faces +x (right)");
    }

    #[test]
    fn wraps() {
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-9);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-12);
    }
}
