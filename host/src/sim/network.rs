//! The road network of a town, generated from a seed: a grid of 4-way junctions joined by
//! straight or curved roads with 1-3 lanes per direction, speed limits, traffic lights or
//! all-way stop signs, crosswalks, parking strips with parked cars and closed lane stretches
//! marked by cones. Boundary junctions get stub roads to the map edge, where traffic enters
//! and leaves. The generator runs in phases (`generate`) on the numbers of [`rules`].

mod generate;
pub mod rules;

use super::geometry::{WorldBox, P2};
use super::polyline::Polyline;

/// Lane width, metres.
pub const LANE_WIDTH: f64 = 3.5;
/// Width of the crosswalk band in front of each junction arm, metres.
pub const CROSSWALK_WIDTH: f64 = 3.0;
/// Gap between the crosswalk and the stop line, metres.
pub const STOP_LINE_GAP: f64 = 0.5;
/// Width of a parking strip, metres.
pub const PARKING_WIDTH: f64 = 2.5;
/// Width of a sidewalk, metres.
pub const SIDEWALK_WIDTH: f64 = 2.5;
/// Path sampling step, metres.
pub const PATH_STEP: f64 = 0.5;
/// Length of the stub roads from boundary junctions to the map edge, metres.
pub const STUB_LENGTH: f64 = 90.0;

/// Index of a lane (road lane or junction connector) in [`Network::lanes`].
pub type LaneId = usize;

/// A manoeuvre through a junction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Turn {
    /// Turning left.
    Left,
    /// Going straight across.
    Straight,
    /// Turning right.
    Right,
}

impl Turn {
    /// The turn taken from arm `from` to arm `to` (arms counter-clockwise E, N, W, S).
    pub fn between(from: usize, to: usize) -> Option<Turn> {
        match (to + 4 - from) % 4 {
            1 => Some(Turn::Right),
            2 => Some(Turn::Straight),
            3 => Some(Turn::Left),
            _ => None,
        }
    }
}

/// What a lane belongs to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LaneKind {
    /// A lane of a road; `index` 0 is the leftmost lane of its direction.
    Road {
        /// The road.
        road: usize,
        /// Direction from the road's end `a` to its end `b`.
        forward: bool,
        /// Position counted from the centre line (0 = leftmost).
        index: usize,
    },
    /// A path through a junction from an incoming to an outgoing road lane.
    Connector {
        /// The junction.
        junction: usize,
        /// Arm the path enters from.
        from_arm: usize,
        /// Arm the path leaves by.
        to_arm: usize,
        /// The manoeuvre.
        turn: Turn,
    },
}

/// A drivable lane: a centre line with a width, a speed limit and its successors.
#[derive(Clone, Debug)]
pub struct Lane {
    /// Its index.
    pub id: LaneId,
    /// Road lane or connector.
    pub kind: LaneKind,
    /// Centre line in driving direction.
    pub path: Polyline,
    /// Speed limit, m/s.
    pub speed_limit: f64,
    /// Lanes that continue this one (connectors at the end junction, or the outgoing lane
    /// of a connector); empty at the map edge.
    pub successors: Vec<LaneId>,
    /// The lane this connector starts from (connectors only).
    pub predecessor: Option<LaneId>,
    /// Junction at the end of a road lane.
    pub end_junction: Option<usize>,
    /// The first metres of the lane are closed by cones (nobody may drive there).
    pub closed_until: f64,
}

impl Lane {
    /// Whether this is a junction connector.
    pub fn is_connector(&self) -> bool {
        matches!(self.kind, LaneKind::Connector { .. })
    }
}

/// One end of a road.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RoadEnd {
    /// Arm `arm` of junction `junction`.
    Junction {
        /// The junction.
        junction: usize,
        /// Its arm (0 E, 1 N, 2 W, 3 S).
        arm: usize,
    },
    /// The map edge (traffic enters and leaves here).
    Edge,
}

/// A road between two junctions (or a junction and the map edge).
#[derive(Clone, Debug)]
pub struct Road {
    /// Its index.
    pub id: usize,
    /// Start.
    pub a: RoadEnd,
    /// End.
    pub b: RoadEnd,
    /// Centre line from `a` to `b` (between the two stop lines).
    pub center: Polyline,
    /// Lanes per direction.
    pub lanes_per_dir: usize,
    /// Lanes from `a` to `b`, leftmost first.
    pub forward: Vec<LaneId>,
    /// Lanes from `b` to `a`, leftmost first.
    pub backward: Vec<LaneId>,
    /// Speed limit, m/s.
    pub speed_limit: f64,
    /// Parking strip on the right of the forward / backward direction.
    pub parking: [bool; 2],
    /// A stub road to the map edge.
    pub stub: bool,
}

