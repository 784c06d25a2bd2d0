//! Test helpers shared by the integration tests. Each test crate compiles this module and
//! uses a part of it, hence the `dead_code` allowance.
#![allow(dead_code)]

pub mod test_server;
