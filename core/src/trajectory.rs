//! Ego-frame future trajectories of fixed length.
//!
//! Convention (nuScenes / UniAD planning): metres in the ego frame at time zero, +x to the
//! right, +y forward, origin = the ego now. The origin is *not* a waypoint: waypoint `i` is
//! the position `(i + 1) * STEP_SECONDS` into the future.

use crate::geom::Vec2;

/// Default number of future waypoints (3 s at 0.5 s, as in nuScenes planning benchmarks).
pub const HORIZON: usize = 6;
/// Time between consecutive waypoints, seconds.
pub const STEP_SECONDS: f32 = 0.5;
/// Largest accepted coordinate magnitude, metres. Bounding input keeps every later integer
/// conversion (grid cells, token bins) in range, so no arithmetic can overflow.
pub const MAX_COORDINATE_M: f32 = 10_000.0;
/// Displacements shorter than this carry no heading: the path keeps its previous heading.
pub const MIN_HEADING_STEP_M: f32 = 0.01;
/// Tightest turning radius a footprint can follow, metres: a car's heading turns by at most
/// the distance travelled over this radius. The generator's ego (wheelbase 2.9 m, wheel
/// angle up to 0.6 rad, `host/src/sim/ego.rs`) turns on 2.9 / tan(0.6) = 4.24 m; 4 m keeps
/// a margin. Without the bound a waypoint that drifts 10 cm sideways while stopped (token
/// quantization) would swing the footprint round by 90 degrees.
pub const MIN_TURN_RADIUS_M: f32 = 4.0;

/// Which coordinate of a waypoint an error refers to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Axis {
    /// Lateral (+x right).
    X,
    /// Longitudinal (+y forward).
    Y,
}

/// Why a list of points is not a valid trajectory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum TrajectoryError {
    /// The number of waypoints differs from the horizon.
    WrongLength {
        /// Waypoints the horizon needs.
        expected: usize,
        /// Waypoints given.
        found: usize,
    },
    /// A coordinate is NaN or infinite.
    NonFinite {
        /// Waypoint index.
        index: usize,
        /// Offending coordinate.
        axis: Axis,
    },
    /// A coordinate exceeds [`MAX_COORDINATE_M`] in magnitude.
    OutOfRange {
        /// Waypoint index.
        index: usize,
        /// Offending coordinate.
        axis: Axis,
    },
}

impl core::error::Error for TrajectoryError {}

impl core::fmt::Display for TrajectoryError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            TrajectoryError::WrongLength { expected, found } => {
                write!(f, "expected {expected} waypoints, found {found}")
            }
            TrajectoryError::NonFinite { index, axis } => {
                write!(f, "waypoint {index}: {axis:?} is not a finite number")
            }
            TrajectoryError::OutOfRange { index, axis } => write!(
                f,
                "waypoint {index}: {axis:?} exceeds {MAX_COORDINATE_M} m in magnitude"
            ),
        }
    }
}

/// Checks that a coordinate is finite and within [`MAX_COORDINATE_M`].
pub(crate) fn check_coordinate(v: f32, index: usize, axis: Axis) -> Result<(), TrajectoryError> {
    if !v.is_finite() {
        Err(TrajectoryError::NonFinite { index, axis })
    } else if v.abs() > MAX_COORDINATE_M {
        Err(TrajectoryError::OutOfRange { index, axis })
    } else {
        Ok(())
    }
}

/// Checks a point with [`check_coordinate`].
pub(crate) fn check_point(p: Vec2, index: usize) -> Result<(), TrajectoryError> {
    check_coordinate(p.x, index, Axis::X)?;
    check_coordinate(p.y, index, Axis::Y)
}

/// `N` future waypoints in the ego frame, every coordinate finite and bounded.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Trajectory<const N: usize = HORIZON> {
    points: [Vec2; N],
}

impl<const N: usize> Trajectory<N> {
    /// Validates `points` (finite, within [`MAX_COORDINATE_M`]).
    pub fn new(points: [Vec2; N]) -> Result<Self, TrajectoryError> {
        const { assert!(N >= 2, "a trajectory needs at least two waypoints") };
        for (i, p) in points.iter().enumerate() {
            check_point(*p, i)?;
        }
        Ok(Trajectory { points })
    }

    /// Wraps points that the caller has proven valid (e.g. bin centres of validated ranges).
    pub(crate) fn from_valid_points(points: [Vec2; N]) -> Self {
        debug_assert!(points
            .iter()
            .enumerate()
            .all(|(i, p)| check_point(*p, i).is_ok()));
        Trajectory { points }
    }

