//! Launching the pipeline's three processes and collecting their reports; a route run
//! through the product's libraries in process, for evaluations.

pub mod fleet;
pub mod launch;
pub mod route_run;
pub mod rss;
pub mod transport;
