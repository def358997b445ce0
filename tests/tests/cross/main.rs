//! The cross-process tests, one binary for all (one link, and the harness runs them side by
//! side): the real binaries over iceoryx2 shared memory, the examples, bad input, the fuzz
//! run and the alert targets. Each test holds [`tests::alone`] or [`tests::shared`].

mod backpressure;
mod bad_input;
mod config;
mod examples;
mod fleet;
mod fuzz;
mod liveness;
mod map_page;
mod mosquitto;
mod pipeline;
mod route_targets;
mod targets;
mod wakeups;
