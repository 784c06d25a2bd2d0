//! Generating a town, one phase at a time: the junction grid, the road prototypes (lane
//! counts first, since they size the junctions), the junctions and their control, the roads
//! with their lanes, road works and parked cars, the connectors through each junction, the
//! closures that would strand traffic lifted, and the conflicts between connectors.
//!
//! The phases draw from one random stream in a fixed order, so a seed gives the same town
//! on every machine; reordering draws changes every generated data set.

use super::rules::{TownRules, TOWN};
use super::{
    Arm, Control, Junction, Lane, LaneId, LaneKind, LightPlan, Network, NetworkParams, ParkingSpot,
    Road, RoadEnd, StaticKind, StaticObject, Turn, CROSSWALK_WIDTH, LANE_WIDTH, PARKING_WIDTH,
    PATH_STEP, STOP_LINE_GAP, STUB_LENGTH,
};
use crate::sim::geometry::{Pose, WorldBox, P2};
use crate::sim::polyline::Polyline;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

/// Mixed into the seed so the network's stream differs from the world's ("network!").
const NETWORK_SALT: u64 = 0x6e65_7477_6f72_6b21;

/// Unit vectors of the arms, in arm order: E, N, W, S.
const ARM_DIRS: [P2; 4] = [
    P2::new(1.0, 0.0),
    P2::new(0.0, 1.0),
    P2::new(-1.0, 0.0),
    P2::new(0.0, -1.0),
];

/// Ids of static objects start here, far above any actor id of a world.
const FIRST_STATIC_ID: u32 = 1_000_000;

/// Points per Bézier connector (dense enough for the 0.5 m resampling of any turn).
const BEZIER_SAMPLES: usize = 64;

/// The handle length of a connector's Bézier as a share of its chord: for a quarter circle
/// the optimal handle is 0.5523 r and r is about chord / sqrt(2), so 0.39.
const BEZIER_HANDLE: f64 = 0.39;

impl Network {
    /// Generates a town from `seed`.
    pub fn generate(seed: u64, params: &NetworkParams) -> Network {
        let rules = &TOWN;
        let mut rng = Pcg64::seed_from_u64(seed ^ NETWORK_SALT);
        let grid = Grid::draw(params, rules, &mut rng);
        let protos = road_prototypes(&grid, rules, &mut rng);
        let junctions = junctions(&grid, &protos, rules, &mut rng);
        let mut town = Town {
            junctions,
            lanes: Vec::new(),
            roads: Vec::new(),
            statics: Vec::new(),
            parking: Vec::new(),
            next_static_id: FIRST_STATIC_ID,
        };
        for p in &protos {
            town.add_road(p, rules, &mut rng);
        }
        town.connect_junctions();
        town.lift_stranding_closures();
        town.prune_closed_connectors(rules);
        town.finish()
    }
}

/// Where the junctions stand: a grid with uneven block lengths.
struct Grid {
    rows: usize,
    cols: usize,
    xs: Vec<f64>,
    ys: Vec<f64>,
}

impl Grid {
    fn draw(params: &NetworkParams, rules: &TownRules, rng: &mut Pcg64) -> Grid {
        let rows = params.rows.max(2);
        let cols = params.cols.max(2);
        let mut line = |n: usize| {
            let mut at = vec![0.0];
            for _ in 1..n {
                let last = *at.last().unwrap_or(&0.0);
                at.push(last + rng.random_range(rules.block_length.clone()));
            }
            at
        };
        let xs = line(cols);
        let ys = line(rows);
        Grid { rows, cols, xs, ys }
    }

    fn id(&self, r: usize, c: usize) -> usize {
        r * self.cols + c
    }

    fn junctions(&self) -> usize {
        self.rows * self.cols
    }
}

/// A road before it has geometry: its ends (junction, arm), its lanes and its bend.
struct Proto {
    a: (usize, usize),
    b: Option<(usize, usize)>,
    lanes: usize,
    bump: f64,
}

