//! The model's vocabulary: conditioning tokens first, then the trajectory tokens of the
//! core's [`TrajectoryTokenizer`](crate::tokenizer::TrajectoryTokenizer) at [`TRAJECTORY_OFFSET`].

use crate::behavior::{Behavior, SpeedBin, SteerBin};

/// Speed-bin tokens (fast_2 .. slow_2).
pub const SPEED_BINS: u32 = 0;
/// "Speed behaviour not given."
pub const SPEED_UNKNOWN: u32 = 5;
/// Steering-bin tokens (left_2 .. right_2).
pub const STEER_BINS: u32 = 6;
/// "Steering behaviour not given."
pub const STEER_UNKNOWN: u32 = 11;
/// Route command tokens (left, right, straight, follow).
pub const COMMANDS: u32 = 12;
/// Ego speed tokens: 0.25 m/s bins, 0 .. 32 m/s (bin resolution is position error: 1 m/s
/// bins alone would cost about 0.4 m of ADE over 3 s).
pub const EGO_SPEED: u32 = 16;
/// Number of ego speed bins.
pub const EGO_SPEED_BINS: u32 = 128;
/// Width of an ego speed bin, m/s.
pub const EGO_SPEED_STEP: f32 = 0.25;
/// "Ego speed not used" (models trained without ego state).
pub const EGO_SPEED_UNKNOWN: u32 = 144;
/// Ego acceleration tokens: 0.5 m/s^2 steps from -8 to +4 m/s^2 (nearest).
pub const EGO_ACCEL: u32 = 145;
/// Acceleration grid: first value, step, count.
pub const ACCEL_GRID: (f32, f32, u32) = (-8.0, 0.5, 25);
/// "Acceleration not used."
pub const EGO_ACCEL_UNKNOWN: u32 = 170;
/// Ego yaw-rate tokens: 0.05 rad/s steps from -0.6 to +0.6 rad/s (nearest; left positive).
pub const EGO_YAW_RATE: u32 = 171;
/// Yaw-rate grid: first value, step, count.
pub const YAW_RATE_GRID: (f32, f32, u32) = (-0.6, 0.05, 25);
/// "Yaw rate not used."
pub const EGO_YAW_RATE_UNKNOWN: u32 = 196;
/// Agent kind tokens: class (4) x motion ([`AGENT_MOTIONS`]: stopped, or moving along the
/// ego's direction, against it or across it, each at a speed in 1 m/s bins up to
/// [`AGENT_SPEED_BINS`] - 1 and above). The speed matters most for a leader: with only
/// "slow / fast" the model cannot tell how much room the car ahead will leave.
pub const AGENT_KIND: u32 = 197;
/// Speed bins of a moving agent (1 m/s each, the last open-ended).
pub const AGENT_SPEED_BINS: u32 = 16;
/// Motions per class: stopped, then 3 directions x the speed bins.
pub const AGENT_MOTIONS: u32 = 1 + 3 * AGENT_SPEED_BINS;
/// Number of agent kinds.
pub const AGENT_KINDS: u32 = 4 * AGENT_MOTIONS;
/// An empty agent slot (all three of its tokens).
pub const AGENT_NONE: u32 = AGENT_KIND + AGENT_KINDS;
/// Agent lateral position tokens: 2 m cells.
pub const AGENT_X: u32 = AGENT_NONE + 1;
/// Lateral grid: first cell start, cell size, cells.
pub const CELL_X: (f32, f32, u32) = (-12.0, 2.0, 12);
/// Agent longitudinal position tokens: 2 m cells (the gap to a leader to within 1 m).
pub const AGENT_Y: u32 = AGENT_X + CELL_X.2;
/// Longitudinal grid: first cell start, cell size, cells.
pub const CELL_Y: (f32, f32, u32) = (-8.0, 2.0, 32);
/// First trajectory token (SOT); the model's tokenizer must use this offset.
pub const TRAJECTORY_OFFSET: u32 = AGENT_Y + CELL_Y.2;
/// Conditioning tokens plus SOT, EOT and 2 x 256 bins.
pub const VOCAB_SIZE: u32 = TRAJECTORY_OFFSET + 2 + 256 + 256;

/// Token of a speed bin, or [`SPEED_UNKNOWN`].
pub fn speed_token(b: Option<SpeedBin>) -> u32 {
    b.map_or(SPEED_UNKNOWN, |s| SPEED_BINS + s.index() as u32)
}

/// Token of a steering bin, or [`STEER_UNKNOWN`].
pub fn steer_token(b: Option<SteerBin>) -> u32 {
    b.map_or(STEER_UNKNOWN, |s| STEER_BINS + s.index() as u32)
}

/// The behaviour a pair of tokens states, when both are known.
pub fn behavior_of(speed: u32, steer: u32) -> Option<Behavior> {
    let sp = SpeedBin::from_index(speed.checked_sub(SPEED_BINS)? as usize)?;
    let st = SteerBin::from_index(steer.checked_sub(STEER_BINS)? as usize)?;
    (speed < SPEED_UNKNOWN && steer < STEER_UNKNOWN).then_some(Behavior::new(sp, st))
}
