//! The privileged rule-based expert, after PDM-Lite (DriveLM-CARLA's data collector):
//! a dense route, IDM target speeds against every leading actor (vehicles, two-wheelers,
//! pedestrians, lights, stop signs, static objects) with PDM-Lite's parameters, then the
//! ego's 2 s forecast at that speed checked with oriented boxes against the forecasts of
//! the other actors, a lateral PID along the route and a speed controller.
//!
//! Additions to PDM-Lite, for a world without CARLA's maps: speed limits and curves ahead
//! enter the desired speed through a comfortable braking profile; a yellow light the ego
//! cannot stop for at 5 m/s^2 is driven through; after a stop sign is cleared, the ego
//! yields to conflicting traffic that is in the junction or arrived first.

pub mod lateral;
pub mod longitudinal;

pub use lateral::{lookahead, LateralPid};

use super::actor::{ActorClass, ActorState, Controls};
use super::ego::{Ego, EGO_LENGTH, EGO_REAR_TO_CENTER, EGO_WIDTH};
use super::forecast::{forecast_vehicle, forecast_walker, FORECAST_HZ, FORECAST_STEPS};
use super::geometry::{wrap_angle, WorldBox};
use super::idm::{idm_target_speed, IdmParams};
use super::network::{Control, LightState};
use super::referee::{STOP_SPEED, STOP_ZONE};
use super::route::{Route, RouteJunction};
use super::world::{World, DT};

/// Ratio of desired speed to the speed limit (`ratio_target_speed_limit`).
pub const TARGET_SPEED_RATIO: f64 = 0.72;
/// Speed cap, m/s (72 km/h).
pub const MAX_SPEED: f64 = 72.0 / 3.6;
/// Speed cap when a junction is within 30 m, m/s (`max_speed_in_junction`, 64 km/h).
pub const MAX_JUNCTION_SPEED: f64 = 64.0 / 3.6;
/// Lateral acceleration accepted in curves, m/s^2 (our addition).
pub const LATERAL_ACCEL: f64 = 3.0;
/// Deceleration of the speed profile towards lower limits and curves, m/s^2 (our addition).
pub const PROFILE_DECEL: f64 = 2.5;
/// Largest deceleration accepted to stop for a yellow light, m/s^2 (our addition).
pub const YELLOW_STOP_DECEL: f64 = 5.0;

/// IDM parameters of one leader type (`config.py` of DriveLM-CARLA's PDM-Lite).
fn idm(v: f64, min_gap: f64, headway: f64) -> IdmParams {
    IdmParams {
        accel: 24.0,
        // `b` from measured braking: 8.7 at low speed, 3.72 above 6.02 m/s.
        decel: if v <= 6.02 { 8.7 } else { 3.72 },
        min_gap,
        headway,
        delta: 4.0,
    }
}

/// What slowed the ego down most.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Cause {
    /// A leading vehicle or two-wheeler.
    LeadingVehicle,
    /// A vehicle whose forecast crosses the ego's.
    CrossingVehicle,
    /// A pedestrian.
    Pedestrian,
    /// A red or yellow light.
    TrafficLight,
    /// A stop sign not yet cleared.
    StopSign,
    /// Yielding at an all-way stop.
    RightOfWay,
    /// A static object.
    StaticObject,
    /// A curve or lower speed limit ahead.
    RoadAhead,
}

/// The expert's decision of one step.
#[derive(Clone, Debug, Default)]
pub struct Decision {
    /// Target speed, m/s.
    pub target_speed: f64,
    /// Desired speed before any actor (limits, curves), m/s.
    pub initial_target: f64,
    /// A vehicle forecast collides with the ego's.
    pub vehicle_hazard: bool,
    /// A red or yellow light limits the speed.
    pub light_hazard: bool,
    /// A pedestrian limits the speed.
    pub walker_hazard: bool,
    /// An uncleared stop sign limits the speed.
    pub stop_sign_hazard: bool,
    /// The light the ego approaches (within 45 m) and its state.
    pub light: Option<LightState>,
    /// Distance from the ego's front to that light's stop line.
    pub light_distance: f64,
    /// Distance from the ego's front to the next stop sign's stop line (within 40 m).
    pub stop_sign_distance: Option<f64>,
    /// The stop sign ahead has been cleared.
    pub stop_sign_cleared: bool,
    /// What limited the speed most, with the object's id (0 for non-actors) and distance.
    pub reduced_by: Option<(Cause, u32, f64)>,
    /// Leading vehicles (by id).
    pub leading: Vec<u32>,
    /// The route changes lanes nearby.
    pub near_lane_change: bool,
    /// Controls applied.
    pub controls: Controls,
}

