//! A small, fast, deterministic 2-D traffic world and a PDM-Lite-style expert that drives
//! routes in it: the data source of the DriveLM generator ([`crate::gvqa_gen`]).
//!
//! - [`geometry`], [`polyline`]: world-frame geometry and sampled paths;
//! - [`network`]: towns generated from a seed (roads, lanes, junctions, lights, stop signs,
//!   crosswalks, parking, closed lanes);
//! - [`actor`], [`ego`], [`traffic`], [`walker`], [`idm`]: who moves and how;
//! - [`route`]: the ego's dense route and navigation command;
//! - [`forecast`], [`expert`]: PDM-Lite's forecasts, IDM targets, box check and controllers;
//! - [`world`]: the 20 Hz simulation;
//! - [`episode`], [`referee`]: a route driven and logged at 4 Hz, and the independent check;
//! - [`driving_score`], [`evaluation`]: the CARLA leaderboard's score of a route, and the
//!   expert's over seeded routes.

pub mod actor;
pub mod driving_score;
pub mod ego;
pub mod episode;
pub mod evaluation;
pub mod expert;
pub mod forecast;
pub mod geometry;
pub mod idm;
pub mod network;
pub mod polyline;
pub mod referee;
pub mod route;
pub mod seeds;
pub mod traffic;
pub mod walker;
pub mod world;
