//! Background traffic: vehicles that follow lanes exactly, choose their way through
//! junctions at random, keep their distance with IDM, obey lights and stop signs, wait
//! for conflicting junction traffic (including the ego) and yield to pedestrians.

use super::actor::{ActorClass, ActorState, Controls, MAX_WHEEL_ANGLE, PAINTS};
use super::geometry::{Pose, P2};
use super::idm::{idm_accel, IdmParams};
use super::network::{Control, LaneId, LightState, Network};
use rand::RngExt;
use rand_pcg::Pcg64;

/// Comfortable deceleration of traffic, m/s^2 (also its decision threshold at yellow).
pub const NPC_COMFORT_DECEL: f64 = 3.0;
/// Hardest braking of traffic, m/s^2.
pub const NPC_MAX_BRAKE: f64 = 8.0;
/// Lateral acceleration traffic accepts in curves, m/s^2.
pub const NPC_LATERAL_ACCEL: f64 = 2.5;

/// A background vehicle.
#[derive(Clone, Debug)]
pub struct Npc {
    /// Shared state (pose = box centre on the lane's centre line).
    pub state: ActorState,
    /// Current lane.
    pub lane: LaneId,
    /// Arc length of the box centre on the lane.
    pub s: f64,
    /// Lanes ahead, in order.
    pub plan: Vec<LaneId>,
    /// Desired-speed factor on the speed limit.
    pub speed_factor: f64,
    /// IDM parameters.
    pub idm: IdmParams,
    /// Time it came to rest at the current stop sign.
    pub stopped_at: Option<f64>,
    /// Allowed to enter the next junction (latched: a yellow it could not stop for).
    pub committed: bool,
    /// Time it entered its current connector.
    pub entered_at: f64,
}

impl Npc {
    /// A vehicle of `class` on `lane` at `s` moving at `speed`.
    pub fn new(
        id: u32,
        class: ActorClass,
        rng: &mut Pcg64,
        lane: LaneId,
        s: f64,
        speed: f64,
    ) -> Npc {
        let (l, w, wb) = class.dimensions();
        let jitter = rng.random_range(0.95..1.05);
        let idm = IdmParams {
            accel: match class {
                ActorClass::Truck => 1.2,
                ActorClass::Bicycle => 1.0,
                _ => rng.random_range(1.6..2.4),
            },
            decel: NPC_COMFORT_DECEL,
            min_gap: 2.5,
            headway: rng.random_range(1.1..1.6),
            delta: 4.0,
        };
        Npc {
            state: ActorState {
                id,
                class,
                paint: rng.random_range(0..PAINTS.len()) as u8,
                pose: Pose::default(),
                length: l * jitter,
                width: w,
                wheelbase: wb * jitter,
                speed,
                controls: Controls::default(),
                parked: false,
            },
            lane,
            s,
            plan: Vec::new(),
            speed_factor: match class {
                ActorClass::Bicycle => 0.0,
                _ => rng.random_range(0.62..0.78),
            },
            idm,
            stopped_at: None,
            committed: false,
            entered_at: 0.0,
        }
    }

    /// Desired speed on a lane with `limit`.
    pub fn desired_speed(&self, limit: f64) -> f64 {
        match self.state.class {
            ActorClass::Bicycle => 5.0f64.min(limit),
            _ => limit * self.speed_factor,
        }
    }

    /// Extends the plan to at least three lanes ahead with random choices.
    pub fn extend_plan(&mut self, net: &Network, rng: &mut Pcg64) {
        while self.plan.len() < 3 {
            let last = self.plan.last().copied().unwrap_or(self.lane);
            let succ = &net.lanes[last].successors;
            if succ.is_empty() {
                break;
            }
            let pick = if self.state.class.is_two_wheeler() && succ.len() > 1 {
                // Two-wheelers keep to the right: the right turn or straight, never left.
                let allowed: Vec<LaneId> = succ
                    .iter()
                    .copied()
                    .filter(|c| {
                        !matches!(
                            net.lanes[*c].kind,
                            super::network::LaneKind::Connector {
                                turn: super::network::Turn::Left,
                                ..
                            }
                        )
                    })
                    .collect();
                if allowed.is_empty() {
                    succ[rng.random_range(0..succ.len())]
                } else {
                    allowed[rng.random_range(0..allowed.len())]
                }
            } else {
                succ[rng.random_range(0..succ.len())]
            };
            self.plan.push(pick);
        }
    }

