//! The DriveLM challenge evaluation, reproduced exactly, and the DriveLM paper's metrics.

pub mod ptb;