/// The expert's state across steps.
#[derive(Clone, Debug, Default)]
pub struct Expert {
    pid: LateralPid,
    stop_ticks: u32,
    stop_cleared_for: Option<usize>,
    yellow_go_for: Option<usize>,
}

struct Limiter {
    target: f64,
    cause: Option<(Cause, u32, f64)>,
}

impl Limiter {
    fn offer(&mut self, target: f64, cause: Cause, id: u32, dist: f64) {
        if target < self.target {
            self.target = target;
            self.cause = Some((cause, id, dist));
        }
    }
}

/// The ego's place on its route in one step, and the speed it wants there.
struct Step<'w> {
    world: &'w World,
    /// Ego speed, m/s.
    v: f64,
    /// Route arc length of the rear axle, the centre and the front.
    s_rear: f64,
    s_c: f64,
    s_front: f64,
    /// Desired speed before any actor (limits, junction cap, curves, route end), m/s.
    initial: f64,
    /// The route changes lanes nearby.
    near_lc: bool,
}

/// How far ahead (m) the speed profile reads the route, and the stride of its samples
/// (route points are 0.25 m apart: every metre).
const PROFILE_HORIZON: f64 = 80.0;
const ROUTE_STRIDE: usize = 4;
/// Within this distance (m) of a junction the junction speed cap holds.
const JUNCTION_CAP_RANGE: f64 = 30.0;
/// The ego stops this far (m) before the end of its route.
const ROUTE_END_MARGIN: f64 = 3.0;
/// Range (m) of the leading / trailing vehicle search along the route.
const LEADER_RANGE: f64 = 80.0;
/// A light is reported within this distance (m) of its stop line (DriveLM-CARLA's 45 m).
const LIGHT_RANGE: f64 = 45.0;
/// A stop sign is reported and brakes within this distance (m) (DriveLM-CARLA's 40 m).
const STOP_SIGN_RANGE: f64 = 40.0;

