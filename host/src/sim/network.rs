//! The road network of a town, generated from a seed: a grid of 4-way junctions joined by
//! straight or curved roads with 1-3 lanes per direction, speed limits, traffic lights or
//! all-way stop signs, crosswalks, parking strips with parked cars and closed lane stretches
//! marked by cones. Boundary junctions get stub roads to the map edge, where traffic enters
//! and leaves.

use super::geometry::{WorldBox, P2};
use super::polyline::Polyline;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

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

const ARM_DIRS: [P2; 4] = [
    P2::new(1.0, 0.0),
    P2::new(0.0, 1.0),
    P2::new(-1.0, 0.0),
    P2::new(0.0, -1.0),
];

fn speed_limit_kmh(lanes: usize, rng: &mut Pcg64) -> f64 {
    let choices: &[f64] = match lanes {
        1 => &[30.0, 40.0, 50.0],
        2 => &[40.0, 50.0, 60.0],
        _ => &[50.0, 60.0, 70.0],
    };
    choices[rng.random_range(0..choices.len())]
}

/// A cubic Bézier from `p0` heading `h0` to `p3` heading `h1`, sampled densely.
fn bezier(p0: P2, h0: P2, p3: P2, h1: P2) -> Vec<P2> {
    let chord = p0.dist(p3);
    // For a quarter circle the optimal handle is 0.5523 r; r ~ chord / sqrt(2).
    let d = 0.39 * chord;
    let p1 = p0 + h0 * d;
    let p2 = p3 - h1 * d;
    (0..=64)
        .map(|k| {
            let t = k as f64 / 64.0;
            let u = 1.0 - t;
            p0 * (u * u * u) + p1 * (3.0 * u * u * t) + p2 * (3.0 * u * t * t) + p3 * (t * t * t)
        })
        .collect()
}

