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
/// Ego speed tokens: 1 m/s bins, 0 .. 31 m/s.
pub const EGO_SPEED: u32 = 16;
/// Number of ego speed bins.
pub const EGO_SPEED_BINS: u32 = 32;
/// "Ego speed not used" (models trained without ego state).
pub const EGO_SPEED_UNKNOWN: u32 = 48;
/// Agent kind tokens: class (4) x motion (4).
pub const AGENT_KIND: u32 = 49;
/// An empty agent slot.
pub const AGENT_NONE: u32 = 65;
/// Agent position tokens: a 6 x 8 grid over the ego frame.
pub const AGENT_CELL: u32 = 66;
/// Lateral grid: 6 cells of 4 m from -12 m.
pub const CELL_X: (f32, f32, u32) = (-12.0, 4.0, 6);
/// Longitudinal grid: 8 cells of 8 m from -8 m.
pub const CELL_Y: (f32, f32, u32) = (-8.0, 8.0, 8);
/// First trajectory token (SOT); the model's tokenizer must use this offset.
pub const TRAJECTORY_OFFSET: u32 = 114;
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
