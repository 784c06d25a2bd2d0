//! The GVQA agent: answers a key frame's question graph stage by stage (P1 -> P2 -> P3 ->
//! B), each question after its parents with their answers as context, reads the behaviour
//! out of the B answer and plans the motion (M) from it with the onboard runtime.
//!
//! Data in, stages, checks, figures out:
//! - [`frame`], [`select`]: the QAs of a key frame the agent answers (all, the challenge's,
//!   or a pattern file's);
//! - [`ctag`], [`graph`]: object references and the question graph with its answering order;
//! - [`prompt`]: context modes and the exact prompt bytes; [`export`]: teacher-forcing pairs;
//! - [`backend`]: the question-answering backends (oracle, prior, OpenAI-compatible);
//! - [`run`]: answering chunks of frames wave by wave ([`file_index`]: which images exist); [`behavior`]: reading the B answer;
//!   [`motion`]: the M stage on the quantized container;
//! - [`record`], [`rundir`], [`job`]: what a run records, its folder, resuming; [`text`]:
//!   the frame's texts in one shared buffer;
//! - [`outputs`], [`summary`]: `output.json` and the other files, and the run's figures.

pub mod backend;
pub mod behavior;
pub mod ctag;
pub mod ego;
pub mod export;
pub mod file_index;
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
pub mod text;