impl Road {
    /// Lanes of one direction.
    pub fn lanes(&self, forward: bool) -> &[LaneId] {
        if forward {
            &self.forward
        } else {
            &self.backward
        }
    }
    /// Distance from the centre line to the outer edge of the carriageway (lanes plus parking).
    pub fn half_width(&self, forward: bool) -> f64 {
        self.lanes_per_dir as f64 * LANE_WIDTH
            + if self.parking[usize::from(!forward)] {
                PARKING_WIDTH
            } else {
                0.0
            }
    }
}

/// How a junction is controlled.
#[derive(Clone, Debug, PartialEq)]
pub enum Control {
    /// Timed lights, one green phase per arm in turn (no conflicting green movements).
    Lights(LightPlan),
    /// An all-way stop: every arm has a stop sign.
    Stop,
}

/// A traffic-light timing plan.
#[derive(Clone, Debug, PartialEq)]
pub struct LightPlan {
    /// Arms in phase order.
    pub order: Vec<usize>,
    /// Green time per phase, seconds.
    pub green: f64,
    /// Yellow time, seconds.
    pub yellow: f64,
    /// All-red clearance after each yellow, seconds.
    pub all_red: f64,
    /// Time into the cycle at t = 0, seconds.
    pub offset: f64,
}

/// Colour of a traffic light.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LightState {
    /// Go.
    Green,
    /// Prepare to stop.
    Yellow,
    /// Stop.
    Red,
}

impl LightState {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            LightState::Green => "green",
            LightState::Yellow => "yellow",
            LightState::Red => "red",
        }
    }
}

impl LightPlan {
    /// Length of one cycle, seconds.
    pub fn cycle(&self) -> f64 {
        self.order.len() as f64 * (self.green + self.yellow + self.all_red)
    }
    /// The light facing traffic that arrives from `arm`, at time `t`.
    pub fn state(&self, arm: usize, t: f64) -> LightState {
        let phase_len = self.green + self.yellow + self.all_red;
        let c = (t + self.offset).rem_euclid(self.cycle());
        let phase = ((c / phase_len) as usize).min(self.order.len() - 1);
        if self.order[phase] != arm {
            return LightState::Red;
        }
        let in_phase = c - phase as f64 * phase_len;
        if in_phase < self.green {
            LightState::Green
        } else if in_phase < self.green + self.yellow {
            LightState::Yellow
        } else {
            LightState::Red
        }
    }
}

/// An arm of a junction.
#[derive(Clone, Debug)]
pub struct Arm {
    /// The road attached.
    pub road: usize,
    /// Unit vector from the junction centre outwards.
    pub dir: P2,
    /// Road lanes arriving at the junction by this arm, leftmost first.
    pub incoming: Vec<LaneId>,
    /// Road lanes leaving by this arm, leftmost first.
    pub outgoing: Vec<LaneId>,
}

/// A 4-way junction.
#[derive(Clone, Debug)]
pub struct Junction {
    /// Its index.
    pub id: usize,
    /// Centre.
    pub center: P2,
    /// Half the side of the square conflict area, metres.
    pub half: f64,
    /// Distance from the centre to the stop lines, metres.
    pub stop_dist: f64,
    /// Arms E, N, W, S.
    pub arms: [Option<Arm>; 4],
    /// Lights or stop signs.
    pub control: Control,
    /// Connector lanes through the junction.
    pub connectors: Vec<LaneId>,
    /// `conflicts[i][j]`: connectors `i` and `j` (positions in `connectors`) cross or merge.
    pub conflicts: Vec<Vec<bool>>,
}

impl Junction {
    /// Position of a connector in [`Junction::connectors`].
    pub fn connector_index(&self, lane: LaneId) -> Option<usize> {
        self.connectors.iter().position(|c| *c == lane)
    }
    /// Whether two connectors of this junction conflict.
    pub fn conflict(&self, a: LaneId, b: LaneId) -> bool {
        match (self.connector_index(a), self.connector_index(b)) {
            (Some(i), Some(j)) => self.conflicts[i][j],
            _ => false,
        }
    }
}

/// Kind of a static object.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StaticKind {
    /// A traffic cone closing a lane.
    Cone,
    /// The construction warning sign at the start of a closed stretch.
    ConstructionWarning,
}

/// A static object on the road.
#[derive(Clone, Debug)]
pub struct StaticObject {
    /// Id, unique among the world's objects.
    pub id: u32,
    /// What it is.
    pub kind: StaticKind,
    /// Its footprint.
    pub footprint: WorldBox,
    /// The road it stands on.
    pub road: usize,
    /// The lane it closes.
    pub lane: LaneId,
}

