//! The guard around the model: is the output's behaviour the commanded one, does it collide
//! with the agents' forecasts, and if it does, a safe replacement: comfortable braking
//! along the planned path (then harder braking if that still collides).

use super::request::{AgentClass, MotionRequest, MAX_AGENTS};
use crate::behavior::{Behavior, BehaviorThresholds};
use crate::collision::{
    check_collisions, first_collision, AgentForecast, Collision, EgoFootprint, OrientedBox,
};
use crate::geom::Vec2;
use crate::trajectory::{Trajectory, HORIZON, STEP_SECONDS};

/// What the guard found and did (bit set).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GuardFlags(pub u8);

impl GuardFlags {
    /// The output's speed bin differs from the commanded one.
    pub const SPEED_MISMATCH: u8 = 1;
    /// The output's steering bin differs from the commanded one.
    pub const STEER_MISMATCH: u8 = 2;
    /// The model's trajectory collides with an agent's forecast.
    pub const COLLISION_PREDICTED: u8 = 4;
    /// The trajectory returned is the braking fallback.
    pub const FALLBACK: u8 = 8;
    /// Even the hardest braking fallback collides (it is returned anyway: it is the least
    /// harmful plan available).
    pub const FALLBACK_COLLIDES: u8 = 16;
    /// The trajectory returned is held short of the request's stop line.
    pub const STOP_LINE: u8 = 32;

    /// Whether a flag is set.
    pub fn has(&self, flag: u8) -> bool {
        self.0 & flag != 0
    }

    /// Whether the guard replaced the model's trajectory.
    pub fn intervened(&self) -> bool {
        self.has(Self::FALLBACK | Self::STOP_LINE)
    }

    /// Whether the trajectory returned is one to brake along (the fallback, or held short
    /// of a stop line): its waypoints are where the ego must not yet be, not a trend to fit.
    pub fn braking(&self) -> bool {
        self.has(Self::FALLBACK | Self::STOP_LINE)
    }

    /// Whether the behaviour differs from the commanded one in either bin.
    pub fn behavior_mismatch(&self) -> bool {
        self.0 & (Self::SPEED_MISMATCH | Self::STEER_MISMATCH) != 0
    }
}

/// The guard's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GuardConfig {
    /// Deceleration of the hard fallback, m/s^2.
    pub hard_decel: f32,
    /// Deceleration a leading agent is assumed able to brake with, m/s^2: the guard checks
    /// the plan against that too, not only against constant velocity (0: constant velocity
    /// only).
    pub lead_decel: f32,
    /// Agents behind the ego within this lateral distance are followers, m: braking cannot
    /// avoid them, so they never trigger the fallback.
    pub follower_lateral: f32,
    /// Clearance the guard keeps to pedestrians and cyclists on every side, metres: their
    /// forecast boxes are grown by it (and along their motion by the distance one step
    /// covers, so that a walker cannot slip between two checked instants).
    pub vru_margin: f32,
    /// Clearance the guard keeps to vehicles crossing the ego's path (moving faster than
    /// `crossing_speed` and more across the ego's heading than along it), metres: their
    /// forecast boxes are grown by it and swept along their motion by one step, as for
    /// pedestrians (0: none).
    pub crossing_margin: f32,
    /// A vehicle slower than this across the ego's path is not treated as crossing, m/s.
    pub crossing_speed: f32,
    /// How far short of a stop line the plan is held, metres.
    pub stop_margin: f32,
    /// A stop line that needs harder braking than this is driven through, m/s^2.
    pub stop_decel: f32,
    /// Behaviour bin thresholds.
    pub thresholds: BehaviorThresholds,
}

