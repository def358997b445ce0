//! The estimator's integration tests, one binary: the command line, the filter against the
//! simulator, the inertial sensor set, the radius calibration. (`tests/no_alloc.rs` stays a binary of its own: it
//! installs a counting global allocator.)

mod calibration;
mod cli;
mod filter;
mod inertial;
mod route;