/// A parked car slot (the actor is created by the world).
#[derive(Clone, Debug)]
pub struct ParkingSpot {
    /// Where the car stands.
    pub pose: super::geometry::Pose,
    /// The road.
    pub road: usize,
    /// Direction of the parking strip.
    pub forward: bool,
}

/// Parameters of the town generator.
#[derive(Clone, Debug)]
pub struct NetworkParams {
    /// Junction rows.
    pub rows: usize,
    /// Junction columns.
    pub cols: usize,
}

impl Default for NetworkParams {
    fn default() -> Self {
        NetworkParams { rows: 3, cols: 3 }
    }
}

/// A generated town.
#[derive(Clone, Debug)]
pub struct Network {
    /// Every lane and connector.
    pub lanes: Vec<Lane>,
    /// Roads.
    pub roads: Vec<Road>,
    /// Junctions.
    pub junctions: Vec<Junction>,
    /// Cones and warning signs.
    pub statics: Vec<StaticObject>,
    /// Parking places taken by parked cars.
    pub parking: Vec<ParkingSpot>,
    /// Bounding box of the map, `[min, max]`.
    pub bounds: [P2; 2],
}

impl Network {
    /// The road and direction of a road lane.
    pub fn road_of(&self, lane: LaneId) -> Option<(usize, bool, usize)> {
        match self.lanes[lane].kind {
            LaneKind::Road {
                road,
                forward,
                index,
            } => Some((road, forward, index)),
            LaneKind::Connector { .. } => None,
        }
    }

    /// The lane beside `lane` on the same road and direction, `delta` lanes to the right
    /// (negative: to the left).
    pub fn neighbour(&self, lane: LaneId, delta: i64) -> Option<LaneId> {
        let (road, forward, index) = self.road_of(lane)?;
        let k = index as i64 + delta;
        let list = self.roads[road].lanes(forward);
        (k >= 0).then(|| list.get(k as usize).copied()).flatten()
    }

    /// The arm of `junction` through which road lane `lane` arrives.
    pub fn arrival_arm(&self, lane: LaneId) -> Option<(usize, usize)> {
        let j = self.lanes[lane].end_junction?;
        let arm = self.junctions[j]
            .arms
            .iter()
            .position(|a| a.as_ref().is_some_and(|a| a.incoming.contains(&lane)))?;
        Some((j, arm))
    }

    /// The traffic light state for road lane `lane` at time `t` (None: no light).
    pub fn light_for(&self, lane: LaneId, t: f64) -> Option<LightState> {
        let (j, arm) = self.arrival_arm(lane)?;
        match &self.junctions[j].control {
            Control::Lights(plan) => Some(plan.state(arm, t)),
            Control::Stop => None,
        }
    }

    /// Whether road lane `lane` ends at a stop sign.
    pub fn stop_sign_for(&self, lane: LaneId) -> bool {
        self.lanes[lane]
            .end_junction
            .is_some_and(|j| self.junctions[j].control == Control::Stop)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generates_a_connected_grid() {
        let net = Network::generate(7, &NetworkParams::default());
        assert_eq!(net.junctions.len(), 9);
        for j in &net.junctions {
            assert!(j.arms.iter().all(|a| a.is_some()), "4-way junctions");
            assert!(!j.connectors.is_empty());
        }
        for l in &net.lanes {
            if let LaneKind::Road { road, .. } = l.kind {
                if !net.roads[road].stub && l.closed_until == 0.0 {
                    assert!(!l.successors.is_empty(), "lane {} dead-ends", l.id);
                }
            }
        }
        // Determinism.
        let again = Network::generate(7, &NetworkParams::default());
        assert_eq!(again.lanes.len(), net.lanes.len());
        assert_eq!(again.parking.len(), net.parking.len());
    }

    #[test]
    fn light_plan_has_one_green_arm() {
        let plan = LightPlan {
            order: vec![0, 1, 2, 3],
            green: 8.0,
            yellow: 3.0,
            all_red: 2.0,
            offset: 0.0,
        };
        for k in 0..520 {
            let t = k as f64 * 0.1;
            let green = (0..4)
                .filter(|a| plan.state(*a, t) != LightState::Red)
                .count();
            assert!(green <= 1);
        }
        assert_eq!(plan.state(0, 1.0), LightState::Green);
        assert_eq!(plan.state(0, 9.0), LightState::Yellow);
        assert_eq!(plan.state(0, 12.0), LightState::Red);
        assert_eq!(plan.state(1, 14.0), LightState::Green);
    }
}
