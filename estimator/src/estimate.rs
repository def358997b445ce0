//! What the estimator produces for each frame.

pub use shm_types::EstimateHealth;
use vehicle_model::body::{N_MECH, N_WHEELSETS};

/// Running counters of the estimator.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Frames processed.
    pub frames: u64,
    /// Missing frames replaced by predict steps.
    pub gap_frames: u64,
    /// Channels not used because invalid or non-finite.
    pub invalid_channels: u64,
    /// Resets after a failed positive-definiteness check.
    pub resets: u64,
    /// Re-initialisations after a sequence restart.
    pub restarts: u64,
}

/// The estimate after one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// Sequence number of the frame.
    pub seq: u64,
    /// Sample time of the frame (s).
    pub t: f64,
    /// Forward speed used for the creepages (m/s): the frame's, or the nominal speed.
    pub speed: f64,
    /// Track position of the frame (m); NaN when the frame carries none.
    pub position: f64,
    /// Estimated lumped lateral force F per wheelset (N), eq 55 order.
    pub force: [f64; N_WHEELSETS],
    /// Estimated lumped yaw moment M per wheelset (N m).
    pub moment: [f64; N_WHEELSETS],
    /// Standard deviation of F from P (N).
    pub force_sd: [f64; N_WHEELSETS],
    /// Standard deviation of M from P (N m).
    pub moment_sd: [f64; N_WHEELSETS],
    /// Lateral creepage ẏ/V − ψ of each wheelset from the estimated states.
    pub creepage: [f64; N_WHEELSETS],
    /// Estimated mechanical states (eq 55 order, SI).
    pub states: [f64; N_MECH],
    /// Health flags.
    pub health: EstimateHealth,
    /// Counters after this frame.
    pub counters: Counters,
}
