//! The motion stage M, onboard: a small decoder-only transformer that turns a behaviour
//! (and what the vehicle knows: its speed, the route command, the nearest agents) into
//! trajectory tokens, run from a quantized container with no heap, then checked by a guard.
//!
//! - [`config`]: the hyper-parameters and tensor names, shared with the host trainer;
//! - [`vocab`]: where conditioning and trajectory tokens sit in the vocabulary;
//! - [`request`]: what the planner is asked (validated input);
//! - [`prefix`]: the request as conditioning tokens (the trainer uses the same function);
//! - [`model`]: weights as views into the container, and one transformer step;
//! - `weights`: a weight matrix in the container's layout or repacked for wide SIMD;
//! - [`arena`]: the caller-provided memory for the KV cache and activations;
//! - [`decode`]: greedy decoding constrained to the trajectory grammar;
//! - [`guard`]: behaviour consistency, collision check, fallback braking;
//! - [`planner`]: all of it for one request;
//! - [`stages`]: what each stage of a plan costs.

pub mod arena;
pub mod config;
pub mod decode;
pub mod guard;
pub mod model;
pub mod planner;
pub mod prefix;
pub mod request;
mod softmax;
pub mod stages;
pub mod vocab;
mod weights;

pub use arena::Arena;
pub use config::{ConfigError, MotionConfig};
pub use guard::{GuardConfig, GuardFlags};
pub use model::{ModelError, MotionModel};
pub use planner::{MotionError, MotionPlan, MotionPlanner};
pub use request::{
    AgentClass, AgentState, MotionRequest, RawAgent, RequestError, RouteCommand, MAX_AGENTS,
};
pub use stages::{Clock, NoClock, StageCosts};

#[cfg(test)]
mod tests;
