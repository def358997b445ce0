//! The sensor gateway: where frames come from (a simulated vehicle, recorded files, stdin).
//!
//! - [`simulate`]: a simulation into frame and truth files.

pub mod simulate;
