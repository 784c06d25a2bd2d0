//! Closed-loop driving: the stack drives the simulator's ego. Every 0.5 s a behaviour
//! source says what to do (`expert`: the bins of the expert's own plan from the current
//! state); every step (20 Hz) the motion module plans from the latest behaviour and the
//! agents it sees now, and a controller follows the plan; the simulator's referee scores
//! the route.
//!
//! - [`observe`]: the planning request from the live world, as the data generator builds it;
//! - [`behaviour`]: the expert's behaviour (and its rollout's log);
//! - [`agent`]: an agent backend as the behaviour source;
//! - [`follow`]: the controller that drives a plan;
//! - [`module`]: the motion module asked every step (in process, or served over the link);
//! - [`route`]: one route driven, and many in parallel with their totals.

pub mod agent;
pub mod behaviour;
pub mod follow;
pub mod module;
pub mod observe;
pub mod route;
