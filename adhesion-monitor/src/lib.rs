//! The adhesion monitor: from lumped creep-force estimates to the adhesion condition along the
//! track and `LOW_ADHESION` alerts. Pure and deterministic (no I/O, no clocks).
//!
//! - [`monitor`]: the classifier and the alerts in one, fed the estimator's records (the
//!   smoothed estimate classified where the estimator smooths);
//! - [`classifier`]: bank of Polach models over a sliding window, with a confidence;
//! - [`longitudinal`]: each axle's adhesion level from its longitudinal force and creepage
//!   while it brakes or drives;
//! - [`law_calibration`]: the radius of an axle that never rolls free, learnt against the
//!   creep law while it brakes where the calibrated axles judge the level;
//! - [`judgement`]: one adhesion judgement per wheelset on a route, the longitudinal and the
//!   lateral evidence fused, with μ and its band;
//! - [`alerts`]: raise/clear logic with hysteresis (the paper's tangent runs);
//! - [`patch_alerts`]: the alerts on a route, from the judgements per wheelset;
//! - [`segment_summary`]: per 100 m of route, what its wheelsets were judged there (for the
//!   fleet's map);
//! - [`service`]: the monitor process's handling of the estimates stream and liveness,
//!   without its shared memory;
//! - [`latency`]: latency histograms of every pipeline stage;
//! - [`evaluate`]: accuracy, detection delay and false alerts against a truth file;
//! - [`route_evaluation`]: on a route, by adhesion section, the confusion of levels and the
//!   false alerts.

pub mod alerts;
pub mod classifier;
pub mod evaluate;
pub mod judgement;
pub mod latency;
pub mod law_calibration;
pub mod longitudinal;
pub mod monitor;
pub mod patch_alerts;
pub mod route_evaluation;
pub mod segment_summary;
pub mod service;

pub use alerts::{AlertConfig, AlertEvent, AlertLogic, AlertState};
pub use classifier::{
    AdhesionClassifier, ClassifierConfig, EstimateInput, EvidencePooling, InferredCreepage,
    KnownCreepageX, WindowDecision,
};
pub use judgement::{VehicleJudgement, WheelsetJudgement};
pub use monitor::{Monitor, MonitorCounts, MonitorSettings, MonitorStep};