fn pick_lanes(rules: &TownRules, rng: &mut Pcg64) -> usize {
    let draw = rng.random_range(0..rules.lane_draws);
    if draw < rules.lanes_one_below {
        1
    } else if draw < rules.lanes_two_below {
        2
    } else {
        3
    }
}

fn pick_bump(rules: &TownRules, rng: &mut Pcg64) -> f64 {
    if rng.random_bool(rules.bend_chance) {
        rng.random_range(rules.bend_size.clone()) * if rng.random_bool(0.5) { 1.0 } else { -1.0 }
    } else {
        0.0
    }
}

/// The roads of the grid, east and north from each junction, and the stubs from boundary
/// junctions to the map edge.
fn road_prototypes(grid: &Grid, rules: &TownRules, rng: &mut Pcg64) -> Vec<Proto> {
    let mut protos = Vec::new();
    for r in 0..grid.rows {
        for c in 0..grid.cols {
            let j = grid.id(r, c);
            if c + 1 < grid.cols {
                let lanes = pick_lanes(rules, rng);
                let bump = pick_bump(rules, rng);
                protos.push(Proto {
                    a: (j, 0),
                    b: Some((grid.id(r, c + 1), 2)),
                    lanes,
                    bump,
                });
            }
            if r + 1 < grid.rows {
                let lanes = pick_lanes(rules, rng);
                let bump = pick_bump(rules, rng);
                protos.push(Proto {
                    a: (j, 1),
                    b: Some((grid.id(r + 1, c), 3)),
                    lanes,
                    bump,
                });
            }
            let boundary = [
                (c + 1 == grid.cols, 0),
                (r + 1 == grid.rows, 1),
                (c == 0, 2),
                (r == 0, 3),
            ];
            for (on_edge, arm) in boundary {
                if on_edge {
                    let lanes = pick_lanes(rules, rng).min(rules.stub_max_lanes);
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
    protos
}

/// The junctions, sized by their widest arm, with lights or (small ones, sometimes) stop
/// signs.
fn junctions(grid: &Grid, protos: &[Proto], rules: &TownRules, rng: &mut Pcg64) -> Vec<Junction> {
    let mut max_lanes = vec![1usize; grid.junctions()];
    for p in protos {
        max_lanes[p.a.0] = max_lanes[p.a.0].max(p.lanes);
        if let Some(b) = p.b {
            max_lanes[b.0] = max_lanes[b.0].max(p.lanes);
        }
    }
    (0..grid.junctions())
        .map(|j| {
            let (r, c) = (j / grid.cols, j % grid.cols);
            let half = max_lanes[j] as f64 * LANE_WIDTH + rules.junction_margin;
            let control = if max_lanes[j] <= rules.stop_sign_max_lanes
                && rng.random_bool(rules.stop_sign_chance)
            {
                Control::Stop
            } else {
                light_plan(rules, rng)
            };
            Junction {
                id: j,
                center: P2::new(grid.xs[c], grid.ys[r]),
                half,
                stop_dist: half + CROSSWALK_WIDTH + STOP_LINE_GAP,
                arms: [None, None, None, None],
                control,
                connectors: Vec::new(),
                conflicts: Vec::new(),
            }
        })
        .collect()
}

/// A fixed-time plan: each arm green in turn, the cycle started at a random offset.
fn light_plan(rules: &TownRules, rng: &mut Pcg64) -> Control {
    let green = rng.random_range(rules.green.clone());
    let order = vec![0, 1, 2, 3];
    let cycle = order.len() as f64 * (green + rules.yellow + rules.all_red);
    Control::Lights(LightPlan {
        order,
        green,
        yellow: rules.yellow,
        all_red: rules.all_red,
        offset: rng.random_range(0.0..cycle),
    })
}

fn speed_limit_kmh(lanes: usize, rules: &TownRules, rng: &mut Pcg64) -> f64 {
    let choices = &rules.speed_limits_kmh[lanes.clamp(1, 3) - 1];
    choices[rng.random_range(0..choices.len())]
}

/// A cubic Bézier from `p0` heading `h0` to `p3` heading `h1`, sampled densely.
fn bezier(p0: P2, h0: P2, p3: P2, h1: P2) -> Vec<P2> {
    let d = BEZIER_HANDLE * p0.dist(p3);
    let p1 = p0 + h0 * d;
    let p2 = p3 - h1 * d;
    (0..=BEZIER_SAMPLES)
        .map(|k| {
            let t = k as f64 / BEZIER_SAMPLES as f64;
            let u = 1.0 - t;
            p0 * (u * u * u) + p1 * (3.0 * u * u * t) + p2 * (3.0 * u * t * t) + p3 * (t * t * t)
        })
        .collect()
}

/// The town while it is built.
struct Town {
    junctions: Vec<Junction>,
    lanes: Vec<Lane>,
    roads: Vec<Road>,
    statics: Vec<StaticObject>,
    parking: Vec<ParkingSpot>,
    next_static_id: u32,
}

impl Town {
    /// Builds one road: centre line, lanes both ways, road works, parked cars, and the
    /// junction arms it attaches to.
    fn add_road(&mut self, p: &Proto, rules: &TownRules, rng: &mut Pcg64) {
        let dir = ARM_DIRS[p.a.1];
        let center = self.center_line(p, dir, rules);
        let road_id = self.roads.len();
        let stub = p.b.is_none();
        let limit = speed_limit_kmh(p.lanes, rules, rng) / 3.6;
        let parking_sides = if stub {
            [false, false]
        } else {
            [
                rng.random_bool(rules.parking_chance),
                rng.random_bool(rules.parking_chance),
            ]
        };
        let (forward, backward) = self.add_lanes(p, road_id, &center, limit);
        if !stub && p.lanes >= 2 && rng.random_bool(rules.closure_chance) {
            let lane = if rng.random_bool(0.5) {
                forward[p.lanes - 1]
            } else {
                backward[p.lanes - 1]
            };
            self.close_lane_start(lane, road_id, rules, rng);
        }
        for (side, on) in parking_sides.iter().enumerate() {
            if *on {
                self.park_cars(&center, p.lanes, side == 0, road_id, rules, rng);
            }
        }
        self.roads.push(Road {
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
        // At junction a the backward lanes arrive and the forward lanes leave.
        self.junctions[p.a.0].arms[p.a.1] = Some(Arm {
            road: road_id,
            dir,
            incoming: backward.clone(),
            outgoing: forward.clone(),
        });
        if let Some((jb, arm_b)) = p.b {
            self.junctions[jb].arms[arm_b] = Some(Arm {
                road: road_id,
                dir: -dir,
                incoming: forward,
                outgoing: backward,
            });
        }
    }

    /// The road's centre line between the stop lines (or to the map edge), with its bend.
    fn center_line(&self, p: &Proto, dir: P2, rules: &TownRules) -> Polyline {
        let ja = &self.junctions[p.a.0];
        let start = ja.center + dir * ja.stop_dist;
        let end = match p.b {
            Some((jb, _)) => self.junctions[jb].center - dir * self.junctions[jb].stop_dist,
            None => ja.center + dir * (ja.stop_dist + STUB_LENGTH),
        };
        let n = (start.dist(end) / rules.raw_step).ceil() as usize;
        let raw: Vec<P2> = (0..=n)
            .map(|k| {
                let u = k as f64 / n as f64;
                let off = p.bump * 0.5 * (1.0 - (std::f64::consts::TAU * u).cos());
                start.lerp(end, u) + dir.left() * off
            })
            .collect();
        Polyline::resampled(&raw, PATH_STEP)
    }

    /// The road's lanes, leftmost first, forward (a to b) and backward.
    fn add_lanes(
        &mut self,
        p: &Proto,
        road: usize,
        center: &Polyline,
        limit: f64,
    ) -> (Vec<LaneId>, Vec<LaneId>) {
        let mut forward = Vec::new();
        let mut backward = Vec::new();
        for k in 0..p.lanes {
            let off = (k as f64 + 0.5) * LANE_WIDTH;
            for fwd in [true, false] {
                let id = self.lanes.len();
                self.lanes.push(Lane {
                    id,
                    kind: LaneKind::Road {
                        road,
                        forward: fwd,
                        index: k,
                    },
                    path: if fwd {
                        center.offset(-off)
                    } else {
                        center.offset(off).reversed()
                    },
                    speed_limit: limit,
                    successors: Vec::new(),
                    predecessor: None,
                    end_junction: if fwd { p.b.map(|b| b.0) } else { Some(p.a.0) },
                    closed_until: 0.0,
                });
                if fwd {
                    forward.push(id);
                } else {
                    backward.push(id);
                }
            }
        }
        (forward, backward)
    }

    /// Road works: the first metres of `lane` closed, a warning sign, then cones along the
    /// lane's left edge.
    fn close_lane_start(&mut self, lane: LaneId, road: usize, rules: &TownRules, rng: &mut Pcg64) {
        let close = rng.random_range(rules.closure_length.clone());
        self.lanes[lane].closed_until = close;
        let path = self.lanes[lane].path.clone();
        let mut s = rules.closure_start;
        let mut first = true;
        while s <= close {
            let pos = path.point_at(s);
            let yaw = path.yaw_at(s);
            let (kind, (length, width), lateral) = if first {
                (StaticKind::ConstructionWarning, rules.sign_size, 0.0)
            } else {
                (StaticKind::Cone, rules.cone_size, rules.cone_lateral)
            };
            self.statics.push(StaticObject {
                id: self.next_static_id,
                kind,
                footprint: WorldBox {
                    center: pos + P2::from_angle(yaw).left() * lateral,
                    yaw,
                    length,
                    width,
                },
                road,
                lane,
            });
            self.next_static_id += 1;
            first = false;
            s += rules.cone_spacing;
        }
    }

    /// Parked cars along the strip right of the forward (`fwd`) or backward lanes.
    fn park_cars(
        &mut self,
        center: &Polyline,
        lanes: usize,
        fwd: bool,
        road: usize,
        rules: &TownRules,
        rng: &mut Pcg64,
    ) {
        let off = lanes as f64 * LANE_WIDTH + 0.5 * PARKING_WIDTH;
        let path = if fwd {
            center.offset(-off)
        } else {
            center.offset(off).reversed()
        };
        let mut s = rng.random_range(rules.first_parked.clone());
        while s < path.length() - rules.parking_end_clearance {
            if rng.random_bool(rules.parking_taken) {
                self.parking.push(ParkingSpot {
                    pose: Pose {
                        pos: path.point_at(s),
                        yaw: path.yaw_at(s),
                    },
                    road,
                    forward: fwd,
                });
            }
            s += rng.random_range(rules.parking_gap.clone());
        }
    }

    /// Connectors through every junction, from each incoming lane to the outgoing lanes of
    /// the other arms.
    fn connect_junctions(&mut self) {
        for j in 0..self.junctions.len() {
            let mut connectors = Vec::new();
            for from in 0..4 {
                for to in 0..4 {
                    let (Some(a_in), Some(a_out)) =
                        (&self.junctions[j].arms[from], &self.junctions[j].arms[to])
                    else {
                        continue;
                    };
                    let Some(turn) = Turn::between(from, to) else {
                        continue;
                    };
                    let pairs: Vec<(LaneId, LaneId)> = lane_pairs(turn, a_in, a_out);
                    for (lin, lout) in pairs {
                        connectors.push(self.add_connector(j, from, to, turn, lin, lout));
                    }
                }
            }
            self.junctions[j].connectors = connectors;
        }
    }

    /// One connector from road lane `lin` to road lane `lout`: straight across, or a
    /// Bézier for turns.
    fn add_connector(
        &mut self,
        junction: usize,
        from_arm: usize,
        to_arm: usize,
        turn: Turn,
        lin: LaneId,
        lout: LaneId,
    ) -> LaneId {
        let (a, b) = (&self.lanes[lin].path, &self.lanes[lout].path);
        let p0 = *a.points().last().unwrap_or(&P2::default());
        let h0 = P2::from_angle(*a.yaws().last().unwrap_or(&0.0));
        let p3 = *b.points().first().unwrap_or(&P2::default());
        let h1 = P2::from_angle(*b.yaws().first().unwrap_or(&0.0));
        let raw = if turn == Turn::Straight {
            vec![p0, p3]
        } else {
            bezier(p0, h0, p3, h1)
        };
        let id = self.lanes.len();
        self.lanes.push(Lane {
            id,
            kind: LaneKind::Connector {
                junction,
                from_arm,
                to_arm,
                turn,
            },
            path: Polyline::resampled(&raw, PATH_STEP),
            speed_limit: self.lanes[lin]
                .speed_limit
                .min(self.lanes[lout].speed_limit),
            successors: vec![lout],
            predecessor: Some(lin),
            end_junction: None,
            closed_until: 0.0,
        });
        self.lanes[lin].successors.push(id);
        id
    }

    /// Closed lanes take no traffic, so their connectors go; but where a lane would be left
    /// without any way on, its closure is lifted (and its cones removed) instead.
    fn lift_stranding_closures(&mut self) {
        let lanes = &mut self.lanes;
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
                self.statics.retain(|o| o.lane != c);
            }
        }
    }

    /// Drops the connectors into closed lanes, then finds each junction's conflicts.
    fn prune_closed_connectors(&mut self, rules: &TownRules) {
        for j in 0..self.junctions.len() {
            let lanes = &mut self.lanes;
            let keep: Vec<LaneId> = self.junctions[j]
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
            self.junctions[j].conflicts = conflicts(lanes, &keep, rules);
            self.junctions[j].connectors = keep;
        }
    }

    /// The network, with the bounding box of its roads.
    fn finish(self) -> Network {
        let mut lo = P2::new(f64::INFINITY, f64::INFINITY);
        let mut hi = P2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
        for r in &self.roads {
            for p in r.center.points() {
                lo = P2::new(lo.x.min(p.x), lo.y.min(p.y));
                hi = P2::new(hi.x.max(p.x), hi.y.max(p.y));
            }
        }
        Network {
            lanes: self.lanes,
            roads: self.roads,
            junctions: self.junctions,
            statics: self.statics,
            parking: self.parking,
            bounds: [lo, hi],
        }
    }
}

/// Which incoming lane connects to which outgoing lane for a turn. Straight on, lanes keep
/// their position; lanes beyond the outgoing count merge into its rightmost lane, except
/// the rightmost incoming lane, which turns right only. Left turns leave from the leftmost
/// lane, right turns from the rightmost.
fn lane_pairs(turn: Turn, a_in: &Arm, a_out: &Arm) -> Vec<(LaneId, LaneId)> {
    let n_in = a_in.incoming.len();
    let n_out = a_out.outgoing.len();
    let positions: Vec<(usize, usize)> = match turn {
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
    positions
        .into_iter()
        .map(|(ki, ko)| (a_in.incoming[ki], a_out.outgoing[ko]))
        .collect()
}

/// Connector pairs whose paths come closer than [`TownRules::conflict_distance`]; two
/// connectors from the same lane diverge and do not conflict (the follower handles the
/// leader).
fn conflicts(lanes: &[Lane], connectors: &[LaneId], rules: &TownRules) -> Vec<Vec<bool>> {
    let m = connectors.len();
    let mut conflicts = vec![vec![false; m]; m];
    for a in 0..m {
        for b in (a + 1)..m {
            let la = &lanes[connectors[a]];
            let lb = &lanes[connectors[b]];
            if la.predecessor == lb.predecessor {
                continue;
            }
            let close = la.path.points().iter().any(|p| {
                lb.path
                    .points()
                    .iter()
                    .any(|q| p.dist(*q) < rules.conflict_distance)
            });
            conflicts[a][b] = close;
            conflicts[b][a] = close;
        }
    }
    conflicts
}
