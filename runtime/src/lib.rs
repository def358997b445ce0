//! Process plumbing shared by the pipeline's three processes, kept out of the wire contract
//! and out of the pure libraries:
//!
//! - [`ipc`]: opening a stream as an [`ipc::Outlet`] or [`ipc::Inlet`] (a publish–subscribe
//!   service paired with its wake-up event service), with live or lossless backpressure;
//! - [`event_loop`]: the WaitSet loop a process sleeps in, woken by data or by its ticks;
//! - [`os`]: CPU pinning, SCHED_FIFO, mlockall, CPU time and peak RSS, the monotonic clock.

pub mod event_loop;
pub mod ipc;
pub mod os;

pub use os::monotonic_ns;
