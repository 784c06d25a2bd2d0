//! The ego state as an extra input (issue 15 item 2): what a car knows at a key frame beyond
//! its picture, its speed and acceleration, given to a backend as one more context pair
//! before every question's own context. The future speed a behaviour question asks about is
//! largely the present one, which a single bird's-eye image does not show.
//!
//! Off by default: the paper's setting is the image and the questions only, and figures
//! with the ego state are reported apart from it. A model trained with it
//! (`drivelm train-vlm --ego-state`) is run with it (`drivelm agent --ego-state`).

use super::frame::AgentFrame;
use super::prompt::ContextPair;

/// The question of the ego-state pair.
pub const EGO_QUESTION: &str = "What are the speed and acceleration of the ego vehicle?";

/// The answer of the ego-state pair for a frame with a motion record: speed and
/// acceleration to 0.1 (m/s, m/s^2), as the generator's other numbers are written.
pub fn ego_answer(frame: &AgentFrame) -> Option<String> {
    let ego = &frame.motion.as_ref()?.ego;
    // `+ 0.0` turns a negative zero (a tiny deceleration rounded) into a plain zero.
    let tenth = |v: f64| (v * 10.0).round() / 10.0 + 0.0;
    Some(format!(
        "The ego vehicle drives at {:.1} m/s with an acceleration of {:.1} m/s^2.",
        tenth(ego.speed),
        tenth(ego.acceleration)
    ))
}

/// The ego-state pair of an answer from [`ego_answer`].
pub fn ego_pair(answer: &str) -> ContextPair<'_> {
    ContextPair {
        question: EGO_QUESTION,
        answer,
    }
}
