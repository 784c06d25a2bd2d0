//! The planned ego footprint against other agents' forecast boxes.

use super::footprint::EgoFootprint;
use super::obb::{BoxError, OrientedBox};
use crate::trajectory::Trajectory;

/// One agent's box at each future step (the same steps as the ego waypoints).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct AgentForecast<const N: usize> {
    /// Box at step `i` (time `(i + 1) x 0.5 s`).
    pub boxes: [OrientedBox; N],
}

impl<const N: usize> AgentForecast<N> {
    /// A forecast from `box_now` moving at a constant velocity `velocity` (metres per
    /// step) with a constant heading: the guard's forecast for agents it knows only by state.
    pub fn constant_velocity(
        box_now: &OrientedBox,
        velocity_per_step: crate::geom::Vec2,
    ) -> Result<Self, BoxError> {
        let mut boxes = [*box_now; N];
        for (i, slot) in boxes.iter_mut().enumerate() {
            let k = (i + 1) as f32;
            *slot = box_now.moved_to(box_now.center() + velocity_per_step * k)?;
        }
        Ok(AgentForecast { boxes })
    }

    /// A forecast from `box_now` moving at speed `speed` (m/s) along the unit direction
    /// `direction` with constant longitudinal acceleration `accel` (m/s^2), heading held;
    /// a braking agent stops and stays (it never reverses). `accel = 0` is
    /// [`AgentForecast::constant_velocity`] with `velocity = speed x direction`.
    pub fn constant_acceleration(
        box_now: &OrientedBox,
        direction: crate::geom::Vec2,
        speed: f32,
        accel: f32,
        step_seconds: f32,
    ) -> Result<Self, BoxError> {
        let mut boxes = [*box_now; N];
        // Time to standstill when braking; never when not.
        let stop = if accel < 0.0 {
            speed / -accel
        } else {
            f32::INFINITY
        };
        for (i, slot) in boxes.iter_mut().enumerate() {
            let t = ((i + 1) as f32 * step_seconds).min(stop);
            let s = speed * t + 0.5 * accel * t * t;
            *slot = box_now.moved_to(box_now.center() + direction * s.max(0.0))?;
        }
        Ok(AgentForecast { boxes })
    }
}

/// The first collision of a plan: the earliest step, and at that step the lowest agent index.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Collision {
    /// Waypoint index (0 = 0.5 s ahead).
    pub step: usize,
    /// Index of the agent in the slice that was checked.
    pub agent: usize,
}

/// Result of checking a plan step by step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct CollisionReport<const N: usize> {
    /// Whether the ego box overlaps any agent's box at each step.
    pub per_step: [bool; N],
    /// The first collision, if any.
    pub first: Option<Collision>,
}

/// Checks the ego footprint along `plan` against every agent's forecast: the ego box at
/// waypoint `i` against each agent's box at step `i`.
pub fn check_collisions<const N: usize>(
    plan: &Trajectory<N>,
    footprint: &EgoFootprint,
    agents: &[AgentForecast<N>],
) -> Result<CollisionReport<N>, BoxError> {
    let ego = footprint.boxes(plan)?;
    Ok(check_boxes(&ego, agents))
}

/// [`check_collisions`] for ego boxes already placed.
pub fn check_boxes<const N: usize>(
    ego: &[OrientedBox; N],
    agents: &[AgentForecast<N>],
) -> CollisionReport<N> {
    let mut per_step = [false; N];
    let mut first = None;
    for (step, (hit, ego_box)) in per_step.iter_mut().zip(ego.iter()).enumerate() {
        let agent = agents
            .iter()
            .position(|a| a.boxes.get(step).is_some_and(|b| ego_box.intersects(b)));
        if let Some(agent) = agent {
            *hit = true;
            first.get_or_insert(Collision { step, agent });
        }
    }
    CollisionReport { per_step, first }
}

