//! The estimator: a 36-state continuous–discrete Kalman–Bucy filter (MODEL.md §8) that
//! estimates the lumped lateral creep force F and yaw moment M of each wheelset from sensor
//! frames. Pure: no I/O, no clocks.
//!
//! - [`tuning`]: the `paper` (eq 56) and `default` tunings, and tuning files;
//! - [`design`]: continuous model, scaling, exact discretisation;
//! - [`riccati`]: the discrete algebraic Riccati equation (independent steady state);
//! - [`filter`]: the per-frame recursion on faer;
//! - [`estimate`]: the filter's output;
//! - [`score`]: R² (eq 57) of estimates against truth;
//! - [`smoother`]: fixed-lag smoothing of the estimates;
//! - [`stage`]: filter, smoother and wire record per frame, the same offline and in the
//!   pipeline;
//! - [`service`]: the estimator process's handling of wire frames, heartbeats and counts,
//!   without its shared memory;
//! - [`wire`]: the estimate as the wire and the estimates file carry it;
//! - [`calibration`]: each axle's rolling radius against the radar, learnt while it rolls
//!   free (the onboard set's longitudinal estimation, issue #21, begins here);
//! - [`route_input`]: the installed route under each frame, its curving inputs to the filter
//!   ([`vehicle_model::quasi_static`]); [`position`]: the odometry corrected by the route's
//!   curvature and the position fixes.

pub mod calibration;
pub mod design;
pub mod estimate;
pub mod filter;
pub mod longitudinal;
pub mod observability;
pub mod position;
pub mod riccati;
pub mod route_input;
pub mod score;
pub mod service;
pub mod smoother;
pub mod stage;
pub mod table3;
pub mod tuning;
pub mod wear;
pub mod wire;

pub use design::FilterDesign;
pub use estimate::{Counters, Estimate, EstimateHealth};
pub use filter::KalmanFilter;
pub use stage::{EstimatorStage, SMOOTHING_LAG_FRAMES, StageSettings};
pub use tuning::Tuning;
