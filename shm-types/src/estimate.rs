//! Force estimates: estimator → monitor.

use iceoryx2::prelude::ZeroCopySend;

use crate::{N_BOGIES, N_MECH, N_WHEELSETS, wire_enum};

bitflags::bitflags! {
    /// Health of an estimate.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
    pub struct EstimateHealth: u32 {
        /// The covariance has not yet settled to its steady state (after a start or a reset).
        const CONVERGING = 1 << 0;
        /// The covariance failed its positive-definiteness check; the filter was reset here.
        const RESET = 1 << 1;
        /// Frames were missing before this one and were replaced by predict steps.
        const GAP = 1 << 2;
        /// Some channels of this frame were invalid and not used.
        const INVALID_CHANNELS = 1 << 3;
        /// No channel of this frame was usable: the estimate is a prediction.
        const PREDICT_ONLY = 1 << 4;
        /// The frame sequence restarted (went backwards or jumped too far): filter
        /// re-initialised.
        const RESTART = 1 << 5;
        /// The sensor set measures no yaw or lateral position relative to the track
        /// (inertial): the creepage ẏ/V − ψ rests on the anchor's guess of ψ, its error as
        /// large as the creepage itself, and must not be used to judge adhesion. The forces
        /// and moments are estimated as usual.
        const CREEPAGE_UNMEASURED = 1 << 6;
        /// The longitudinal force and creepage ([`LongitudinalEstimate`]) are not computed
        /// from these frames (a sensor set without the longitudinal channels): those fields
        /// are NaN. (The onboard set's radius calibration, `radius_ratio` and `calibrated`,
        /// is filled all the same.)
        const LONGITUDINAL_UNOBSERVED = 1 << 7;
        /// A route is installed but this frame's position is missing or off it: the filter
        /// ran without the route's curving inputs, as on tangent track, so in a curve its
        /// forces are wrong by the quasi-static curving force.
        const OFF_ROUTE = 1 << 8;
        /// The wear number Tγ ([`LongitudinalEstimate::wear_number`]) is NaN: this sensor set
        /// does not observe both its parts, the longitudinal F_x ξ_x (no longitudinal
        /// channels: full-state, inertial) and the lateral F_y ξ_y (no lateral creepage:
        /// inertial, onboard, whose ξ_y rests on the anchor's guess of ψ).
        const WEAR_NUMBER_UNOBSERVED = 1 << 9;
    }
}

bitflags::bitflags! {
    /// What is wrong with one axle's longitudinal channels ([`LongitudinalEstimate::axle_health`]).
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
    pub struct AxleHealth: u8 {
        /// The tachometer reads (near) zero while the radar says the train moves: failed.
        /// The axle's F_x and ξ̄_x are NaN, and it leaves the gain fit.
        const TACHOMETER_FAILED = 1 << 0;
        /// The torque reading is missing (or invalid) in this frame: F_x is NaN.
        const TORQUE_MISSING = 1 << 1;
        /// The axle's radius is not calibrated yet (it has not rolled free long enough):
        /// ξ̄_x is at the nominal radius r0, Ω r0 / v − 1, offset from the true creepage by
        /// r0 / q_w − 1 (up to ±1.5 %, the same all run), and its σ leaves that out. Only the
        /// monitor's calibration against the creep law makes it a creepage
        /// (`adhesion_monitor::law_calibration`).
        const NOT_CALIBRATED = 1 << 2;
        /// The axle's radius is the one carried from an earlier run (a calibration state
        /// file) and this run's free rolling has not yet checked it: `radius_ratio` says what
        /// the file says, not what the wheels are. Cleared at the axle's first second of free
        /// rolling, when the estimator compares the two (and drops a contradicted one).
        const RADIUS_CARRIED = 1 << 3;
    }
}

bitflags::bitflags! {
    /// What kind of sample a [`ForceEstimate`] is.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
    pub struct EstimateFlags: u32 {
        /// A heartbeat without a new frame.
        const HEARTBEAT = 1 << 0;
        /// The frame source ended; the stream ends here.
        const END_OF_STREAM = 1 << 1;
        /// The estimates come from a lossless replay ([`crate::FrameFlags::LOSSLESS`]): the
        /// estimator waits for room rather than drop one, and so should the monitor.
        const LOSSLESS = 1 << 2;
    }
}

