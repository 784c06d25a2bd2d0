//! Collision checks: oriented boxes with a separating-axis test along the planned path, and
//! the UniAD planning-metric grid variant for comparable numbers.

mod check;
mod footprint;
mod obb;
pub mod uniad;

pub use check::{
    check_boxes, check_collisions, first_collision, AgentForecast, Collision, CollisionReport,
};
pub use footprint::EgoFootprint;
pub use obb::{BoxError, OrientedBox, MAX_BOX_SIDE_M};
