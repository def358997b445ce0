//! The sensor gateway: where frames come from (a simulated vehicle, recorded files, stdin).
//!
//! - [`inputs`]: scenario and parameter files;
//! - [`simulate`]: a simulation into frame and truth files.

pub mod inputs;
pub mod simulate;