    /// Builds a trajectory from `[x, y]` pairs; the slice length must equal `N`.
    pub fn from_xy(xy: &[[f32; 2]]) -> Result<Self, TrajectoryError> {
        if xy.len() != N {
            return Err(TrajectoryError::WrongLength {
                expected: N,
                found: xy.len(),
            });
        }
        let mut points = [Vec2::ZERO; N];
        for (dst, src) in points.iter_mut().zip(xy) {
            *dst = Vec2::from(*src);
        }
        Self::new(points)
    }

    /// The waypoints, nearest first.
    pub fn points(&self) -> &[Vec2; N] {
        &self.points
    }

    /// The last waypoint (the end of the horizon).
    pub fn last(&self) -> Vec2 {
        self.points.last().copied().unwrap_or(Vec2::ZERO)
    }

    /// Mean of the `N - 1` differences between consecutive waypoints (the origin is not a
    /// waypoint), in metres per step. Summed in `f64` in order, then divided, as
    /// `numpy.diff(...).mean(axis=0)` does on the same numbers, so that bins agree with the
    /// Python reference even next to a threshold.
    pub fn mean_step(&self) -> (f64, f64) {
        let mut sx = 0.0f64;
        let mut sy = 0.0f64;
        for w in self.points.windows(2) {
            if let [a, b] = w {
                sx += f64::from(b.x) - f64::from(a.x);
                sy += f64::from(b.y) - f64::from(a.y);
            }
        }
        let n = (N - 1) as f64;
        (sx / n, sy / n)
    }

    /// Unit heading of the path at every waypoint.
    ///
    /// The tangent is the central difference of the neighbouring points (the origin stands
    /// before the first waypoint, the last one uses the backward difference), turned from
    /// the previous waypoint's heading (straight ahead at the origin) by at most what a car
    /// can turn over the distance between the two waypoints ([`MIN_TURN_RADIUS_M`]). Where
    /// the path barely moves (a stop) the heading is kept, so a stationary ego still has a
    /// well-defined footprint.
    pub fn headings(&self) -> [Vec2; N] {
        let mut out = [Vec2::FORWARD; N];
        let mut previous = Vec2::FORWARD;
        let mut last = Vec2::ZERO;
        for i in 0..N {
            let here = self.points.get(i).copied().unwrap_or(last);
            let before = if i == 0 { Vec2::ZERO } else { last };
            let after = self.points.get(i + 1).copied().unwrap_or(here);
            let heading = match (after - before).normalized(MIN_HEADING_STEP_M) {
                Some(tangent) => turn_towards(
                    previous,
                    tangent,
                    (here - last).length() / MIN_TURN_RADIUS_M,
                ),
                None => previous,
            };
            if let Some(slot) = out.get_mut(i) {
                *slot = heading;
            }
            previous = heading;
            last = here;
        }
        out
    }
}

/// `from` turned towards `to` (both unit vectors) by at most `max_turn` radians.
fn turn_towards(from: Vec2, to: Vec2, max_turn: f32) -> Vec2 {
    let angle = libm::atan2f(from.cross(to), from.dot(to));
    if angle.abs() <= max_turn {
        return to;
    }
    let a = if angle > 0.0 { max_turn } else { -max_turn };
    let (s, c) = (libm::sinf(a), libm::cosf(a));
    Vec2::new(from.x * c - from.y * s, from.x * s + from.y * c)
}

#[cfg(feature = "serde")]
mod serde_impl {
    //! A trajectory (de)serialises as a sequence of `N` `[x, y]` pairs; deserialisation
    //! validates length and values so that no invalid trajectory can enter through a file or
    //! the device link.

