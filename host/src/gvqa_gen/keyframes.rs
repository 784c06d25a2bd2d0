//! Key-frame selection from the 4 Hz log, as DriveLM-CARLA's `extract_keyframes.py` does:
//! a frame is a key frame when, compared with the previous logged frame, the hazard flags or
//! the light state changed, |delta steer| > 0.1, |delta speed| > 1 m/s, the brake toggled,
//! or the ego moves while braking, plus a seeded random 5 %. The first 10 frames (2.5 s)
//! are a warm-up, and frames need 3 s of logged future for their trajectory.

use crate::sim::episode::FrameLog;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

/// Logged frames skipped at the start (`--skip-first-n-frames 10`).
pub const WARM_UP_FRAMES: usize = 10;
/// Logged frames of future a key frame needs (6 waypoints at 0.5 s at 4 Hz).
pub const FUTURE_FRAMES: usize = 12;
/// Share of frames taken at random.
pub const RANDOM_SHARE: f64 = 0.05;

fn flags(
    f: &FrameLog,
) -> (
    bool,
    bool,
    bool,
    bool,
    Option<crate::sim::network::LightState>,
) {
    let d = &f.decision;
    (
        d.vehicle_hazard,
        d.light_hazard,
        d.walker_hazard,
        d.stop_sign_hazard,
        d.light,
    )
}

/// Indices of the key frames of a log.
pub fn select(frames: &[FrameLog], seed: u64) -> Vec<usize> {
    let mut rng = Pcg64::seed_from_u64(seed ^ 0x6b65_7966_7261_6d65);
    let mut out = Vec::new();
    let end = frames.len().saturating_sub(FUTURE_FRAMES);
    for i in WARM_UP_FRAMES.max(1)..end {
        let (a, b) = (&frames[i - 1], &frames[i]);
        let (ca, cb) = (&a.decision.controls, &b.decision.controls);
        let brake_a = ca.brake > 0.0;
        let brake_b = cb.brake > 0.0;
        let random = rng.random_bool(RANDOM_SHARE);
        let key = flags(a) != flags(b)
            || (cb.steer - ca.steer).abs() > 0.1
            || (b.ego.speed - a.ego.speed).abs() > 1.0
            || brake_a != brake_b
            || (b.ego.speed > 1.0 && brake_b)
            || random;
        if key {
            out.push(i);
        }
    }
    out
}
