//! The ego's route: a sequence of lanes and junction connectors chosen from a seed, turned
//! into a dense path (0.25 m) with lane changes blended in, per-point speed limits, junction
//! flags and the navigation command.

use super::geometry::P2;
use super::network::{LaneId, LaneKind, Network, Turn};
use super::polyline::Polyline;
use rand::RngExt;
use rand_pcg::Pcg64;

/// Spacing of the dense route, metres.
pub const ROUTE_STEP: f64 = 0.25;
/// Distance before a junction's stop line from which the command names its manoeuvre.
pub const COMMAND_DISTANCE: f64 = 40.0;

/// The navigation command (the route's next manoeuvre).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum Command {
    /// Turn left at the next junction.
    Left,
    /// Turn right at the next junction.
    Right,
    /// Go straight across the next junction.
    Straight,
    /// Follow the lane (no junction within [`COMMAND_DISTANCE`]; lane changes included).
    Follow,
}

impl Command {
    /// All commands.
    pub const ALL: [Command; 4] = [
        Command::Left,
        Command::Right,
        Command::Straight,
        Command::Follow,
    ];
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Command::Left => "left",
            Command::Right => "right",
            Command::Straight => "straight",
            Command::Follow => "follow",
        }
    }
    fn from_turn(t: Turn) -> Command {
        match t {
            Turn::Left => Command::Left,
            Turn::Right => Command::Right,
            Turn::Straight => Command::Straight,
        }
    }
}

/// One point of the dense route.
#[derive(Clone, Copy, Debug)]
pub struct RoutePoint {
    /// The lane whose centre line this point follows (the target lane during a lane change).
    pub lane: LaneId,
    /// Speed limit, m/s.
    pub speed_limit: f64,
    /// Inside a junction (on a connector).
    pub junction: Option<usize>,
    /// Part of a lane change.
    pub lane_change: bool,
    /// The command at this point.
    pub command: Command,
}

/// A junction the route passes.
#[derive(Clone, Copy, Debug)]
pub struct RouteJunction {
    /// The junction.
    pub junction: usize,
    /// Connector taken.
    pub connector: LaneId,
    /// Incoming road lane.
    pub from_lane: LaneId,
    /// Route arc length of the stop line.
    pub stop_s: f64,
    /// Route arc length where the connector ends.
    pub exit_s: f64,
    /// Manoeuvre.
    pub turn: Turn,
}

/// The ego's route.
#[derive(Clone, Debug)]
pub struct Route {
    /// The dense path.
    pub path: Polyline,
    /// Attributes of each sample of `path`.
    pub points: Vec<RoutePoint>,
    /// Junctions passed, in order.
    pub junctions: Vec<RouteJunction>,
    /// Lanes in driving order (road lanes and connectors), without lane-change neighbours.
    pub lanes: Vec<LaneId>,
}

