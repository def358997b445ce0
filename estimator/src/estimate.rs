//! What the estimator produces for each frame, and its CSV form.

use vehicle_model::body::{N_MECH, N_WHEELSETS, Wheelset, mechanical_state_names};

/// Health flags of an estimate (bit set).
pub mod health {
    /// The covariance has not yet settled to its steady state (after a start or a reset).
    pub const CONVERGING: u32 = 1 << 0;
    /// The covariance failed its positive-definiteness check; the filter was reset here.
    pub const RESET: u32 = 1 << 1;
    /// Frames were missing before this one and were replaced by predict steps.
    pub const GAP: u32 = 1 << 2;
    /// Some channels of this frame were invalid and not used.
    pub const INVALID_CHANNELS: u32 = 1 << 3;
    /// No channel of this frame was usable: the estimate is a prediction.
    pub const PREDICT_ONLY: u32 = 1 << 4;
    /// The frame sequence restarted (went backwards or jumped too far): filter re-initialised.
    pub const RESTART: u32 = 1 << 5;
    /// The sensor set measures no yaw or lateral position relative to the track (inertial):
    /// the creepage ẏ/V − ψ rests on the anchor's guess of ψ, its error as large as the creepage itself, and must not be
    /// used to judge adhesion. The forces and moments are estimated as usual.
    pub const CREEPAGE_UNMEASURED: u32 = 1 << 6;
}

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
    /// Health flags ([`health`]).
    pub health: u32,
    /// Counters after this frame.
    pub counters: Counters,
}

/// Column names of an estimates file.
pub fn estimate_columns() -> Vec<String> {
    let per = |p: &str| Wheelset::ALL.map(|w| format!("{p}_{}", w.name()));
    let mut c = vec!["t".to_string(), "seq".into()];
    for p in ["F", "M", "sd_F", "sd_M", "xi_y"] {
        c.extend(per(p));
    }
    c.extend(mechanical_state_names());
    c.extend(["speed".to_string(), "position".into(), "health".into()]);
    c
}

/// Append one estimate as a CSV row (with newline), exact round-trip numbers.
pub fn push_csv_row(out: &mut String, e: &Estimate) {
    use run_files::number::{push_f64, push_u64};
    push_f64(out, e.t);
    out.push(',');
    push_u64(out, e.seq);
    for group in [&e.force, &e.moment, &e.force_sd, &e.moment_sd, &e.creepage] {
        for &v in group {
            out.push(',');
            push_f64(out, v);
        }
    }
    for &v in e.states.iter().chain([&e.speed, &e.position]) {
        out.push(',');
        push_f64(out, v);
    }
    out.push(',');
    push_u64(out, e.health as u64);
    out.push('\n');
}