    /// Places the box on its lane.
    pub fn update_pose(&mut self, net: &Network) {
        let path = &net.lanes[self.lane].path;
        self.state.pose = Pose {
            pos: path.point_at(self.s),
            yaw: path.yaw_at(self.s),
        };
    }

    /// The steering that keeps a vehicle on its lane's curvature (held by forecasts).
    pub fn lane_steer(&self, net: &Network) -> f64 {
        let k = net.lanes[self.lane].path.curvature_at(self.s);
        (-(self.state.wheelbase * k).atan() / MAX_WHEEL_ANGLE).clamp(-1.0, 1.0)
    }
}

/// What a junction looks like to traffic this tick.
#[derive(Clone, Debug, Default)]
pub struct JunctionTraffic {
    /// `(junction, connector, actor id, entered at)` for actors on connectors.
    pub occupied: Vec<(usize, LaneId, u32, f64)>,
    /// `(junction, connector it will take, actor id, arrival time)` at stop lines.
    pub waiting: Vec<(usize, LaneId, u32, f64)>,
}

impl JunctionTraffic {
    /// Whether `connector` of `junction` may be entered now by actor `me`: no conflicting
    /// connector is occupied by someone else.
    pub fn clear_for(&self, net: &Network, junction: usize, connector: LaneId, me: u32) -> bool {
        let j = &net.junctions[junction];
        self.occupied
            .iter()
            .all(|(jj, c, id, _)| *jj != junction || *id == me || !j.conflict(*c, connector))
    }

    /// Whether actor `me`, waiting since `arrival`, is first among waiting actors whose
    /// movements conflict with its own (earlier arrival first, then lower id).
    pub fn first_in_line(
        &self,
        net: &Network,
        junction: usize,
        connector: LaneId,
        me: u32,
        arrival: f64,
    ) -> bool {
        let j = &net.junctions[junction];
        self.waiting.iter().all(|(jj, c, id, t)| {
            *jj != junction || *id == me || !j.conflict(*c, connector) || (*t, *id) > (arrival, me)
        })
    }
}

/// Distance from a point to a box (0 inside).
pub fn point_box_distance(p: P2, b: &ActorState) -> f64 {
    let d = p - b.pose.pos;
    let f = b.pose.dir();
    let along = d.dot(f).abs() - 0.5 * b.length;
    let across = d.dot(f.left()).abs() - 0.5 * b.width;
    let ax = along.max(0.0);
    let ay = across.max(0.0);
    (ax * ax + ay * ay).sqrt()
}

/// The nearest obstacle in a corridor along `samples` (points 1 m apart starting at the
/// vehicle's centre): `(gap, speed along the corridor)` for the first sample whose
/// distance to `other` is below `half_width`.
pub fn corridor_hit(
    samples: &[(P2, P2)],
    other: &ActorState,
    half_width: f64,
    own_half_length: f64,
) -> Option<(f64, f64)> {
    for (k, (p, dir)) in samples.iter().enumerate() {
        if point_box_distance(*p, other) < half_width {
            let along = other.velocity().dot(*dir);
            let gap = k as f64 - own_half_length - 0.5 * other.length.min(other.width);
            return Some((gap.max(0.0), along.max(0.0)));
        }
    }
    None
}

/// Points 1 m apart along a path of `(lane, offset)` pieces, up to `look` metres.
fn corridor(net: &Network, path_lanes: &[(LaneId, f64)], look: f64) -> Vec<(P2, P2)> {
    let mut samples: Vec<(P2, P2)> = Vec::with_capacity(64);
    let mut seg = 0;
    let mut d = 0.0;
    while d <= look {
        while seg + 1 < path_lanes.len() && d >= path_lanes[seg + 1].1 {
            seg += 1;
        }
        let (l, off) = path_lanes[seg];
        let ln = &net.lanes[l];
        let s = d - off;
        if s > ln.path.length() {
            break;
        }
        samples.push((ln.path.point_at(s), P2::from_angle(ln.path.yaw_at(s))));
        d += 1.0;
    }
    samples
}

/// Like [`corridor_hit`], but sweeping the vehicle's own box (`length` x `width` plus a
/// margin) along the samples with the path's heading and testing it against `other` with
/// the core's oriented-box test: it sees the overhang of a long vehicle in a tight turn.
pub fn swept_hit(
    samples: &[(P2, P2)],
    length: f64,
    width: f64,
    other: &ActorState,
) -> Option<(f64, f64)> {
    let origin = other.pose.pos;
    let ob = other.footprint().to_core(origin)?;
    let reach = 0.5 * (length * length + width * width).sqrt()
        + 0.5 * (other.length * other.length + other.width * other.width).sqrt()
        + 0.6;
    for (k, (p, dir)) in samples.iter().enumerate() {
        if p.dist(origin) > reach {
            continue;
        }
        let b = super::geometry::WorldBox {
            center: *p,
            yaw: dir.angle(),
            length: length + 0.6,
            width: width + 0.6,
        };
        if b.to_core(origin).is_some_and(|mb| mb.intersects(&ob)) {
            let along = other.velocity().dot(*dir).max(0.0);
            return Some(((k as f64 - 0.3).max(0.0), along));
        }
    }
    None
}

