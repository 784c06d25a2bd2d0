//! # drivelm
//!
//! DriveLM-RS on the host: reading and writing data, running the stages of graph VQA and
//! computing the metrics, on top of the `no_std` [`drivelm_core`].
//!
//! - [`json`]: JSON input with errors that name file and JSON path;
//! - [`trajectory_file`]: the trajectory file format of `drivelm analyze`;
//! - [`analyze`]: behaviour sentences, trajectory tokens, collisions and planning metrics.

#![deny(missing_docs)]

pub mod analyze;
pub mod json;
pub mod trajectory_file;

pub use drivelm_core as core;
