//! The local vision-language model that answers the GVQA graph (issue 15), built in steps:
//! its tokenizer, the image input, and the network with its KV-cached decoding. Training
//! and the agent backend come next (docs/vlm.md says what exists).

pub mod config;
pub mod image;
pub mod net;
pub mod tokenizer;
pub mod train;