impl<'w> Step<'w> {
    fn new(world: &'w World) -> Step<'w> {
        let v = world.ego.speed;
        let s_rear = world.ego_s;
        let s_c = s_rear + EGO_REAR_TO_CENTER;
        let s_front = s_c + 0.5 * EGO_LENGTH;
        Step {
            world,
            v,
            s_rear,
            s_c,
            s_front,
            initial: desired_speed(&world.route, s_c),
            near_lc: near_lane_change(&world.route, s_c, v),
        }
    }

    /// The desired speed as IDM's `v0` (never zero).
    fn idm_v0(&self) -> f64 {
        self.initial.max(0.1)
    }

    /// The vehicles within range, the leading ones on the route ahead (id, route arc
    /// length) and the trailing ones behind (ids).
    #[allow(clippy::type_complexity)]
    fn leaders_and_trailers(&self) -> (Vec<&'w ActorState>, Vec<(u32, f64)>, Vec<u32>) {
        let world = self.world;
        let route = &world.route;
        let pts = route.path.points();
        let arc = route.path.arc();
        let vehicles: Vec<&ActorState> = world
            .npcs
            .iter()
            .map(|n| &n.state)
            .chain(world.parked.iter())
            .filter(|a| a.pose.pos.dist(world.ego.center()) < LEADER_RANGE)
            .collect();
        let mut leading = Vec::new();
        let mut trailing = Vec::new();
        for a in &vehicles {
            // Nearest route point ahead (1 m steps over 80 m) and behind.
            let (mut best, mut best_s, mut best_yaw) = (f64::INFINITY, 0.0, 0.0);
            let lo = route.index_at((self.s_c - LEADER_RANGE).max(0.0));
            let hi = route.index_at(self.s_c + LEADER_RANGE);
            let mut i = lo;
            while i <= hi {
                let dd = pts[i].dist(a.pose.pos);
                if dd < best {
                    best = dd;
                    best_s = arc[i];
                    best_yaw = route.path.yaws()[i];
                }
                i += ROUTE_STRIDE;
            }
            let yaw_diff = wrap_angle(a.pose.yaw - best_yaw).abs().to_degrees();
            if best_s >= self.s_c && best < 2.5 && yaw_diff < 35.0 {
                leading.push((a.id, best_s));
            } else if best_s < self.s_c {
                let lat = if self.near_lc { 6.0 } else { 3.0 };
                if best < lat && yaw_diff < 30.0 {
                    trailing.push(a.id);
                }
            }
        }
        (vehicles, leading, trailing)
    }

    /// IDM behind each leading vehicle.
    fn follow_leaders(&self, vehicles: &[&ActorState], leading: &[(u32, f64)], lim: &mut Limiter) {
        let v = self.v;
        for (id, rs) in leading {
            if let Some(a) = vehicles.iter().find(|a| a.id == *id) {
                let gap = (rs - self.s_c) - a.length;
                let t = idm_target_speed(&idm(v, 4.0, 0.25), v, self.idm_v0(), gap, a.speed, DT);
                lim.offer(t, Cause::LeadingVehicle, *id, rs - self.s_c);
            }
        }
    }

    /// Static objects in the route corridor ahead.
    fn static_objects(&self, lim: &mut Limiter) {
        let world = self.world;
        let route = &world.route;
        let s_c = self.s_c;
        let v = self.v;
        for o in &world.statics {
            if o.pose.pos.dist(world.ego.center()) > 45.0 {
                continue;
            }
            let (os, lat) = route
                .path
                .project(o.pose.pos, s_c, (s_c + 40.0).min(route.length()));
            if os > s_c && lat.abs() < 0.5 * EGO_WIDTH + 0.5 * o.width.max(o.length) + 0.3 {
                let t = idm_target_speed(
                    &idm(v, 2.0, 0.1),
                    v,
                    self.idm_v0(),
                    (os - s_c) - 0.5 * EGO_LENGTH,
                    0.0,
                    DT,
                );
                lim.offer(t, Cause::StaticObject, o.id, os - self.s_front);
            }
        }
    }
}

/// The desired speed at route arc length `s_c`: limits, the junction cap and curves ahead
/// on a braking profile, and a stop at the end of the route.
fn desired_speed(route: &Route, s_c: f64) -> f64 {
    let mut initial = MAX_SPEED;
    let pts = route.path.points();
    let arc = route.path.arc();
    let kap = route.path.curvatures();
    let mut i = route.index_at(s_c);
    while i < pts.len() && arc[i] - s_c <= PROFILE_HORIZON {
        let k = (arc[i] - s_c).max(0.0);
        let p = &route.points[i];
        let mut vmax = (p.speed_limit * TARGET_SPEED_RATIO).min(MAX_SPEED);
        let curv = kap[i].abs();
        if curv > 1e-4 {
            vmax = vmax.min((LATERAL_ACCEL / curv).sqrt());
        }
        if k <= JUNCTION_CAP_RANGE && p.junction.is_some() {
            vmax = vmax.min(MAX_JUNCTION_SPEED);
        }
        initial = initial.min((vmax * vmax + 2.0 * PROFILE_DECEL * k).sqrt());
        i += ROUTE_STRIDE;
    }
    let to_end = route.length() - s_c;
    initial.min((2.0 * PROFILE_DECEL * (to_end - ROUTE_END_MARGIN).max(0.0)).sqrt())
}

/// Whether the route changes lanes from 15 m behind to a speed-dependent distance ahead
/// (the braking distance at `v` plus 10 m, at least 20 m).
fn near_lane_change(route: &Route, s_c: f64, v: f64) -> bool {
    let bd = ((v * 3.6) / 10.0).powi(2) / 2.0 + 10.0;
    let lo = route.index_at((s_c - 15.0).max(0.0));
    let hi = route.index_at(s_c + bd.max(20.0));
    route.points[lo..=hi.max(lo)].iter().any(|p| p.lane_change)
}

/// At an all-way stop: a conflicting vehicle in the junction, or one waiting that arrived
/// before the ego.
fn right_of_way_blocker(world: &World, rj: &RouteJunction) -> Option<u32> {
    let jt = world.junction_traffic();
    let arrival = world.ego_stop_arrival.map(|x| x.1).unwrap_or(world.t);
    let j = &world.net.junctions[rj.junction];
    jt.occupied
        .iter()
        .find(|(jj, c, id, _)| *jj == rj.junction && *id != 0 && j.conflict(*c, rj.connector))
        .map(|x| x.2)
        .or_else(|| {
            jt.waiting
                .iter()
                .find(|(jj, c, id, t)| {
                    *jj == rj.junction
                        && *id != 0
                        && j.conflict(*c, rj.connector)
                        && (*t, *id) < (arrival, 0)
                })
                .map(|x| x.2)
        })
}

impl Expert {
    /// A new expert.
    pub fn new() -> Expert {
        Expert::default()
    }

