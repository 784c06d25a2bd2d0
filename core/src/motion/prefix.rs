//! A request as the model's conditioning tokens. The host trainer builds its training
//! sequences with this same function, so training and onboard inference cannot drift.

use super::config::{MotionConfig, MAX_AGENT_SLOTS};
use super::request::{AgentState, MotionRequest};
use super::vocab;

/// Most conditioning tokens.
pub const MAX_PREFIX: usize = 4 + 2 * MAX_AGENT_SLOTS;

/// The conditioning tokens of a request.
pub type Prefix = heapless::Vec<u32, MAX_PREFIX>;

/// Below this speed an agent counts as stopped, m/s.
const STOPPED: f32 = 0.5;

/// Motion class of an agent in the ego frame: stopped, along the ego's direction, against
/// it, or crossing.
fn motion_class(a: &AgentState) -> u32 {
    let v = a.velocity;
    if v.length() < STOPPED {
        0
    } else if v.x.abs() > v.y.abs() {
        3
    } else if v.y >= 0.0 {
        1
    } else {
        2
    }
}

fn cell(v: f32, (start, size, n): (f32, f32, u32)) -> u32 {
    let t = libm::floorf((v - start) / size);
    // Outside the grid clamps to its edge: the token then means "that way, far".
    (t.max(0.0) as u32).min(n - 1)
}

/// The agents' indices, nearest first (by the distance of the box centre; ties keep request
/// order), without allocation.
fn nearest_first(req: &MotionRequest) -> heapless::Vec<usize, { super::request::MAX_AGENTS }> {
    let mut order: heapless::Vec<usize, { super::request::MAX_AGENTS }> =
        (0..req.agents.len()).collect();
    let dist = |i: usize| {
        req.agents
            .get(i)
            .map_or(f32::INFINITY, |a| a.current.center().length_squared())
    };
    // Insertion sort: at most 16 agents, stable, and no panic path.
    for i in 1..order.len() {
        let mut j = i;
        while j > 0 {
            let (Some(&a), Some(&b)) = (order.get(j - 1), order.get(j)) else {
                break;
            };
            if dist(b) < dist(a) {
                order.swap(j - 1, j);
                j -= 1;
            } else {
                break;
            }
        }
    }
    order
}

/// The conditioning tokens: behaviour speed, behaviour steering, route command, ego speed,
/// then for each of the `agent_slots` nearest agents its kind (class x motion) and its cell
/// on a 6 x 8 grid of the ego frame; missing agents are [`vocab::AGENT_NONE`] twice.
pub fn prefix(cfg: &MotionConfig, req: &MotionRequest) -> Prefix {
    let mut p = Prefix::new();
    let _ = p.push(vocab::speed_token(req.behavior.map(|b| b.speed)));
    let _ = p.push(vocab::steer_token(req.behavior.map(|b| b.steer)));
    let _ = p.push(vocab::COMMANDS + req.command as u32);
    let speed = match (cfg.use_ego_state, req.ego_speed) {
        (true, Some(v)) => {
            vocab::EGO_SPEED + (libm::roundf(v).max(0.0) as u32).min(vocab::EGO_SPEED_BINS - 1)
        }
        _ => vocab::EGO_SPEED_UNKNOWN,
    };
    let _ = p.push(speed);
    let order = nearest_first(req);
    for slot in 0..cfg.agent_slots.min(MAX_AGENT_SLOTS) {
        match order.get(slot).and_then(|&i| req.agents.get(i)) {
            Some(a) => {
                let kind = vocab::AGENT_KIND + 4 * a.class as u32 + motion_class(a);
                let c = a.current.center();
                let pos = vocab::AGENT_CELL
                    + cell(c.x, vocab::CELL_X) * vocab::CELL_Y.2
                    + cell(c.y, vocab::CELL_Y);
                let _ = p.push(kind);
                let _ = p.push(pos);
            }
            None => {
                let _ = p.push(vocab::AGENT_NONE);
                let _ = p.push(vocab::AGENT_NONE);
            }
        }
    }
    p
}
