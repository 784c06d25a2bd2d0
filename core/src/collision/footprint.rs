//! The ego vehicle's footprint, placed along a planned trajectory.

use super::obb::{BoxError, OrientedBox};
use crate::trajectory::Trajectory;

/// Size of the ego box and where it sits relative to a waypoint.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct EgoFootprint {
    /// Length along the heading, metres.
    pub length: f32,
    /// Width, metres.
    pub width: f32,
    /// Distance from the waypoint forward to the box centre, metres. nuScenes waypoints are
    /// LiDAR positions 0.5 m behind the box centre (UniAD's planning metric shifts its ego
    /// box by the same +0.5 m).
    pub center_offset: f32,
}

impl Default for EgoFootprint {
    fn default() -> Self {
        EgoFootprint::NUSCENES
    }
}

impl EgoFootprint {
    /// The nuScenes ego (Renault Zoe) as UniAD's planning metric uses it: 4.084 m x 1.85 m,
    /// centre 0.5 m ahead of the waypoint.
    pub const NUSCENES: EgoFootprint = EgoFootprint {
        length: 4.084,
        width: 1.85,
        center_offset: 0.5,
    };

    /// The ego box at every waypoint, aligned with the path's heading there
    /// ([`Trajectory::headings`]).
    pub fn boxes<const N: usize>(
        &self,
        trajectory: &Trajectory<N>,
    ) -> Result<[OrientedBox; N], BoxError> {
        let headings = trajectory.headings();
        let mut out = [OrientedBox::new(
            crate::geom::Vec2::ZERO,
            crate::geom::Vec2::FORWARD,
            self.length,
            self.width,
        )?; N];
        for ((slot, p), h) in out.iter_mut().zip(trajectory.points()).zip(headings.iter()) {
            *slot = OrientedBox::new(*p + *h * self.center_offset, *h, self.length, self.width)?;
        }
        Ok(out)
    }
}
