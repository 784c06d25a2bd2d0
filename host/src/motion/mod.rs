//! The motion stage on the host: samples from the data set, the candle model and its
//! training, checkpoints, and the evaluation against the paper's baselines.

pub mod baselines;
pub mod checkpoint;
pub mod data;
pub mod evaluate;
pub mod net;
pub mod runtime;
pub mod sample;
pub mod train;
pub mod uniad_frames;