/// Inputs of one traffic decision.
pub struct TrafficContext<'a> {
    /// The network.
    pub net: &'a Network,
    /// Simulation time, seconds.
    pub t: f64,
    /// All vehicles of the traffic.
    pub npcs: &'a [Npc],
    /// `lane -> indices of npcs on it, by increasing s`.
    pub by_lane: &'a [Vec<usize>],
    /// The ego's state.
    pub ego: &'a ActorState,
    /// Pedestrians.
    pub walkers: &'a [ActorState],
    /// Junction occupancy.
    pub junctions: &'a JunctionTraffic,
    /// Per lane, the curve speed every 2 m (see [`curve_caps`]).
    pub curve_caps: &'a [Vec<f64>],
}

/// The highest speed traffic takes each 2 m of every lane in curves.
pub fn curve_caps(net: &Network) -> Vec<Vec<f64>> {
    net.lanes
        .iter()
        .map(|l| {
            let n = (l.path.length() / 2.0) as usize + 1;
            (0..n)
                .map(|k| {
                    let c = l.path.curvature_at(k as f64 * 2.0).abs();
                    if c > 1e-4 {
                        (NPC_LATERAL_ACCEL / c).sqrt()
                    } else {
                        f64::INFINITY
                    }
                })
                .collect()
        })
        .collect()
}

