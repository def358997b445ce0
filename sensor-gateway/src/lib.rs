//! The sensor gateway: where frames come from (a simulated vehicle, recorded files, stdin).
//!
//! - [`source`]: the frame sources, their pace and delivery, the counts: `sensor-gateway
//!   run` without its shared memory;
//! - [`simulate`]: a simulation into frame and truth files.

pub mod simulate;
pub mod source;
