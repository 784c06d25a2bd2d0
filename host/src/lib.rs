//! # drivelm
//!
//! DriveLM-RS on the host: reading and writing data, running the stages of graph VQA and
//! computing the metrics, on top of the `no_std` [`drivelm_core`].
//!
//! - [`json`]: JSON input with errors that name file and JSON path;
//! - [`atomic`]: output files that appear whole or not at all;
//! - [`dataset`]: DriveLM-nuScenes v1.1 files, the challenge's derived files, predictions;
//! - [`trajectory_file`]: the trajectory file format of `drivelm analyze`;
//! - [`sim`]: the traffic simulator (road network, agents, the rule-based expert, the referee);
//! - [`gvqa_gen`]: the DriveLM-CARLA-style generator: key frames, BEV images, graph QAs;
//! - [`datacheck`]: `drivelm check-data`: answers of one key frame that contradict each other;
//! - [`agent`]: the GVQA agent: the graph, context prompting, backends, the runner;
//! - [`motion`]: the motion stage M on the host: samples, training, evaluation, baselines;
//! - [`analyze`]: behaviour sentences, trajectory tokens, collisions and planning metrics;
//! - [`eval`]: the DriveLM challenge evaluation (exact) and the paper's metrics;
//! - [`llm`]: the OpenAI-compatible chat client of the judge and the agent;
//! - [`serve`]: an OpenAI-compatible HTTP server over any agent backend;
//! - [`report`]: the HTML report of a run folder;
//! - [`commands`]: the subcommands of the `drivelm` binary.

#![deny(missing_docs)]

pub mod agent;
pub mod analyze;
pub mod atomic;
pub mod commands;
pub mod datacheck;
pub mod dataset;
pub mod drive;
pub mod eval;
pub mod gvqa_gen;
pub mod json;
pub mod llm;
pub mod motion;
pub mod named_vars;
pub mod onboard;
pub mod report;
pub mod serve;
pub mod sim;
pub mod tensor_file;
pub mod trajectory_file;
pub mod vlm;

pub use drivelm_core as core;