impl Route {
    /// A random route of `n_junctions` junctions over interior roads, starting `start_s`
    /// metres into a random road lane. `None` when the seed leads into a dead end.
    pub fn random(net: &Network, rng: &mut Pcg64, n_junctions: usize) -> Option<Route> {
        let interior: Vec<LaneId> = net
            .lanes
            .iter()
            .filter(|l| match l.kind {
                LaneKind::Road { road, .. } => !net.roads[road].stub && l.closed_until == 0.0,
                LaneKind::Connector { .. } => false,
            })
            .map(|l| l.id)
            .collect();
        let start_lane = interior[rng.random_range(0..interior.len())];
        let start_s = rng.random_range(8.0..(net.lanes[start_lane].path.length() * 0.3).max(9.0));
        // Road lanes of the route (one per road) and the connectors between them.
        let mut roads_lanes = vec![start_lane];
        let mut connectors = Vec::new();
        let mut current = start_lane;
        for _ in 0..n_junctions {
            let j = net.lanes[current].end_junction?;
            let (road, forward, _) = net.road_of(current)?;
            // Candidate manoeuvres from any lane of this road and direction.
            let dir_lanes = net.roads[road].lanes(forward);
            let mut options: Vec<LaneId> = Vec::new();
            for l in dir_lanes {
                for c in &net.lanes[*l].successors {
                    let out = net.lanes[*c].successors[0];
                    let interior_out = net.road_of(out).is_some_and(|(r, _, _)| !net.roads[r].stub);
                    if interior_out {
                        options.push(*c);
                    }
                }
            }
            if options.is_empty() {
                return None;
            }
            // Prefer turns a little (they are what makes driving interesting), then pick.
            let weights: Vec<f64> = options
                .iter()
                .map(|c| match net.lanes[*c].kind {
                    LaneKind::Connector {
                        turn: Turn::Straight,
                        ..
                    } => 1.0,
                    _ => 1.3,
                })
                .collect();
            let total: f64 = weights.iter().sum();
            let mut pick = rng.random_range(0.0..total);
            let mut chosen = options[0];
            for (c, w) in options.iter().zip(&weights) {
                if pick < *w {
                    chosen = *c;
                    break;
                }
                pick -= w;
            }
            let _ = j;
            connectors.push(chosen);
            current = net.lanes[chosen].successors[0];
            roads_lanes.push(current);
        }
        let end_s = (net.lanes[current].path.length() * 0.6)
            .max(30.0)
            .min(net.lanes[current].path.length() - 5.0);
        Some(Route::build(net, &roads_lanes, &connectors, start_s, end_s))
    }