impl Default for GuardConfig {
    fn default() -> Self {
        GuardConfig {
            // 8 m/s^2 is near the tyre limit (the PDM-Lite expert brakes at up to 8.7 m/s^2
            // at low speed).
            hard_decel: 8.0,
            // Off by default: the forecasts already carry each agent's measured acceleration,
            // and assuming every leader might brake at 3 m/s^2 made the guard take over on
            // about 30 % of the validation frames (the model's plans keep ordinary, not
            // worst-case, gaps), costing more behaviour consistency than collisions it saved.
            lead_decel: 0.0,
            // About a lane and a half: the own lane and its markings.
            follower_lateral: 3.0,
            // A metre: about a walking step, so that the fallback stops short of a crossing
            // pedestrian rather than at its box (closed loop on the `ped` routes, the
            // gentlest braking that merely missed each checked instant ran into walkers).
            vru_margin: 1.0,
            // Half a metre, swept by the step: a crossing car covers 3 m between two
            // checked instants at 6 m/s, and the controller follows a plan's trend rather
            // than its every waypoint (closed loop, the ego ran half a metre ahead of a plan
            // that cleared a crossing car's side by 0.1 m at one instant and its tail by
            // 0.35 m at the next, and hit it between the two).
            crossing_margin: 0.5,
            // Walking pace: a car creeping over its stop line is not yet crossing.
            crossing_speed: 1.0,
            // Half a metre: well inside the 4 m zone in which the referee looks for the
            // stop (and the simulator counts the ego as arrived).
            stop_margin: 0.5,
            // The expert's rule for a yellow light it cannot stop for comfortably
            // (PDM-Lite's; `sim::expert::YELLOW_STOP_DECEL`): braking harder than this for
            // a line seen too late risks more than the infraction.
            stop_decel: 5.0,
            thresholds: BehaviorThresholds::DRIVELM,
        }
    }
}

/// The guard's verdict.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct GuardOutcome {
    /// The trajectory to drive.
    pub trajectory: Trajectory<HORIZON>,
    /// What happened.
    pub flags: GuardFlags,
    /// The model trajectory's first predicted collision, if any; its `agent` indexes the
    /// request's agents.
    pub collision: Option<Collision>,
}

/// The forecasts the guard checks, each with the index of its agent in the request.
struct Forecasts {
    boxes: heapless::Vec<AgentForecast<HORIZON>, { 2 * MAX_AGENTS }>,
    agent: heapless::Vec<usize, { 2 * MAX_AGENTS }>,
}

impl Forecasts {
    fn push(&mut self, f: AgentForecast<HORIZON>, agent: usize) {
        // Both have room for two forecasts per agent, the most `forecasts` makes.
        if self.boxes.push(f).is_ok() && self.agent.push(agent).is_err() {
            self.boxes.pop();
        }
    }
}

/// Point at arc length `s` along the polyline origin -> `path` points, continuing straight
/// past its end (along its last direction) when `s` exceeds its length.
fn along(path: &Trajectory<HORIZON>, s: f32) -> Vec2 {
    let mut prev = Vec2::ZERO;
    let mut dir = Vec2::FORWARD;
    let mut left = s;
    for p in path.points() {
        let seg = *p - prev;
        let len = seg.length();
        if let Some(u) = seg.normalized(1e-3) {
            dir = u;
        }
        if left <= len {
            return prev + dir * left;
        }
        left -= len;
        prev = *p;
    }
    prev + dir * left
}

fn from_points(pts: [Vec2; HORIZON], fallback: &Trajectory<HORIZON>) -> Trajectory<HORIZON> {
    // Points lie on or beyond a validated path by at most v0 x 3 s: always in range.
    Trajectory::new(pts).unwrap_or(*fallback)
}

/// Sampling step of the capped fallback, metres: shorter than any ego footprint.
const SCAN_STEP_M: f32 = 2.0;

/// Cumulative arc length of the path at each waypoint.
fn arc_lengths(path: &Trajectory<HORIZON>) -> [f32; HORIZON] {
    let mut out = [0.0f32; HORIZON];
    let mut arc = 0.0f32;
    let mut prev = Vec2::ZERO;
    for (o, q) in out.iter_mut().zip(path.points()) {
        arc += (*q - prev).length();
        prev = *q;
        *o = arc;
    }
    out
}