    /// Decides the ego's controls for the current state of `world`: the desired speed,
    /// then each kind of leader lowers the target through [`Limiter`] (leading vehicles,
    /// the junction's light or stop sign, static objects, forecast conflicts), then the
    /// pedals and the steering.
    pub fn decide(&mut self, world: &World) -> Decision {
        let mut d = Decision::default();
        let st = Step::new(world);
        d.initial_target = st.initial;
        let free = idm_target_speed(&idm(st.v, 0.0, 0.0), st.v, st.idm_v0(), 1e9, 0.0, DT);
        let mut lim = Limiter {
            // The free-road IDM speed, never above the desired speed.
            target: free.min(st.initial),
            cause: None,
        };
        if st.initial < MAX_SPEED * 0.999 && st.initial < st.v {
            lim.cause = Some((Cause::RoadAhead, 0, 0.0));
        }
        d.near_lane_change = st.near_lc;
        let (vehicles, leading, trailing) = st.leaders_and_trailers();
        if !st.near_lc {
            st.follow_leaders(&vehicles, &leading, &mut lim);
        }
        d.leading = leading.iter().map(|l| l.0).collect();
        self.junction_control(&st, &mut d, &mut lim);
        st.static_objects(&mut lim);
        self.forecast_conflicts(&st, &trailing, &mut d, &mut lim);
        d.target_speed = lim.target;
        d.reduced_by = if lim.target < st.v - 0.05 || lim.target < 0.05 {
            lim.cause
        } else {
            None
        };
        let ego = &world.ego;
        let steer = self.pid.step(&world.route, ego.rear, st.s_rear, st.v);
        let (throttle, brake) = longitudinal::pedals(st.v, d.target_speed, d.vehicle_hazard);
        d.controls = Controls {
            steer,
            throttle,
            brake,
            accel: Ego::pedal_accel(throttle, brake, st.v),
        };
        d
    }

    /// The next junction's light or stop sign, and the right of way at an all-way stop.
    fn junction_control(&mut self, st: &Step, d: &mut Decision, lim: &mut Limiter) {
        let world = st.world;
        let route = &world.route;
        let Some((jk, rj)) = route
            .junctions
            .iter()
            .enumerate()
            .find(|(_, rj)| rj.stop_s > st.s_front - 0.3)
        else {
            return;
        };
        let dist_line = rj.stop_s - st.s_front;
        let v = st.v;
        match &world.net.junctions[rj.junction].control {
            Control::Lights(plan) => {
                let arm = world
                    .net
                    .arrival_arm(rj.from_lane)
                    .map(|x| x.1)
                    .unwrap_or(0);
                let state = plan.state(arm, world.t);
                if dist_line < LIGHT_RANGE {
                    d.light = Some(state);
                    d.light_distance = dist_line;
                }
                if state == LightState::Green {
                    self.yellow_go_for = None;
                } else if state == LightState::Yellow
                    && self.yellow_go_for != Some(jk)
                    && v * v / (2.0 * YELLOW_STOP_DECEL) > dist_line
                {
                    self.yellow_go_for = Some(jk);
                }
                let go = state == LightState::Green || self.yellow_go_for == Some(jk);
                if !go {
                    let t = idm_target_speed(
                        &idm(v, 6.0, 0.1),
                        v,
                        st.idm_v0(),
                        rj.stop_s - st.s_c,
                        0.0,
                        DT,
                    );
                    if t < lim.target {
                        d.light_hazard = true;
                    }
                    lim.offer(t, Cause::TrafficLight, 0, dist_line);
                }
            }
            Control::Stop => {
                if dist_line < STOP_SIGN_RANGE {
                    d.stop_sign_distance = Some(dist_line);
                }
                let trigger = rj.stop_s - 1.5 - st.s_c;
                self.count_stop_ticks(jk, trigger, v, dist_line);
                let cleared = self.stop_cleared_for == Some(jk);
                d.stop_sign_cleared = cleared;
                if !cleared {
                    let t = idm_target_speed(&idm(v, 2.0, 0.1), v, st.idm_v0(), trigger, 0.0, DT);
                    if t < lim.target && dist_line < STOP_SIGN_RANGE {
                        d.stop_sign_hazard = true;
                    }
                    lim.offer(t, Cause::StopSign, 0, dist_line);
                } else if dist_line < 3.5 {
                    if let Some(id) = right_of_way_blocker(world, rj) {
                        lim.offer(0.0, Cause::RightOfWay, id, dist_line);
                        d.vehicle_hazard = true;
                    }
                }
            }
        }
    }

