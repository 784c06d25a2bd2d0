//! The GVQA agent: answers a key frame's question graph stage by stage (P1 -> P2 -> P3 ->
//! B), each question after its parents with their answers as context, reads the behaviour
//! out of the B answer and plans the motion (M) from it with the onboard runtime.
//!
//! - [`frame`], [`select`]: the QAs of a key frame the agent answers;
//! - [`ctag`], [`graph`]: the question graph and its answering order;
//! - [`prompt`]: context modes and the exact prompt bytes;
//! - [`backend`]: the question-answering backends (oracle, prior, OpenAI-compatible);

pub mod backend;
pub mod behavior;
pub mod ctag;
pub mod frame;
pub mod graph;
pub mod job;
pub mod motion;
pub mod outputs;
pub mod prompt;
pub mod record;
pub mod run;
pub mod rundir;
pub mod select;
pub mod summary;
