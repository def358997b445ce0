//! Launching the pipeline's three processes and collecting their reports.

pub mod launch;
pub mod rss;
pub mod transport;