wire_enum! {
    /// What the fixed-lag smoother made of frame `k − lag`.
    SmoothingStatus, "smoothing" {
        /// No smoother runs (lag 0, or a sensor set without a steady state to smooth from):
        /// the smoothed fields are NaN.
        Off = 0 => "off",
        /// The smoother's window is still filling: no frame `k − lag` yet.
        Filling = 1 => "filling",
        /// Frame `k − lag` came out unsmoothed (a start, a gap, a reset, a gain not yet
        /// steady): the fields hold the filter's own estimate of it.
        Unsmoothed = 2 => "unsmoothed",
        /// Frame `k − lag` came out smoothed.
        Smoothed = 3 => "smoothed",
    }
}

/// The fixed-lag smoothed estimate of frame `seq` = k − `lag`, known at frame k.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
pub struct SmoothedForces {
    /// Seq of the frame it describes (k − lag).
    pub seq: u64,
    /// Sample time of that frame (s).
    pub t: f64,
    /// The smoother's lag (frames); 0 without a smoother.
    pub lag: u32,
    /// [`SmoothingStatus`].
    pub status: u32,
    /// Lumped lateral force F per wheelset (N).
    pub force: [f64; N_WHEELSETS],
    /// Lumped yaw moment M per wheelset (N m).
    pub moment: [f64; N_WHEELSETS],
    /// Lateral creepage ẏ/V − ψ per wheelset.
    pub creepage: [f64; N_WHEELSETS],
}

impl SmoothedForces {
    /// No smoother.
    pub const OFF: SmoothedForces = SmoothedForces {
        seq: 0,
        t: f64::NAN,
        lag: 0,
        status: SmoothingStatus::Off as u32,
        force: [f64::NAN; N_WHEELSETS],
        moment: [f64::NAN; N_WHEELSETS],
        creepage: [f64::NAN; N_WHEELSETS],
    };

    /// The status (an unknown value reads as [`SmoothingStatus::Off`]).
    pub fn status(&self) -> SmoothingStatus {
        SmoothingStatus::from_wire(self.status).unwrap_or(SmoothingStatus::Off)
    }
}

/// The longitudinal estimate per axle: creep force, mean creepage, calibration and wear
/// number (MODEL.md §10–§13). NaN where [`EstimateHealth::LONGITUDINAL_UNOBSERVED`] is set.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
pub struct LongitudinalEstimate {
    /// Longitudinal creep force F_x per axle, both wheels (N; + traction).
    pub force: [f64; N_WHEELSETS],
    /// Standard deviation of F_x (N).
    pub force_sd: [f64; N_WHEELSETS],
    /// Mean longitudinal creepage ξ̄_x per axle; at the nominal radius where the axle is
    /// [`AxleHealth::NOT_CALIBRATED`].
    pub creepage: [f64; N_WHEELSETS],
    /// Standard deviation of ξ̄_x (without the radius's error where not calibrated).
    pub creepage_sd: [f64; N_WHEELSETS],
    /// Each axle's rolling radius in the ground-speed reference's units over the nominal r0,
    /// r_w (1 + k) / r0 (calibration; NaN until the axle has rolled free for a second).
    pub radius_ratio: [f64; N_WHEELSETS],
    /// Scale of the ground-speed reference against the position fixes.
    pub speed_scale: f64,
    /// Bit w set when axle w's calibration has converged (σ within 2.5e-5 of the radius).
    pub calibrated: u32,
    /// [`AxleHealth`] bits of each axle.
    pub axle_health: [u8; N_WHEELSETS],
    /// Wear number Tγ per wheelset, both wheels (J/m).
    pub wear_number: [f64; N_WHEELSETS],
    /// Standard deviation of each bogie's summed F_x (N): front FF + FR, rear RF + RR, their
    /// errors' correlation included. Where a bogie's two axles see the same torque only the
    /// sum of their torque gains is learnt: each axle's σ then carries the unlearnt split,
    /// which cancels in the sum, so this is far below either axle's σ. NaN where either
    /// axle has no force.
    pub bogie_force_sd: [f64; N_BOGIES],
}

impl LongitudinalEstimate {
    /// Axle `w`'s health (unknown bits dropped).
    pub fn axle_health(&self, w: usize) -> AxleHealth {
        AxleHealth::from_bits_truncate(self.axle_health[w])
    }

    /// Not observed.
    pub const UNOBSERVED: LongitudinalEstimate = LongitudinalEstimate {
        force: [f64::NAN; N_WHEELSETS],
        force_sd: [f64::NAN; N_WHEELSETS],
        creepage: [f64::NAN; N_WHEELSETS],
        creepage_sd: [f64::NAN; N_WHEELSETS],
        radius_ratio: [f64::NAN; N_WHEELSETS],
        speed_scale: f64::NAN,
        calibrated: 0,
        axle_health: [0; N_WHEELSETS],
        wear_number: [f64::NAN; N_WHEELSETS],
        bogie_force_sd: [f64::NAN; N_BOGIES],
    };
}