/// Whether the ego box at waypoint `step` of `pts` (the footprint the collision check puts
/// there, [`EgoFootprint::boxes`]) is clear of every forecast at that step.
fn step_clear(
    footprint: &EgoFootprint,
    pts: [Vec2; HORIZON],
    step: usize,
    fc: &[AgentForecast<HORIZON>],
) -> bool {
    let Ok(t) = Trajectory::new(pts) else {
        return false;
    };
    let Ok(boxes) = footprint.boxes(&t) else {
        return false;
    };
    boxes.get(step).is_some_and(|b| {
        fc.iter()
            .all(|a| a.boxes.get(step).is_none_or(|o| !b.intersects(o)))
    })
}

/// The model's path with the distance travelled capped step by step so that the ego box
/// stays clear of every forecast box: as far as the model planned where that is free,
/// never backwards, never stopping harder than `hard_decel` allows from `v0`. Returns the
/// trajectory and whether every step is clear.
///
/// Clearance is judged with the collision check's own footprint (headings from the
/// neighbouring waypoints), so a plan called clear here is clear for the check too: each
/// step is searched with the waypoints after it held (the car stops there), and the
/// finished plan is verified; where a later waypoint turned an earlier footprint into a
/// collision, the plan stops at the waypoint before instead.
fn capped(
    cfg: &GuardConfig,
    footprint: &EgoFootprint,
    path: &Trajectory<HORIZON>,
    v0: f32,
    fc: &[AgentForecast<HORIZON>],
) -> (Trajectory<HORIZON>, bool) {
    let arcs = arc_lengths(path);
    let stop = v0 / cfg.hard_decel.max(1e-3);
    let mut least_at = [0.0f32; HORIZON];
    let mut arc = [0.0f32; HORIZON];
    let mut pts = [Vec2::ZERO; HORIZON];
    let mut prev = 0.0f32;
    for i in 0..HORIZON {
        let want = arcs.get(i).copied().unwrap_or(prev);
        let held = |s: f32| {
            let mut cand = pts;
            let q = along(path, s);
            for p in cand.iter_mut().skip(i) {
                *p = q;
            }
            cand
        };
        let free = |s: f32| step_clear(footprint, held(s), i, fc);
        let t = ((i as f32 + 1.0) * STEP_SECONDS).min(stop);
        // The least distance physics allows, and never back along the path.
        let least = prev.max((v0 * t - 0.5 * cfg.hard_decel * t * t).max(0.0));
        let most = want.max(least);
        // The first blocked distance from `least` on: sampled every 2 m (less than the ego's
        // length, so no box can slip between two samples), then bisected to millimetres.
        let s = if !free(least) {
            least
        } else {
            let mut lo = least;
            let mut blocked = None;
            while lo < most {
                let next = (lo + SCAN_STEP_M).min(most);
                if free(next) {
                    lo = next;
                } else {
                    blocked = Some(next);
                    break;
                }
            }
            if let Some(mut hi) = blocked {
                for _ in 0..12 {
                    let mid = 0.5 * (lo + hi);
                    if free(mid) {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
            }
            lo
        };
        if let (Some(p), Some(a), Some(l)) = (pts.get_mut(i), arc.get_mut(i), least_at.get_mut(i)) {
            *p = along(path, s);
            *a = s;
            *l = least;
        }
        prev = s;
    }
    for _ in 0..HORIZON {
        let t = from_points(pts, path);
        let step = match first_collision(&t, footprint, fc) {
            Ok(None) => return (t, true),
            Ok(Some(c)) => c.step,
            Err(_) => return (t, false),
        };
        // Stop at the waypoint before the collision, as far as braking allows.
        let hold = step
            .checked_sub(1)
            .and_then(|k| arc.get(k))
            .copied()
            .unwrap_or(0.0);
        let mut changed = false;
        for j in step..HORIZON {
            let s = hold.max(least_at.get(j).copied().unwrap_or(hold));
            if let (Some(a), Some(p)) = (arc.get_mut(j), pts.get_mut(j)) {
                if s < *a {
                    *a = s;
                    *p = along(path, s);
                    changed = true;
                }
            }
        }
        if !changed {
            return (t, false);
        }
    }
    let t = from_points(pts, path);
    let clear = matches!(first_collision(&t, footprint, fc), Ok(None));
    (t, clear)
}

/// Braking from `speed` (m/s) at `decel` (m/s^2) to a stop along `path` (straight ahead
/// when there is none): what a host drives when the module's plan did not come in time
/// (the last plan it had is the path to keep to).
pub fn braking(path: Option<&Trajectory<HORIZON>>, speed: f32, decel: f32) -> Trajectory<HORIZON> {
    let v0 = speed.max(0.0);
    let a = decel.max(1e-3);
    let stop = v0 / a;
    let mut pts = [Vec2::ZERO; HORIZON];
    for (i, p) in pts.iter_mut().enumerate() {
        let t = ((i + 1) as f32 * STEP_SECONDS).min(stop);
        let s = v0 * t - 0.5 * a * t * t;
        *p = match path {
            Some(path) => along(path, s),
            None => Vec2::FORWARD * s,
        };
    }
    // A speed too large for the coordinate range leaves the ego where it is.
    Trajectory::new(pts).unwrap_or(Trajectory::from_valid_points([Vec2::ZERO; HORIZON]))
}

/// The speed the ego has now: the request's, else the model's first step.
fn current_speed(req: &MotionRequest, model: &Trajectory<HORIZON>) -> f32 {
    req.ego_speed.unwrap_or_else(|| {
        model
            .points()
            .first()
            .map_or(0.0, |p| p.length() / STEP_SECONDS)
    })
}

/// Forecasts the guard checks against: constant velocity for every agent except
/// followers (braking cannot avoid them), grown by a clearance for pedestrians, cyclists
/// and vehicles crossing the ego's path; and for agents ahead in the ego's corridor moving
/// its way also braking at `lead_decel` (a leader that slows down is the usual surprise).
fn forecasts(cfg: &GuardConfig, req: &MotionRequest) -> Forecasts {
    let mut out = Forecasts {
        boxes: heapless::Vec::new(),
        agent: heapless::Vec::new(),
    };
    for (index, a) in req.agents.iter().enumerate() {
        let c = a.current.center();
        if c.y < 0.0 && c.x.abs() < cfg.follower_lateral {
            continue;
        }
        let speed = a.velocity.length();
        if let Ok(f) = a.forecast() {
            let vulnerable = matches!(a.class, AgentClass::Pedestrian | AgentClass::Cyclist);
            let crossing = !vulnerable
                && speed > cfg.crossing_speed
                && a.velocity.x.abs() > a.velocity.y.abs();
            let margin = if vulnerable {
                cfg.vru_margin
            } else if crossing {
                cfg.crossing_margin
            } else {
                0.0
            };
            if margin > 0.0 {
                out.push(kept_clear(&f, margin, speed * STEP_SECONDS), index);
            } else {
                out.push(f, index);
            }
        }
        let leader = cfg.lead_decel > 0.0
            && c.y > 0.0
            && c.x.abs() < cfg.follower_lateral
            && a.velocity.y > 0.5;
        if leader {
            if let Some(dir) = a.velocity.normalized(1e-3) {
                let stop = speed / cfg.lead_decel.max(1e-3);
                let mut boxes = [a.current; HORIZON];
                for (i, b) in boxes.iter_mut().enumerate() {
                    let t = ((i as f32 + 1.0) * STEP_SECONDS).min(stop);
                    let s = speed * t - 0.5 * cfg.lead_decel * t * t;
                    if let Ok(m) = a.current.moved_to(c + dir * s) {
                        *b = m;
                    }
                }
                out.push(AgentForecast { boxes }, index);
            }
        }
    }
    out
}

/// A forecast with every box grown by `margin` on each side and by `swept` along its
/// length (the box stays centred where the forecast puts it).
fn kept_clear(f: &AgentForecast<HORIZON>, margin: f32, swept: f32) -> AgentForecast<HORIZON> {
    let mut boxes = f.boxes;
    for b in boxes.iter_mut() {
        let length = 2.0 * (b.half_length() + margin) + swept;
        let width = 2.0 * (b.half_width() + margin);
        if let Ok(grown) = OrientedBox::new(b.center(), b.heading(), length, width) {
            *b = grown;
        }
    }
    AgentForecast { boxes }
}

/// The plan held short of the request's stop line: each waypoint's distance along the path
/// capped at the line less `stop_margin` (a plan followed as a bound then stands there).
/// `None` when the plan already stands before it, there is no line, or stopping for it
/// needs more than `stop_decel`.
fn held_short(
    cfg: &GuardConfig,
    req: &MotionRequest,
    plan: &Trajectory<HORIZON>,
) -> Option<Trajectory<HORIZON>> {
    let room = (req.stop_line? - cfg.stop_margin).max(0.0);
    let arcs = arc_lengths(plan);
    if arcs.iter().all(|&a| a <= room) {
        return None;
    }
    let v = current_speed(req, plan);
    // v^2 / (2 room) > stop_decel, written without a division by a zero room.
    if v * v > 2.0 * cfg.stop_decel * room {
        return None;
    }
    let mut pts = [Vec2::ZERO; HORIZON];
    for (p, a) in pts.iter_mut().zip(arcs) {
        *p = along(plan, a.min(room));
    }
    Some(from_points(pts, plan))
}

/// Runs the guard on a model trajectory: flags a behaviour that differs from the commanded
/// one, holds the plan short of a stop line it would cross, checks the model's plan
/// against the agents' forecasts, and when the plan to drive collides replaces it by
/// braking along the same path, as gently as the forecasts allow (the distance capped step
/// by step to stay clear, never harder than `hard_decel`); when even that cannot stay clear
/// the plan is kept as braked as physics allows and flagged.
pub fn guard(
    cfg: &GuardConfig,
    footprint: &EgoFootprint,
    req: &MotionRequest,
    model: &Trajectory<HORIZON>,
) -> GuardOutcome {
    let mut flags = 0u8;
    let out: Behavior = cfg.thresholds.classify(model);
    if let Some(b) = req.behavior {
        if b.speed != out.speed {
            flags |= GuardFlags::SPEED_MISMATCH;
        }
        if b.steer != out.steer {
            flags |= GuardFlags::STEER_MISMATCH;
        }
    }
    let fc = forecasts(cfg, req);
    let first = check_collisions(model, footprint, &fc.boxes)
        .ok()
        .and_then(|r| r.first)
        .map(|c| Collision {
            agent: fc.agent.get(c.agent).copied().unwrap_or(c.agent),
            ..c
        });
    let mut trajectory = *model;
    let mut hits = first.is_some();
    if let Some(held) = held_short(cfg, req, model) {
        flags |= GuardFlags::STOP_LINE;
        trajectory = held;
        hits = matches!(first_collision(&held, footprint, &fc.boxes), Ok(Some(_)));
    }
    if first.is_some() {
        flags |= GuardFlags::COLLISION_PREDICTED;
    }
    if hits {
        flags |= GuardFlags::FALLBACK;
        let v = current_speed(req, model);
        let (t, clear) = capped(cfg, footprint, &trajectory, v, &fc.boxes);
        if !clear {
            flags |= GuardFlags::FALLBACK_COLLIDES;
        }
        trajectory = t;
    }
    GuardOutcome {
        trajectory,
        flags: GuardFlags(flags),
        collision: first,
    }
}
