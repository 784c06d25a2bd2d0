//! A request as the model's conditioning tokens. The host trainer builds its training
//! sequences with this same function, so training and onboard inference cannot drift.

use super::config::{MotionConfig, MAX_AGENT_SLOTS};
pub use super::config::{AGENT_TOKENS, EGO_TOKENS};
use super::request::{AgentState, MotionRequest};
use super::vocab;
/// Most conditioning tokens.
pub const MAX_PREFIX: usize = EGO_TOKENS + AGENT_TOKENS * MAX_AGENT_SLOTS;

/// The conditioning tokens of a request.
pub type Prefix = heapless::Vec<u32, MAX_PREFIX>;

/// Below this speed an agent counts as stopped, m/s.
const STOPPED: f32 = 0.5;
/// Half the width of the corridor "in the ego's path", metres (a lane and a bit).
const PATH_HALF_WIDTH: f32 = 2.5;

/// Motion class of an agent in the ego frame: stopped (0), or along the ego's direction,
/// against it, crossing, each with its speed in 1 m/s bins ([`vocab::AGENT_MOTIONS`]).
fn motion_class(a: &AgentState) -> u32 {
    let v = a.velocity;
    let speed = v.length();
    if speed < STOPPED {
        return 0;
    }
    let dir = if v.x.abs() > v.y.abs() {
        2
    } else if v.y >= 0.0 {
        0
    } else {
        1
    };
    // `speed` is finite and below the request's agent speed limit: the cast is exact.
    let bin = (speed as u32).min(vocab::AGENT_SPEED_BINS - 1);
    1 + dir * vocab::AGENT_SPEED_BINS + bin
}

/// The nearest point of a grid `(first, step, count)`.
fn nearest(v: f32, (first, step, n): (f32, f32, u32)) -> u32 {
    let t = libm::roundf((v - first) / step);
    (t.max(0.0) as u32).min(n - 1)
}

fn cell(v: f32, (start, size, n): (f32, f32, u32)) -> u32 {
    let t = libm::floorf((v - start) / size);
    // Outside the grid clamps to its edge: the token then means "that way, far".
    (t.max(0.0) as u32).min(n - 1)
}

/// Relevance of an agent for the ego's next seconds (smaller first): agents ahead in the
/// ego's corridor by their distance ahead, then every other agent by its distance plus a
/// fixed penalty, so a leader outranks a nearer car in the next lane.
fn relevance(a: &AgentState) -> f32 {
    let c = a.current.center();
    if c.y > 0.0 && c.x.abs() < PATH_HALF_WIDTH {
        c.y
    } else {
        50.0 + c.length()
    }
}

/// The agents' indices, most relevant first (ties keep request order), without allocation.
fn by_relevance(req: &MotionRequest) -> heapless::Vec<usize, { super::request::MAX_AGENTS }> {
    let mut order: heapless::Vec<usize, { super::request::MAX_AGENTS }> = heapless::Vec::new();
    for i in 0..req.agents.len() {
        // Never full: the request holds at most MAX_AGENTS agents.
        let _ = order.push(i);
    }
    let key = |i: usize| req.agents.get(i).map_or(f32::INFINITY, relevance);
    // Insertion sort: at most 16 agents, stable, and every access checked (no panic path).
    for i in 1..order.len() {
        let mut j = i;
        while j > 0 {
            let (Some(&a), Some(&b)) = (order.get(j - 1), order.get(j)) else {
                break;
            };
            if key(b) >= key(a) {
                break;
            }
            if let Some(s) = order.get_mut(j - 1) {
                *s = b;
            }
            if let Some(s) = order.get_mut(j) {
                *s = a;
            }
            j -= 1;
        }
    }
    order
}

/// The conditioning tokens: behaviour speed, behaviour steering, route command, ego speed,
/// acceleration and yaw rate (each "unknown" when not given or when the model does not use
/// ego state), then for each of the `agent_slots` most relevant agents its kind (class x
/// motion) and its lateral and longitudinal 2 m cells in the ego frame; missing agents are
/// [`vocab::AGENT_NONE`] three times.
pub fn prefix(cfg: &MotionConfig, req: &MotionRequest) -> Prefix {
    let mut p = Prefix::new();
    let _ = p.push(vocab::speed_token(req.behavior.map(|b| b.speed)));
    let _ = p.push(vocab::steer_token(req.behavior.map(|b| b.steer)));
    let _ = p.push(vocab::COMMANDS + req.command as u32);
    let ego = |v: Option<f32>| v.filter(|_| cfg.use_ego_state);
    let speed = match ego(req.ego_speed) {
        Some(v) => {
            vocab::EGO_SPEED + nearest(v, (0.0, vocab::EGO_SPEED_STEP, vocab::EGO_SPEED_BINS))
        }
        None => vocab::EGO_SPEED_UNKNOWN,
    };
    let _ = p.push(speed);
    let _ = p.push(
        ego(req.ego_acceleration).map_or(vocab::EGO_ACCEL_UNKNOWN, |a| {
            vocab::EGO_ACCEL + nearest(a, vocab::ACCEL_GRID)
        }),
    );
    let _ = p.push(
        ego(req.ego_yaw_rate).map_or(vocab::EGO_YAW_RATE_UNKNOWN, |w| {
            vocab::EGO_YAW_RATE + nearest(w, vocab::YAW_RATE_GRID)
        }),
    );
    let order = by_relevance(req);
    for slot in 0..cfg.agent_slots.min(MAX_AGENT_SLOTS) {
        match order.get(slot).and_then(|&i| req.agents.get(i)) {
            Some(a) => {
                let c = a.current.center();
                let _ = p.push(
                    vocab::AGENT_KIND + vocab::AGENT_MOTIONS * a.class as u32 + motion_class(a),
                );
                let _ = p.push(vocab::AGENT_X + cell(c.x, vocab::CELL_X));
                let _ = p.push(vocab::AGENT_Y + cell(c.y, vocab::CELL_Y));
            }
            None => {
                for _ in 0..AGENT_TOKENS {
                    let _ = p.push(vocab::AGENT_NONE);
                }
            }
        }
    }
    p
}
