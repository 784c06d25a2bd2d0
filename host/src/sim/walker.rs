//! Pedestrians: they wait at the kerb and cross the road along a straight line, mid-block or
//! on a crosswalk, at constant speed, once triggered.

use super::actor::{ActorClass, ActorState, Controls};
use super::geometry::{Pose, P2};

/// Where a pedestrian is in its crossing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WalkerPhase {
    /// Standing at the kerb until the ego's route progress reaches `trigger_s`.
    Waiting {
        /// Route arc length (of the ego's front) that starts the crossing.
        trigger_s: f64,
    },
    /// Walking from `from` to `to`.
    Crossing,
    /// Arrived on the far side; stands still.
    Done,
}

/// A pedestrian.
#[derive(Clone, Debug)]
pub struct Walker {
    /// Shared state (pose = body centre).
    pub state: ActorState,
    /// Start of the crossing.
    pub from: P2,
    /// End of the crossing.
    pub to: P2,
    /// Walking speed, m/s.
    pub walk_speed: f64,
    /// Phase.
    pub phase: WalkerPhase,
    /// Whether the crossing is on a crosswalk (else mid-block).
    pub on_crosswalk: bool,
}

impl Walker {
    /// A pedestrian waiting at `from` to walk to `to`.
    pub fn new(
        id: u32,
        from: P2,
        to: P2,
        walk_speed: f64,
        trigger_s: f64,
        on_crosswalk: bool,
    ) -> Walker {
        let (l, w, _) = ActorClass::Pedestrian.dimensions();
        Walker {
            state: ActorState {
                id,
                class: ActorClass::Pedestrian,
                paint: 0,
                pose: Pose {
                    pos: from,
                    yaw: (to - from).angle(),
                },
                length: l,
                width: w,
                wheelbase: 0.0,
                speed: 0.0,
                controls: Controls::default(),
                parked: false,
            },
            from,
            to,
            walk_speed,
            phase: WalkerPhase::Waiting { trigger_s },
            on_crosswalk,
        }
    }

    /// Advances by `dt` given the ego's route progress.
    pub fn step(&mut self, dt: f64, ego_progress: f64) {
        match self.phase {
            WalkerPhase::Waiting { trigger_s } => {
                if ego_progress >= trigger_s {
                    self.phase = WalkerPhase::Crossing;
                    self.state.speed = self.walk_speed;
                    self.state.pose.yaw = (self.to - self.from).angle();
                }
            }
            WalkerPhase::Crossing => {
                let left = self.to - self.state.pose.pos;
                let step = self.walk_speed * dt;
                if left.norm() <= step {
                    self.state.pose.pos = self.to;
                    self.state.speed = 0.0;
                    self.phase = WalkerPhase::Done;
                } else {
                    self.state.pose.pos = self.state.pose.pos + left.unit() * step;
                }
            }
            WalkerPhase::Done => {}
        }
    }
}