impl Network {
    /// Generates a town from `seed`.
    pub fn generate(seed: u64, params: &NetworkParams) -> Network {
        let mut rng = Pcg64::seed_from_u64(seed ^ 0x6e65_7477_6f72_6b21);
        let rows = params.rows.max(2);
        let cols = params.cols.max(2);
        // Grid coordinates with uneven block lengths.
        let mut xs = vec![0.0];
        for _ in 1..cols {
            let last = *xs.last().unwrap_or(&0.0);
            xs.push(last + rng.random_range(120.0..200.0));
        }
        let mut ys = vec![0.0];
        for _ in 1..rows {
            let last = *ys.last().unwrap_or(&0.0);
            ys.push(last + rng.random_range(120.0..200.0));
        }
        let jid = |r: usize, c: usize| r * cols + c;

        // Roads of the grid: lane counts first, since they size the junctions.
        struct Proto {
            a: (usize, usize),
            b: Option<(usize, usize)>,
            lanes: usize,
            bump: f64,
        }
        let mut protos: Vec<Proto> = Vec::new();
        let pick_lanes = |rng: &mut Pcg64| match rng.random_range(0..10) {
            0..=4 => 1,
            5..=7 => 2,
            _ => 3,
        };
        for r in 0..rows {
            for c in 0..cols {
                let j = jid(r, c);
                if c + 1 < cols {
                    let lanes = pick_lanes(&mut rng);
                    let bump = if rng.random_bool(0.55) {
                        rng.random_range(3.0..18.0) * if rng.random_bool(0.5) { 1.0 } else { -1.0 }
                    } else {
                        0.0
                    };
                    protos.push(Proto {
                        a: (j, 0),
                        b: Some((jid(r, c + 1), 2)),
                        lanes,
                        bump,
                    });
                }
                if r + 1 < rows {
                    let lanes = pick_lanes(&mut rng);
                    let bump = if rng.random_bool(0.55) {
                        rng.random_range(3.0..18.0) * if rng.random_bool(0.5) { 1.0 } else { -1.0 }
                    } else {
                        0.0
                    };
                    protos.push(Proto {
                        a: (j, 1),
                        b: Some((jid(r + 1, c), 3)),
                        lanes,
                        bump,
                    });
                }
                // Stubs on the boundary.
                let boundary = [
                    (c + 1 == cols, 0),
                    (r + 1 == rows, 1),
                    (c == 0, 2),
                    (r == 0, 3),
                ];
                for (on_edge, arm) in boundary {
                    if on_edge {
                        let lanes = pick_lanes(&mut rng).min(2);
                        protos.push(Proto {
                            a: (j, arm),
                            b: None,
                            lanes,
                            bump: 0.0,
                        });
                    }
                }
            }
        }
        let n_j = rows * cols;
        let mut max_lanes = vec![1usize; n_j];
        for p in &protos {
            max_lanes[p.a.0] = max_lanes[p.a.0].max(p.lanes);
            if let Some(b) = p.b {
                max_lanes[b.0] = max_lanes[b.0].max(p.lanes);
            }
        }
        let mut junctions: Vec<Junction> = (0..n_j)
            .map(|j| {
                let (r, c) = (j / cols, j % cols);
                let half = max_lanes[j] as f64 * LANE_WIDTH + 3.0;
                let control = if max_lanes[j] <= 2 && rng.random_bool(0.4) {
                    Control::Stop
                } else {
                    let green = rng.random_range(7.0..11.0);
                    let order = vec![0, 1, 2, 3];
                    let cycle = 4.0 * (green + 3.0 + 2.0);
                    Control::Lights(LightPlan {
                        order,
                        green,
                        yellow: 3.0,
                        all_red: 2.0,
                        offset: rng.random_range(0.0..cycle),
                    })
                };
                Junction {
                    id: j,
                    center: P2::new(xs[c], ys[r]),
                    half,
                    stop_dist: half + CROSSWALK_WIDTH + STOP_LINE_GAP,
                    arms: [None, None, None, None],
                    control,
                    connectors: Vec::new(),
                    conflicts: Vec::new(),
                }
            })
            .collect();

        let mut lanes: Vec<Lane> = Vec::new();
        let mut roads: Vec<Road> = Vec::new();
        let mut statics: Vec<StaticObject> = Vec::new();
        let mut parking: Vec<ParkingSpot> = Vec::new();
        let mut next_static_id = 1_000_000u32;
        for p in &protos {
            let ja = &junctions[p.a.0];
            let dir = ARM_DIRS[p.a.1];
            let start = ja.center + dir * ja.stop_dist;
            let end = match p.b {
                Some((jb, _)) => junctions[jb].center - dir * junctions[jb].stop_dist,
                None => ja.center + dir * (ja.stop_dist + STUB_LENGTH),
            };
            let len = start.dist(end);
            let n = (len / 1.0).ceil() as usize;
            let raw: Vec<P2> = (0..=n)
                .map(|k| {
                    let u = k as f64 / n as f64;
                    let off = p.bump * 0.5 * (1.0 - (std::f64::consts::TAU * u).cos());
                    start.lerp(end, u) + dir.left() * off
                })
                .collect();
            let center = Polyline::resampled(&raw, PATH_STEP);
            let road_id = roads.len();
            let stub = p.b.is_none();
            let limit = speed_limit_kmh(p.lanes, &mut rng) / 3.6;
            let parking_sides = if stub {
                [false, false]
            } else {
                [rng.random_bool(0.35), rng.random_bool(0.35)]
            };
            let mut forward = Vec::new();
            let mut backward = Vec::new();
            for k in 0..p.lanes {
                let off = (k as f64 + 0.5) * LANE_WIDTH;
                let id = lanes.len();
                lanes.push(Lane {
                    id,
                    kind: LaneKind::Road {
                        road: road_id,
                        forward: true,
                        index: k,
                    },
                    path: center.offset(-off),
                    speed_limit: limit,
                    successors: Vec::new(),
                    predecessor: None,
                    end_junction: p.b.map(|b| b.0),
                    closed_until: 0.0,
                });
                forward.push(id);
                let id = lanes.len();
                lanes.push(Lane {
                    id,
                    kind: LaneKind::Road {
                        road: road_id,
                        forward: false,
                        index: k,
                    },
                    path: center.offset(off).reversed(),
                    speed_limit: limit,
                    successors: Vec::new(),
                    predecessor: None,
                    end_junction: Some(p.a.0),
                    closed_until: 0.0,
                });
                backward.push(id);
            }
            // A closed stretch at the start of the rightmost lane of some multi-lane roads.
            if !stub && p.lanes >= 2 && rng.random_bool(0.3) {
                let fwd = rng.random_bool(0.5);
                let lane_id = if fwd {
                    forward[p.lanes - 1]
                } else {
                    backward[p.lanes - 1]
                };
                let close = rng.random_range(25.0..45.0);
                lanes[lane_id].closed_until = close;
                let path = lanes[lane_id].path.clone();
                let mut s = 3.0;
                let mut first = true;
                while s <= close {
                    let pos = path.point_at(s);
                    let yaw = path.yaw_at(s);
                    let (kind, l, w) = if first {
                        (StaticKind::ConstructionWarning, 0.6, 1.8)
                    } else {
                        (StaticKind::Cone, 0.4, 0.4)
                    };
                    // Cones stand along the lane's left edge after the sign, then across it.
                    let lateral = if first { 0.0 } else { 1.3 };
                    statics.push(StaticObject {
                        id: next_static_id,
                        kind,
                        footprint: WorldBox {
                            center: pos + P2::from_angle(yaw).left() * lateral,
                            yaw,
                            length: l,
                            width: w,
                        },
                        road: road_id,
                        lane: lane_id,
                    });
                    next_static_id += 1;
                    first = false;
                    s += 4.0;
                }
            }
            // Parked cars.
            for (side, on) in parking_sides.iter().enumerate() {
                if !*on {
                    continue;
                }
                let fwd = side == 0;
                let off = p.lanes as f64 * LANE_WIDTH + 0.5 * PARKING_WIDTH;
                let path = if fwd {
                    center.offset(-off)
                } else {
                    center.offset(off).reversed()
                };
                let mut s = rng.random_range(12.0..25.0);
                while s < path.length() - 15.0 {
                    if rng.random_bool(0.6) {
                        parking.push(ParkingSpot {
                            pose: super::geometry::Pose {
                                pos: path.point_at(s),
                                yaw: path.yaw_at(s),
                            },
                            road: road_id,
                            forward: fwd,
                        });
                    }
                    s += rng.random_range(6.5..9.0);
                }
            }
            roads.push(Road {
                id: road_id,
                a: RoadEnd::Junction {
                    junction: p.a.0,
                    arm: p.a.1,
                },
                b: match p.b {
                    Some((j, arm)) => RoadEnd::Junction { junction: j, arm },
                    None => RoadEnd::Edge,
                },
                center,
                lanes_per_dir: p.lanes,
                forward: forward.clone(),
                backward: backward.clone(),
                speed_limit: limit,
                parking: parking_sides,
                stub,
            });
            // Arms: at junction a the backward lanes arrive and the forward lanes leave.
            junctions[p.a.0].arms[p.a.1] = Some(Arm {
                road: road_id,
                dir,
                incoming: backward.clone(),
                outgoing: forward.clone(),
            });
            if let Some((jb, arm_b)) = p.b {
                junctions[jb].arms[arm_b] = Some(Arm {
                    road: road_id,
                    dir: -dir,
                    incoming: forward.clone(),
                    outgoing: backward.clone(),
                });
            }
        }

        // Connectors.
        #[allow(clippy::needless_range_loop)]
        for j in 0..n_j {
            let mut connectors = Vec::new();
            for from in 0..4 {
                for to in 0..4 {
                    let (Some(a_in), Some(a_out)) =
                        (&junctions[j].arms[from], &junctions[j].arms[to])
                    else {
                        continue;
                    };
                    let Some(turn) = Turn::between(from, to) else {
                        continue;
                    };
                    let n_in = a_in.incoming.len();
                    let n_out = a_out.outgoing.len();
                    let pairs: Vec<(usize, usize)> = match turn {
                        // Lanes beyond the outgoing count merge into its rightmost lane, except the
                        // rightmost incoming lane, which turns right.
                        Turn::Straight => (0..n_in)
                            .filter_map(|k| {
                                if k < n_out {
                                    Some((k, k))
                                } else if k + 1 < n_in {
                                    Some((k, n_out - 1))
                                } else {
                                    None
                                }
                            })
                            .collect(),
                        Turn::Left => vec![(0, 0)],
                        Turn::Right => vec![(n_in - 1, n_out - 1)],
                    };
                    for (ki, ko) in pairs {
                        let lin = a_in.incoming[ki];
                        let lout = a_out.outgoing[ko];
                        let p0 = *lanes[lin].path.points().last().unwrap_or(&P2::default());
                        let h0 = P2::from_angle(*lanes[lin].path.yaws().last().unwrap_or(&0.0));
                        let p3 = *lanes[lout].path.points().first().unwrap_or(&P2::default());
                        let h1 = P2::from_angle(*lanes[lout].path.yaws().first().unwrap_or(&0.0));
                        let raw = if turn == Turn::Straight {
                            vec![p0, p3]
                        } else {
                            bezier(p0, h0, p3, h1)
                        };
                        let id = lanes.len();
                        lanes.push(Lane {
                            id,
                            kind: LaneKind::Connector {
                                junction: j,
                                from_arm: from,
                                to_arm: to,
                                turn,
                            },
                            path: Polyline::resampled(&raw, PATH_STEP),
                            speed_limit: lanes[lin].speed_limit.min(lanes[lout].speed_limit),
                            successors: vec![lout],
                            predecessor: Some(lin),
                            end_junction: None,
                            closed_until: 0.0,
                        });
                        lanes[lin].successors.push(id);
                        connectors.push(id);
                    }
                }
            }
            junctions[j].connectors = connectors;
        }
        // Closed lanes take no traffic: their connectors are dropped, unless a lane would be
        // left without any way on, in which case the closure is lifted.
        let closed: Vec<LaneId> = lanes
            .iter()
            .filter(|l| l.closed_until > 0.0)
            .map(|l| l.id)
            .collect();
        for c in closed {
            let feeders: Vec<LaneId> = lanes
                .iter()
                .filter(|l| l.is_connector() && l.successors.first() == Some(&c))
                .filter_map(|l| l.predecessor)
                .collect();
            let strands = feeders.iter().any(|f| {
                lanes[*f].successors.iter().all(|s| {
                    lanes[*s]
                        .successors
                        .first()
                        .is_some_and(|o| lanes[*o].closed_until > 0.0)
                })
            });
            if strands {
                lanes[c].closed_until = 0.0;
                statics.retain(|o| o.lane != c);
            }
        }
        #[allow(clippy::needless_range_loop)]
        for j in 0..n_j {
            let keep: Vec<LaneId> = junctions[j]
                .connectors
                .iter()
                .copied()
                .filter(|c| {
                    lanes[*c]
                        .successors
                        .first()
                        .is_some_and(|o| lanes[*o].closed_until == 0.0)
                })
                .collect();
            for l in lanes.iter_mut() {
                if l.end_junction == Some(j) {
                    l.successors.retain(|s| keep.contains(s));
                }
            }
            let connectors = keep;
            // Conflicts: paths that come closer than a car's width, except a connector and
            // itself; connectors from the same lane diverge (the follower handles the leader).
            let m = connectors.len();
            let mut conflicts = vec![vec![false; m]; m];
            for a in 0..m {
                for b in (a + 1)..m {
                    let la = &lanes[connectors[a]];
                    let lb = &lanes[connectors[b]];
                    if la.predecessor == lb.predecessor {
                        continue;
                    }
                    let close = la
                        .path
                        .points()
                        .iter()
                        .any(|p| lb.path.points().iter().any(|q| p.dist(*q) < 2.6));
                    conflicts[a][b] = close;
                    conflicts[b][a] = close;
                }
            }
            junctions[j].connectors = connectors;
            junctions[j].conflicts = conflicts;
        }
        let mut lo = P2::new(f64::INFINITY, f64::INFINITY);
        let mut hi = P2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
        for r in &roads {
            for p in r.center.points() {
                lo = P2::new(lo.x.min(p.x), lo.y.min(p.y));
                hi = P2::new(hi.x.max(p.x), hi.y.max(p.y));
            }
        }
        Network {
            lanes,
            roads,
            junctions,
            statics,
            parking,
            bounds: [lo, hi],
        }
    }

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
