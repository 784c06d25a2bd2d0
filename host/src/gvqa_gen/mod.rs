//! The DriveLM-Data generator: routes driven by the expert in the built-in simulator
//! ([`crate::sim`]) become DriveLM-nuScenes v1.1 scenes with graph QA, bird's-eye images
//! and a motion extension per key frame.
//!
//! - [`splits`]: train / val / ped and their disjoint seeds;
//! - [`keyframes`]: DriveLM-CARLA's key-frame rules on the 4 Hz log;
//! - [`view`]: the privileged view of a key frame and its motion extension;
//! - [`objects`]: important objects and c-tags;
//! - [`qa`], [`graph`]: the QA templates of the four stages and their graph links;
//! - [`bev`]: the bird's-eye raster (PNG), in a camera setup of [`sensor`];
//! - [`scene`], [`generate`]: a scene, and the streaming writer of a split.

pub mod bev;
pub mod generate;
pub mod graph;
pub mod keyframes;
pub mod objects;
pub mod qa;
pub mod scene;
pub mod sensor;
pub mod splits;
pub mod view;