/// The acceleration traffic vehicle `i` applies now, and whether it may enter the junction
/// ahead (to latch a yellow).
pub fn npc_accel(ctx: &TrafficContext, i: usize) -> (f64, bool) {
    let me = &ctx.npcs[i];
    let net = ctx.net;
    let v = me.state.speed;
    let lane = &net.lanes[me.lane];
    let limit = lane.speed_limit;
    let half_l = 0.5 * me.state.length;
    // Path ahead: current lane remainder then the plan.
    let mut path_lanes: Vec<(LaneId, f64)> = vec![(me.lane, -me.s)];
    let mut acc = lane.path.length() - me.s;
    for l in &me.plan {
        path_lanes.push((*l, acc));
        acc += net.lanes[*l].path.length();
        if acc > 90.0 {
            break;
        }
    }
    // Desired speed with curves and limits ahead (a comfortable braking profile).
    let mut v0 = me.desired_speed(limit);
    for (l, off) in &path_lanes {
        let ln = &net.lanes[*l];
        let len = ln.path.length();
        let mut s = if *off < 0.0 { -off } else { 0.0 };
        while s < len {
            let d = off + s;
            if d > 60.0 {
                break;
            }
            let vc = ctx.curve_caps[*l]
                .get((s / 2.0) as usize)
                .copied()
                .unwrap_or(f64::INFINITY);
            let vl = me.desired_speed(ln.speed_limit).min(vc);
            v0 = v0.min((vl * vl + 2.0 * 2.0 * d.max(0.0)).sqrt());
            s += 2.0;
        }
    }
    let mut accel = idm_accel(&me.idm, v, v0.max(0.5), None);
    let follow = |gap: f64, v_lead: f64, accel: &mut f64| {
        let a = idm_accel(&me.idm, v, v0.max(0.5), Some((gap, v_lead)));
        if a < *accel {
            *accel = a;
        }
    };
    // Leaders on the lanes of the path.
    for (l, off) in &path_lanes {
        if let Some(list) = ctx.by_lane.get(*l) {
            for &j in list {
                if j == i {
                    continue;
                }
                let o = &ctx.npcs[j];
                let d = off + o.s;
                if d <= 0.0 {
                    continue;
                }
                let gap = d - half_l - 0.5 * o.state.length;
                follow(gap, o.state.speed, &mut accel);
                break;
            }
        }
    }
    // Vehicles that share the start of a diverging connector, the ego, and pedestrians are
    // found geometrically in a corridor 1 m apart along the path.
    let look = (v * 3.0 + 20.0).clamp(20.0, 60.0);
    let hw = 0.5 * me.state.width + 0.35;
    let near = |o: &ActorState| o.pose.pos.dist(me.state.pose.pos) < look + 10.0;
    let on_connector = lane.is_connector();
    let needs_corridor = near(ctx.ego) || ctx.walkers.iter().any(near) || on_connector;
    let samples = if needs_corridor {
        corridor(net, &path_lanes, look)
    } else {
        Vec::new()
    };
    if near(ctx.ego) {
        // The gap is measured between box positions: one sample = 1 m of travel.
        if let Some((gap, vl)) = swept_hit(&samples, me.state.length, me.state.width, ctx.ego) {
            follow(gap, vl, &mut accel);
        }
    }
    for w in ctx.walkers {
        if !near(w) {
            continue;
        }
        // A pedestrian counts when it is in the corridor now or will be within 2 s.
        let mut probe = *w;
        let mut hit = None;
        for k in 0..5 {
            probe.pose.pos = w.pose.pos + w.velocity() * (k as f64 * 0.5);
            if let Some(h) = corridor_hit(&samples, &probe, hw + 0.5, half_l) {
                hit = Some(h);
                break;
            }
        }
        if let Some((gap, _)) = hit {
            follow((gap - 1.5).max(0.1), 0.0, &mut accel);
        }
    }
    if let Some(lane_now) = net.lanes.get(me.lane) {
        if on_connector {
            // Siblings: vehicles on other connectors out of the same incoming lane.
            if let Some(pred) = lane_now.predecessor {
                for c in &net.lanes[pred].successors {
                    if *c == me.lane {
                        continue;
                    }
                    for &j in ctx.by_lane.get(*c).map(|v| v.as_slice()).unwrap_or(&[]) {
                        if let Some((gap, vl)) = swept_hit(
                            &samples,
                            me.state.length,
                            me.state.width,
                            &ctx.npcs[j].state,
                        ) {
                            follow(gap, vl, &mut accel);
                        }
                    }
                }
            }
        }
    }
    // Junction ahead: stop at the line unless allowed in.
    let mut may_enter = me.committed;
    if !lane.is_connector() {
        if let (Some(jid), Some(next)) = (lane.end_junction, me.plan.first().copied()) {
            let d_line = lane.path.length() - me.s - half_l;
            if d_line < 60.0 {
                let j = &net.junctions[jid];
                let signal_ok = match &j.control {
                    Control::Lights(_) => match net.light_for(me.lane, ctx.t) {
                        Some(LightState::Green) => true,
                        Some(LightState::Yellow) => {
                            me.committed
                                || d_line < v * v / (2.0 * NPC_COMFORT_DECEL) && d_line < v * 2.0
                        }
                        _ => me.committed,
                    },
                    Control::Stop => me.stopped_at.is_some_and(|t0| {
                        ctx.t - t0 >= 1.0
                            && ctx.junctions.first_in_line(net, jid, next, me.state.id, t0)
                    }),
                };
                let clear = ctx.junctions.clear_for(net, jid, next, me.state.id);
                // Room on the exit lane for the whole vehicle.
                let out = net.lanes[next].successors.first().copied();
                let room = out.is_none_or(|o| {
                    let first = ctx
                        .by_lane
                        .get(o)
                        .and_then(|l| l.first())
                        .map(|&k| ctx.npcs[k].s - 0.5 * ctx.npcs[k].state.length);
                    first.is_none_or(|s| s > me.state.length + 3.0) && {
                        let op = &net.lanes[o].path;
                        let probe: Vec<(P2, P2)> = (0..=((me.state.length + 3.0) as usize))
                            .map(|k| (op.point_at(k as f64), P2::from_angle(op.yaw_at(k as f64))))
                            .collect();
                        corridor_hit(&probe, ctx.ego, hw, 0.0).is_none()
                    }
                });
                may_enter = me.committed || (signal_ok && clear && room);
                // Latch the decision once inside the comfortable stopping distance, so that a
                // light turning yellow does not make the vehicle brake hard on the line.
                may_enter = may_enter && d_line < (v * v / (2.0 * NPC_COMFORT_DECEL)).max(2.0)
                    || me.committed;
                if !may_enter && signal_ok && clear && room {
                    // Allowed but not yet close: keep driving, decide again next tick.
                    return (accel.clamp(-NPC_MAX_BRAKE, me.idm.accel), false);
                }
                if !may_enter {
                    follow((d_line - 1.0 + me.idm.min_gap).max(0.05), 0.0, &mut accel);
                }
            }
        }
    }
    (accel.clamp(-NPC_MAX_BRAKE, me.idm.accel), may_enter)
}
