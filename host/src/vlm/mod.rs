//! The local vision-language model that answers the GVQA graph (issue 15): its
//! tokenizer, the image input, the network with its KV-cached decoding, training, and
//! greedy answering (the agent's `local` backend) through a candle-free pass ([`cpu`]).
//! docs/vlm.md says what exists.

pub mod adamw;
pub mod backprop;
pub mod config;
pub mod cpu;
#[cfg(test)]
pub(crate) mod fixtures;
pub mod image;
pub mod infer;
mod kernels;
pub mod net;
pub mod params;
pub mod tokenizer;
pub mod train;