    /// Counts the steps the ego stands at stop sign `jk`; after 25 (1.25 s) it is cleared.
    /// Standing counts where the referee counts a stop (its speed and zone): a driver that
    /// stopped legally but a little short of where the expert itself stops (the stack in
    /// closed loop) is not asked to stop again.
    fn count_stop_ticks(&mut self, jk: usize, trigger: f64, v: f64, dist_line: f64) {
        if trigger > 10.0 && self.stop_cleared_for != Some(jk) {
            self.stop_ticks = 0;
        } else if self.stop_cleared_for != Some(jk) {
            if v < STOP_SPEED && dist_line < STOP_ZONE {
                self.stop_ticks += 1;
                if self.stop_ticks > 25 {
                    self.stop_cleared_for = Some(jk);
                }
            } else {
                self.stop_ticks = 0;
            }
        }
    }

    /// The ego's forecast at the target speed against everyone's forecast (leaders and
    /// trailers excepted away from lane changes): a hit lowers the target.
    fn forecast_conflicts(&self, st: &Step, trailing: &[u32], d: &mut Decision, lim: &mut Limiter) {
        let world = st.world;
        let v = st.v;
        let ego_boxes = self.forecast_ego(world, lim.target);
        let origin = world.ego.center();
        for a in world.others() {
            if a.pose.pos.dist(origin) > 50.0 || a.class.is_static() {
                continue;
            }
            if !st.near_lc && (d.leading.contains(&a.id) || trailing.contains(&a.id)) {
                continue;
            }
            let boxes = if a.class == ActorClass::Pedestrian {
                forecast_walker(a)
            } else {
                forecast_vehicle(a, st.near_lc)
            };
            let hit = ego_boxes.iter().zip(&boxes).any(|(e, o)| {
                match (e.to_core(origin), o.to_core(origin)) {
                    (Some(e), Some(o)) => e.intersects(&o),
                    _ => false,
                }
            });
            if !hit {
                continue;
            }
            let c2c = a.pose.pos.dist(origin);
            match a.class {
                ActorClass::Pedestrian => {
                    let t = idm_target_speed(
                        &idm(v, 4.0, 0.1),
                        v,
                        st.idm_v0(),
                        c2c - (0.5 + 0.5 * EGO_LENGTH),
                        0.0,
                        DT,
                    );
                    d.walker_hazard = true;
                    lim.offer(t, Cause::Pedestrian, a.id, c2c);
                }
                c if c.is_two_wheeler() => {
                    let t = idm_target_speed(
                        &idm(v, 4.0, 0.25),
                        v,
                        st.idm_v0(),
                        c2c - a.length,
                        a.speed,
                        DT,
                    );
                    lim.offer(t, Cause::CrossingVehicle, a.id, c2c);
                }
                _ => {
                    d.vehicle_hazard = true;
                    lim.offer(0.0, Cause::CrossingVehicle, a.id, c2c);
                }
            }
        }
    }

    /// The ego's boxes over the forecast horizon when it follows the route at `target`.
    fn forecast_ego(&self, world: &World, target: f64) -> Vec<WorldBox> {
        let mut ego: Ego = world.ego;
        let mut pid = self.pid.clone();
        let mut s = world.ego_s;
        let inflate = if world.ego.speed >= 5.0 {
            (1.3, 1.2)
        } else {
            (1.0, 1.0)
        };
        let dt = 1.0 / FORECAST_HZ as f64;
        let mut out = Vec::with_capacity(FORECAST_STEPS);
        for _ in 0..FORECAST_STEPS {
            let steer = pid.step(&world.route, ego.rear, s, ego.speed);
            let (thr, brk) = longitudinal::pedals(ego.speed, target.max(0.0), false);
            ego.step(steer, thr, brk, dt);
            s = world
                .route
                .path
                .project(ego.rear.pos, (s - 1.0).max(0.0), s + 3.0)
                .0;
            out.push(WorldBox {
                center: ego.center(),
                yaw: ego.rear.yaw,
                length: EGO_LENGTH * inflate.0,
                width: EGO_WIDTH * inflate.1,
            });
        }
        out
    }
}