/// Only whether and where the plan first collides (stops at the first hit).
pub fn first_collision<const N: usize>(
    plan: &Trajectory<N>,
    footprint: &EgoFootprint,
    agents: &[AgentForecast<N>],
) -> Result<Option<Collision>, BoxError> {
    let ego = footprint.boxes(plan)?;
    for (step, ego_box) in ego.iter().enumerate() {
        let agent = agents
            .iter()
            .position(|a| a.boxes.get(step).is_some_and(|b| ego_box.intersects(b)));
        if let Some(agent) = agent {
            return Ok(Some(Collision { step, agent }));
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Vec2;
    use crate::trajectory::HORIZON;

    fn straight(step: f32) -> Trajectory {
        Trajectory::new(core::array::from_fn(|i| {
            Vec2::new(0.0, step * (i as f32 + 1.0))
        }))
        .unwrap()
    }

    fn parked(x: f32, y: f32) -> AgentForecast<HORIZON> {
        let b = OrientedBox::axis_aligned(Vec2::new(x, y), 4.5, 1.9).unwrap();
        AgentForecast {
            boxes: [b; HORIZON],
        }
    }

    #[test]
    fn reports_first_step_and_agent() {
        let plan = straight(4.0); // 8 m/s, waypoints at 4, 8, ..., 24 m
        let agents = [parked(5.0, 10.0), parked(0.0, 17.0), parked(0.3, 17.5)];
        let r = check_collisions(&plan, &EgoFootprint::NUSCENES, &agents).unwrap();
        // Agent 1 spans y 14.75..19.25. Ego box centres are 0.5 m ahead of the waypoints:
        // at step 2 the ego front is 12.5 + 2.042 = 14.542 m (clear); step 3 overlaps.
        assert_eq!(r.first, Some(Collision { step: 3, agent: 1 }));
        assert_eq!(r.per_step, [false, false, false, true, true, false]);
        assert_eq!(
            first_collision(&plan, &EgoFootprint::NUSCENES, &agents).unwrap(),
            r.first
        );
    }

    #[test]
    fn constant_acceleration_stops_and_never_reverses() {
        let b = OrientedBox::new(Vec2::new(0.0, 10.0), Vec2::FORWARD, 4.0, 2.0).unwrap();
        // 8 m/s braking at 4 m/s^2: stops after 2 s and 8 m.
        let f = AgentForecast::<HORIZON>::constant_acceleration(&b, Vec2::FORWARD, 8.0, -4.0, 0.5)
            .unwrap();
        let ys = f.boxes.map(|b| b.center().y);
        assert_eq!(ys, [13.5, 16.0, 17.5, 18.0, 18.0, 18.0]);
        // Zero acceleration is constant velocity.
        let cv = AgentForecast::<HORIZON>::constant_velocity(&b, Vec2::new(0.0, 4.0)).unwrap();
        let ca = AgentForecast::<HORIZON>::constant_acceleration(&b, Vec2::FORWARD, 8.0, 0.0, 0.5)
            .unwrap();
        assert_eq!(cv, ca);
    }

    #[test]
    fn head_on_constant_velocity() {
        let plan = straight(5.0);
        let start = OrientedBox::new(Vec2::new(0.0, 40.0), -Vec2::FORWARD, 4.5, 1.9).unwrap();
        let oncoming =
            AgentForecast::<HORIZON>::constant_velocity(&start, Vec2::new(0.0, -5.0)).unwrap();
        let r = check_collisions(&plan, &EgoFootprint::NUSCENES, &[oncoming]).unwrap();
        // Gap closes at 10 m per step from 40 m: centres at 5.5 vs 35, 10.5 vs 30, 15.5 vs 25,
        // 20.5 vs 20 -> step 3.
        assert_eq!(r.first, Some(Collision { step: 3, agent: 0 }));
        // The same agent one lane over never touches.
        let beside = OrientedBox::new(Vec2::new(3.5, 40.0), -Vec2::FORWARD, 4.5, 1.9).unwrap();
        let beside =
            AgentForecast::<HORIZON>::constant_velocity(&beside, Vec2::new(0.0, -5.0)).unwrap();
        assert_eq!(
            first_collision(&plan, &EgoFootprint::NUSCENES, &[beside]).unwrap(),
            None
        );
    }

    #[test]
    fn footprint_follows_the_turn() {
        // Turning right: the ego box rotates with the path.
        let plan = Trajectory::<HORIZON>::from_xy(&[
            [0.0, 3.0],
            [1.0, 5.5],
            [3.0, 7.5],
            [5.5, 8.5],
            [8.5, 9.0],
            [11.5, 9.0],
        ])
        .unwrap();
        let boxes = EgoFootprint::NUSCENES.boxes(&plan).unwrap();
        assert!(boxes[0].heading().y > 0.9);
        assert!(boxes[5].heading().x > 0.99);
    }
}