/// The estimate after one frame.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("creepforce::ForceEstimate::v4")]
pub struct ForceEstimate {
    /// [`crate::WIRE_VERSION`].
    pub version: u32,
    /// [`EstimateHealth`] bits.
    pub health: u32,
    /// Seq of the source frame.
    pub seq: u64,
    /// Sample time of the source frame (s).
    pub t: f64,
    /// CLOCK_MONOTONIC publish time of the source frame (ns).
    pub frame_publish_ns: u64,
    /// CLOCK_MONOTONIC time the estimator received the frame (ns).
    pub receive_ns: u64,
    /// CLOCK_MONOTONIC time the estimate was published (ns).
    pub publish_ns: u64,
    /// Speed (m/s).
    pub speed: f64,
    /// Track position (m), NaN when unknown.
    pub position: f64,
    /// Standard deviation of the position (m), NaN when unknown.
    pub position_sd: f64,
    /// Lumped lateral force F per wheelset (N).
    pub force: [f64; N_WHEELSETS],
    /// Lumped yaw moment M per wheelset (N m).
    pub moment: [f64; N_WHEELSETS],
    /// Standard deviation of F (N).
    pub force_sd: [f64; N_WHEELSETS],
    /// Standard deviation of M (N m).
    pub moment_sd: [f64; N_WHEELSETS],
    /// Lateral creepage ẏ/V − ψ per wheelset.
    pub creepage: [f64; N_WHEELSETS],
    /// Estimated mechanical states (eq 55 order).
    pub states: [f64; N_MECH],
    /// The smoothed estimate of an earlier frame.
    pub smoothed: SmoothedForces,
    /// The longitudinal estimate.
    pub longitudinal: LongitudinalEstimate,
    /// Frames received so far.
    pub frames_received: u64,
    /// Frames missing (sequence gaps) so far.
    pub frames_missing: u64,
    /// Channels rejected (invalid or non-finite) so far.
    pub channels_rejected: u64,
    /// Filter resets so far.
    pub resets: u64,
    /// [`EstimateFlags`] bits.
    pub flags: u32,
    /// Reserved, zero.
    pub reserved: u32,
    /// Checksum of the installed route file the position refers to; 0 without a route.
    pub route_checksum: u64,
    /// Identifies one run of the estimator (changes on restart).
    pub estimator_epoch: u64,
}

impl ForceEstimate {
    /// An estimate with no data: every value NaN or zero, flags and health empty.
    pub const EMPTY: ForceEstimate = ForceEstimate {
        version: crate::WIRE_VERSION,
        health: 0,
        seq: 0,
        t: f64::NAN,
        frame_publish_ns: 0,
        receive_ns: 0,
        publish_ns: 0,
        speed: f64::NAN,
        position: f64::NAN,
        position_sd: f64::NAN,
        force: [f64::NAN; N_WHEELSETS],
        moment: [f64::NAN; N_WHEELSETS],
        force_sd: [f64::NAN; N_WHEELSETS],
        moment_sd: [f64::NAN; N_WHEELSETS],
        creepage: [f64::NAN; N_WHEELSETS],
        states: [f64::NAN; N_MECH],
        smoothed: SmoothedForces::OFF,
        longitudinal: LongitudinalEstimate::UNOBSERVED,
        frames_received: 0,
        frames_missing: 0,
        channels_rejected: 0,
        resets: 0,
        flags: 0,
        reserved: 0,
        route_checksum: 0,
        estimator_epoch: 0,
    };

    /// The health (unknown bits dropped).
    pub fn health(&self) -> EstimateHealth {
        EstimateHealth::from_bits_truncate(self.health)
    }

    /// The flags (unknown bits dropped).
    pub fn flags(&self) -> EstimateFlags {
        EstimateFlags::from_bits_truncate(self.flags)
    }

    /// A sample that is only a flag (heartbeat, end of stream) after `seq`.
    pub fn signal(flags: EstimateFlags, seq: u64, t: f64, epoch: u64) -> Self {
        ForceEstimate {
            flags: flags.bits(),
            seq,
            t,
            estimator_epoch: epoch,
            ..ForceEstimate::EMPTY
        }
    }
}