    /// Builds the dense route. `road_lanes[k]` is the lane the route leaves road `k` by
    /// (the predecessor of `connectors[k]`), except the last one which is the final lane;
    /// the route starts in `road_lanes[0]`'s road on the lane it needs for the first
    /// manoeuvre, changing lanes where the next manoeuvre needs another lane.
    fn build(
        net: &Network,
        road_lanes: &[LaneId],
        connectors: &[LaneId],
        start_s: f64,
        end_s: f64,
    ) -> Route {
        let mut raw: Vec<(P2, RoutePoint)> = Vec::new();
        let mut junctions = Vec::new();
        let mut lanes_order = Vec::new();
        // Lane the ego is in on each road.
        let mut entry_lane = road_lanes[0];
        for k in 0..road_lanes.len() {
            let last = k + 1 == road_lanes.len();
            let exit_lane = if last {
                road_lanes[k]
            } else {
                net.lanes[connectors[k]].predecessor.unwrap_or(entry_lane)
            };
            let entry = if k == 0 { exit_lane } else { entry_lane };
            let len = net.lanes[entry].path.length();
            let s_begin = if k == 0 {
                start_s.max(net.lanes[entry].closed_until + 5.0)
            } else {
                0.0
            };
            let s_end = if last { end_s } else { len };
            let command_here = if last {
                Command::Follow
            } else {
                match net.lanes[connectors[k]].kind {
                    LaneKind::Connector { turn, .. } => Command::from_turn(turn),
                    _ => Command::Follow,
                }
            };
            // Lane changes from `entry` to `exit_lane`, one lane at a time, early on the road
            // and after any closed stretch of the target lanes.
            let (_, _, i_entry) = net.road_of(entry).unwrap_or((0, true, 0));
            let (_, _, i_exit) = net.road_of(exit_lane).unwrap_or((0, true, 0));
            let n_changes = (i_exit as i64 - i_entry as i64).unsigned_abs() as usize;
            let limit = net.lanes[entry].speed_limit;
            let mut changes: Vec<(LaneId, LaneId, f64, f64)> = Vec::new();
            if n_changes > 0 {
                let step: i64 = if i_exit > i_entry { 1 } else { -1 };
                let mut lane = entry;
                let mut s = s_begin + 6.0;
                let room = (s_end - 12.0 - s).max(0.0);
                let change_len = (limit * 2.6)
                    .clamp(22.0, 40.0)
                    .min(room / n_changes as f64)
                    .max(12.0);
                for _ in 0..n_changes {
                    let next = net.neighbour(lane, step).unwrap_or(lane);
                    s = s.max(net.lanes[next].closed_until + 4.0);
                    changes.push((lane, next, s, change_len));
                    s += change_len;
                    lane = next;
                }
            }
            let mut s = s_begin;
            while s < s_end || (last && s <= s_end) {
                let mut lane_here = entry;
                let mut pos = net.lanes[entry].path.point_at(s);
                let mut lane_change = false;
                for (a, b, c0, cl) in &changes {
                    if s >= *c0 {
                        if s < c0 + cl {
                            let u = (s - c0) / cl;
                            let w = u * u * (3.0 - 2.0 * u);
                            pos = net.lanes[*a]
                                .path
                                .point_at(s)
                                .lerp(net.lanes[*b].path.point_at(s), w);
                            lane_change = true;
                        } else {
                            pos = net.lanes[*b].path.point_at(s);
                        }
                        lane_here = *b;
                    }
                }
                let command = if !last && s_end - s <= COMMAND_DISTANCE {
                    command_here
                } else {
                    Command::Follow
                };
                raw.push((
                    pos,
                    RoutePoint {
                        lane: lane_here,
                        speed_limit: net.lanes[lane_here].speed_limit,
                        junction: None,
                        lane_change,
                        command,
                    },
                ));
                s += ROUTE_STEP;
            }
            lanes_order.push(entry);
            if entry != exit_lane {
                lanes_order.push(exit_lane);
            }
            if !last {
                let c = connectors[k];
                let (j, turn) = match net.lanes[c].kind {
                    LaneKind::Connector { junction, turn, .. } => (junction, turn),
                    _ => (0, Turn::Straight),
                };
                let path = &net.lanes[c].path;
                let mut cs = 0.0;
                while cs < path.length() {
                    raw.push((
                        path.point_at(cs),
                        RoutePoint {
                            lane: c,
                            speed_limit: net.lanes[c].speed_limit,
                            junction: Some(j),
                            lane_change: false,
                            command: Command::from_turn(turn),
                        },
                    ));
                    cs += ROUTE_STEP;
                }
                junctions.push(RouteJunction {
                    junction: j,
                    connector: c,
                    from_lane: exit_lane,
                    stop_s: 0.0,
                    exit_s: 0.0,
                    turn,
                });
                lanes_order.push(c);
                entry_lane = net.lanes[c].successors[0];
            }
        }
        // Drop near-duplicate points (piece joints) and build the path.
        let mut pts: Vec<P2> = Vec::with_capacity(raw.len());
        let mut attrs: Vec<RoutePoint> = Vec::with_capacity(raw.len());
        for (p, a) in raw {
            if pts.last().is_some_and(|q: &P2| q.dist(p) < 0.05) {
                continue;
            }
            pts.push(p);
            attrs.push(a);
        }
        let path = Polyline::from_points(pts);
        // Arc lengths of the junction stop lines and exits.
        let arc = path.arc().to_vec();
        for rj in junctions.iter_mut() {
            let first = attrs.iter().position(|a| a.lane == rj.connector);
            let last = attrs.iter().rposition(|a| a.lane == rj.connector);
            if let (Some(f), Some(l)) = (first, last) {
                rj.stop_s = arc[f];
                rj.exit_s = arc[(l + 1).min(arc.len() - 1)];
            }
        }
        Route {
            path,
            points: attrs,
            junctions,
            lanes: lanes_order,
        }
    }

    /// Index of the sample at or before arc length `s`.
    pub fn index_at(&self, s: f64) -> usize {
        let arc = self.path.arc();
        match arc.binary_search_by(|v| v.total_cmp(&s)) {
            Ok(i) => i,
            Err(i) => i.saturating_sub(1),
        }
        .min(arc.len().saturating_sub(1))
    }

    /// Attributes at arc length `s`.
    pub fn point_at(&self, s: f64) -> &RoutePoint {
        &self.points[self.index_at(s)]
    }

    /// Total length.
    pub fn length(&self) -> f64 {
        self.path.length()
    }

    /// The next junction whose exit lies ahead of `s`.
    pub fn next_junction(&self, s: f64) -> Option<&RouteJunction> {
        self.junctions.iter().find(|j| j.exit_s > s)
    }
}