    use super::{Trajectory, Vec2};
    use core::fmt;
    use core::marker::PhantomData;
    use serde::de::{Error, SeqAccess, Visitor};
    use serde::ser::SerializeTuple;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    impl<const N: usize> Serialize for Trajectory<N> {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            let mut t = s.serialize_tuple(N)?;
            for p in self.points() {
                t.serialize_element(p)?;
            }
            t.end()
        }
    }

    struct TrajectoryVisitor<const N: usize>(PhantomData<[Vec2; N]>);

    impl<'de, const N: usize> Visitor<'de> for TrajectoryVisitor<N> {
        type Value = Trajectory<N>;

        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "a list of {N} [x, y] waypoints")
        }

        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
            let mut points = [Vec2::ZERO; N];
            for (i, slot) in points.iter_mut().enumerate() {
                *slot = seq
                    .next_element()?
                    .ok_or_else(|| A::Error::invalid_length(i, &self))?;
            }
            if seq.next_element::<Vec2>()?.is_some() {
                return Err(A::Error::invalid_length(N + 1, &self));
            }
            Trajectory::new(points).map_err(A::Error::custom)
        }
    }

    impl<'de, const N: usize> Deserialize<'de> for Trajectory<N> {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            d.deserialize_tuple(N, TrajectoryVisitor::<N>(PhantomData))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn straight(step: f32) -> Trajectory {
        let mut pts = [Vec2::ZERO; HORIZON];
        for (i, p) in pts.iter_mut().enumerate() {
            *p = Vec2::new(0.0, step * (i as f32 + 1.0));
        }
        Trajectory::new(pts).unwrap()
    }

    #[test]
    fn rejects_bad_points() {
        let mut pts = [Vec2::ZERO; HORIZON];
        pts[3].y = f32::NAN;
        assert_eq!(
            Trajectory::new(pts),
            Err(TrajectoryError::NonFinite {
                index: 3,
                axis: Axis::Y
            })
        );
        pts[3].y = 0.0;
        pts[1].x = -1.0e5;
        assert_eq!(
            Trajectory::new(pts),
            Err(TrajectoryError::OutOfRange {
                index: 1,
                axis: Axis::X
            })
        );
        assert_eq!(
            Trajectory::<HORIZON>::from_xy(&[[0.0, 1.0]; 5]),
            Err(TrajectoryError::WrongLength {
                expected: 6,
                found: 5
            })
        );
    }

    #[test]
    fn mean_step_excludes_origin() {
        // Waypoint 0 is 2 m ahead; the origin is not part of the mean.
        let t = Trajectory::<HORIZON>::from_xy(&[
            [0.0, 2.0],
            [0.0, 3.0],
            [0.0, 4.0],
            [0.0, 5.0],
            [0.0, 6.0],
            [1.0, 7.0],
        ])
        .unwrap();
        assert_eq!(t.mean_step(), (0.2, 1.0));
    }

    #[test]
    fn headings_follow_path_and_hold_when_stopped() {
        let h = straight(1.0).headings();
        assert!(h.iter().all(|v| *v == Vec2::FORWARD));
        let stopped = Trajectory::<HORIZON>::new([Vec2::ZERO; HORIZON]).unwrap();
        assert!(stopped.headings().iter().all(|v| *v == Vec2::FORWARD));
        // A quarter circle to the right (radius 10 m), then a stop.
        let right = Trajectory::<HORIZON>::from_xy(&[
            [1.9, 6.2],
            [5.0, 8.7],
            [10.0, 10.0],
            [13.0, 10.0],
            [13.0, 10.0],
            [13.0, 10.0],
        ])
        .unwrap();
        let h = right.headings();
        assert!(h[0].x > 0.2 && h[0].y > 0.8, "{:?}", h[0]);
        assert!(h[3].x > 0.99, "{:?}", h[3]);
        assert_eq!(h[5], h[4], "stationary tail keeps the last heading");
    }

    #[test]
    fn headings_turn_no_faster_than_a_car() {
        // Stopped, with the tokenizer's 0.1 m of lateral noise: the footprint stays forward.
        let jitter = Trajectory::<HORIZON>::from_xy(&[[-0.1, 0.0]; HORIZON]).unwrap();
        for h in jitter.headings() {
            assert!(h.y > 0.99, "{h:?}");
        }
        // A sideways step of 1 m turns the heading by at most 1 / MIN_TURN_RADIUS_M.
        let side = Trajectory::<HORIZON>::from_xy(&[[1.0, 0.0]; HORIZON]).unwrap();
        let h = side.headings()[0];
        let turned = libm::atan2f(h.x, h.y);
        assert!((turned - 1.0 / MIN_TURN_RADIUS_M).abs() < 1e-5, "{turned}");
    }

    #[cfg(feature = "serde")]
    #[test]
    fn serde_validates() {
        let t = straight(2.0);
        let s = serde_json::to_string(&t).unwrap();
        assert_eq!(
            s,
            "[[0.0,2.0],[0.0,4.0],[0.0,6.0],[0.0,8.0],[0.0,10.0],[0.0,12.0]]"
        );
        assert_eq!(serde_json::from_str::<Trajectory>(&s).unwrap(), t);
        assert!(serde_json::from_str::<Trajectory>("[[0,1],[0,2]]").is_err());
        assert!(
            serde_json::from_str::<Trajectory>("[[0,1],[0,2],[0,3],[0,4],[0,5],[0,6],[0,7]]")
                .is_err()
        );
        assert!(
            serde_json::from_str::<Trajectory>("[[0,1],[0,2],[0,3],[0,4],[0,5],[0,1e9]]").is_err()
        );
    }
}
