//! Alerts: monitor → train, fleet uplink, recorders.

use iceoryx2::prelude::ZeroCopySend;

use crate::wire_enum;

wire_enum! {
    /// What an alert is about.
    AlertKind, "kind" {
        /// Low adhesion found from the force estimates.
        LowAdhesion = 1 => "LOW_ADHESION",
        /// Nothing, not even a heartbeat, came from the estimator for too long.
        EstimatorStale = 2 => "ESTIMATOR_STALE",
        /// The estimator is alive but no new frame reached it for too long.
        SensorStale = 3 => "SENSOR_STALE",
    }
}

wire_enum! {
    /// Where an alert episode is: raised, updated (any number of times), cleared.
    AlertState, "state" {
        /// The episode starts.
        Raised = 1 => "raised",
        /// The episode goes on with a changed level or wheelsets.
        Updated = 2 => "updated",
        /// The episode ends.
        Cleared = 3 => "cleared",
    }
}

wire_enum! {
    /// The adhesion level an alert or judgement reports: one of the four levels, a pair of
    /// neighbours the evidence cannot separate, or unknown.
    AdhesionLevel, "level" {
        /// Dry rail.
        Dry = 0 => "dry",
        /// Wet rail.
        Wet = 1 => "wet",
        /// Low adhesion (leaf film, contamination).
        Low = 2 => "low",
        /// Very low adhesion.
        VeryLow = 3 => "very_low",
        /// Dry or wet: the evidence does not separate them.
        DryOrWet = 4 => "dry_or_wet",
        /// Low or very low.
        LowOrVeryLow = 5 => "low_or_very_low",
        /// Wet or low.
        WetOrLow = 6 => "wet_or_low",
        /// No judgement: the sensors give no answer here.
        Unknown = 255 => "unknown",
    }
}

impl AdhesionLevel {
    /// Bit k of the levels it holds: dry 1, wet 2, low 4, very low 8; a pair both of its
    /// levels; `unknown` none.
    pub const fn members(self) -> u8 {
        use AdhesionLevel::*;
        match self {
            Dry => 0b0001,
            Wet => 0b0010,
            Low => 0b0100,
            VeryLow => 0b1000,
            DryOrWet => 0b0011,
            WetOrLow => 0b0110,
            LowOrVeryLow => 0b1100,
            Unknown => 0,
        }
    }

    /// The level or pair holding exactly the levels of `members` ([`AdhesionLevel::members`]);
    /// `unknown` for none, for three or more, and for two that are not neighbours.
    pub fn of_members(members: u8) -> Self {
        Self::ALL
            .iter()
            .copied()
            .find(|l| *l != AdhesionLevel::Unknown && l.members() == members)
            .unwrap_or(AdhesionLevel::Unknown)
    }

    /// Whether the level holds `other` (a pair holds its two members; a level itself).
    pub fn holds(self, other: AdhesionLevel) -> bool {
        other == self || (other.members() != 0 && other.members() & !self.members() == 0)
    }

    /// Whether the level is low, very low or their pair: what raises `LOW_ADHESION`.
    pub fn is_low(self) -> bool {
        self.members() != 0 && self.members() & !AdhesionLevel::LowOrVeryLow.members() == 0
    }

    /// Whether the level is dry, wet or their pair: what clears it.
    pub fn is_not_low(self) -> bool {
        self.members() != 0 && self.members() & !AdhesionLevel::DryOrWet.members() == 0
    }

    /// The driver's category of the level: dry rail is good, wet rail expected, low
    /// adhesion reportable; `wet_or_low` and `unknown` have none.
    pub fn driver_category(self) -> Option<DriverCategory> {
        use AdhesionLevel::*;
        match self {
            Dry | DryOrWet => Some(DriverCategory::Good),
            Wet => Some(DriverCategory::Expected),
            Low | VeryLow | LowOrVeryLow => Some(DriverCategory::Reportable),
            WetOrLow | Unknown => None,
        }
    }
}

wire_enum! {
    /// The drivers' categories of rail adhesion: good, expected (wet rail: the timetable
    /// allows for it), reportable (low adhesion: report it to the signaller).
    DriverCategory, "category" {
        /// Good adhesion.
        Good = 1 => "good",
        /// Expected low adhesion (wet rail).
        Expected = 2 => "expected",
        /// Exceptional low adhesion, to be reported.
        Reportable = 3 => "reportable",
    }
}

wire_enum! {
    /// Why a wheelset's adhesion is `unknown`.
    UnknownReason, "reason" {
        /// Judged: not unknown.
        None = 0 => "",
        /// The axle neither brakes nor drives, and the sensor set observes no lateral
        /// creepage (coasting with inertial sensors).
        NoExcitation = 1 => "no_excitation",
        /// The axle's wheel radius is not calibrated: no longitudinal creepage.
        NotCalibrated = 2 => "not_calibrated",
        /// The estimate or the axle is flagged (failed tachometer, missing torque, off the
        /// route, another route, a reset).
        Flagged = 3 => "flagged",
        /// The track under the vehicle curves, where the longitudinal evidence rules out
        /// only the wetter levels, and three or more levels fit (or the curvature is not
        /// known).
        InCurve = 4 => "in_curve",
        /// Below the lowest speed judged.
        Slow = 5 => "slow",
        /// Three or more levels fit as well.
        Ambiguous = 6 => "ambiguous",
    }
}

wire_enum! {
    /// Which evidence a wheelset's judgement rests on.
    JudgementSource, "source" {
        /// None: the wheelset is `unknown`.
        None = 0 => "none",
        /// The axle's own longitudinal force and creepage while it brakes or drives.
        Longitudinal = 1 => "longitudinal",
        /// Its bogie's longitudinal force and creepage, the two axles scored as one point:
        /// neither axle held one level alone.
        Bogie = 2 => "bogie",
        /// The lateral creep forces and creepages (a sensor set that observes them).
        Lateral = 3 => "lateral",
        /// The lateral and the longitudinal evidence, agreeing.
        Both = 4 => "both",
    }
}

wire_enum! {
    /// Which way the vehicle runs along the route's positions when an alert is decided.
    TravelDirection, "direction" {
        /// Not known: at rest, no route, or the paper's tangent runs.
        Unknown = 0 => "unknown",
        /// Towards larger positions (speed > 0).
        Increasing = 1 => "increasing",
        /// Towards smaller positions.
        Decreasing = 2 => "decreasing",
    }
}

impl TravelDirection {
    /// The direction of a speed along the route (m/s): unknown below 0.1 m/s or NaN.
    pub fn of_speed(speed: f64) -> Self {
        if speed > 0.1 {
            TravelDirection::Increasing
        } else if speed < -0.1 {
            TravelDirection::Decreasing
        } else {
            TravelDirection::Unknown
        }
    }
}

bitflags::bitflags! {
    /// A set of wheelsets, bit w for wheelset w in eq 55 order.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
    pub struct WheelsetMask: u32 {
        /// Front bogie, front wheelset.
        const FF = 1 << 0;
        /// Front bogie, rear wheelset.
        const FR = 1 << 1;
        /// Rear bogie, front wheelset.
        const RF = 1 << 2;
        /// Rear bogie, rear wheelset.
        const RR = 1 << 3;
    }
}

impl WheelsetMask {
    /// The wheelsets' names, eq 55 order (the model's `Wheelset::name`).
    pub const NAMES: [&'static str; 4] = ["FF", "FR", "RF", "RR"];

    /// The mask of wheelset index `w` (0–3).
    pub fn of(w: usize) -> Self {
        WheelsetMask::from_bits_truncate(1 << w)
    }

    /// The names of the wheelsets in the set, eq 55 order.
    pub fn names(self) -> Vec<&'static str> {
        (0..Self::NAMES.len())
            .filter(|&w| self.contains(Self::of(w)))
            .map(|w| Self::NAMES[w])
            .collect()
    }
}

/// An alert event.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("creepforce::AdhesionAlert::v4")]
pub struct AdhesionAlert {
    /// [`crate::WIRE_VERSION`].
    pub version: u32,
    /// [`AlertKind`].
    pub kind: u32,
    /// [`AlertState`].
    pub state: u32,
    /// [`AdhesionLevel`].
    pub level: u32,
    /// Event number within the monitor's installation (kept over restarts with an id file):
    /// increasing, never repeated, with gaps after a restart.
    pub id: u64,
    /// Seq of the triggering estimate.
    pub seq: u64,
    /// Time of the triggering estimate (s).
    pub t: f64,
    /// Along-track position of the body centre at the decision (m), NaN when unknown.
    pub position: f64,
    /// Start of the track span the alert is about (m), NaN when unknown.
    pub span_start_m: f64,
    /// End of that span (m), NaN when unknown.
    pub span_end_m: f64,
    /// Standard deviation of the positions (m), NaN when unknown.
    pub position_sd_m: f64,
    /// Confidence (0–1).
    pub confidence: f64,
    /// Adhesion coefficient estimate μ, NaN when unknown.
    pub mu: f64,
    /// Lower end of μ's band, NaN when unknown.
    pub mu_low: f64,
    /// Upper end of μ's band, NaN when unknown.
    pub mu_high: f64,
    /// [`WheelsetMask`] of the wheelsets that point to low adhesion.
    pub wheelsets: u32,
    /// [`TravelDirection`] at the decision.
    pub direction: u32,
    /// Each wheelset's [`AdhesionLevel`] at the decision (eq 55 order); `unknown` where
    /// not judged. On the paper's tangent runs, which alert on the vehicle as a whole, each
    /// wheelset's own best level of the window.
    pub wheelset_levels: [u32; 4],
    /// Each wheelset's [`UnknownReason`] where its level is `unknown`, else 0.
    pub wheelset_reasons: [u32; 4],
    /// CLOCK_MONOTONIC time of the decision (ns).
    pub decision_ns: u64,
    /// Checksum of the installed route the positions refer to; 0 without a route.
    pub route_checksum: u64,
    /// The episode: the `id` of the raise that opened it (raise, updates and clear share
    /// it). An update or clear of an episode raised before the monitor restarted carries
    /// its own id.
    pub episode: u64,
    /// Each wheelset's [`JudgementSource`] at the decision (eq 55 order): its own evidence or
    /// its bogie's; `none` where its level is `unknown` (and on liveness alerts); `lateral`
    /// for a judged wheelset on the paper's tangent runs.
    pub wheelset_sources: [u32; 4],
}

impl AdhesionAlert {
    /// The kind.
    pub fn kind(&self) -> Result<AlertKind, crate::UnknownValue> {
        AlertKind::from_wire(self.kind)
    }

    /// The state.
    pub fn state(&self) -> Result<AlertState, crate::UnknownValue> {
        AlertState::from_wire(self.state)
    }

    /// The level.
    pub fn level(&self) -> Result<AdhesionLevel, crate::UnknownValue> {
        AdhesionLevel::from_wire(self.level)
    }

    /// Wheelset `w`'s level (`w` in 0–3).
    pub fn wheelset_level(&self, w: usize) -> Result<AdhesionLevel, crate::UnknownValue> {
        AdhesionLevel::from_wire(self.wheelset_levels[w])
    }

    /// Wheelset `w`'s judgement source (`w` in 0–3).
    pub fn wheelset_source(&self, w: usize) -> Result<JudgementSource, crate::UnknownValue> {
        JudgementSource::from_wire(self.wheelset_sources[w])
    }

    /// The direction of travel.
    pub fn direction(&self) -> Result<TravelDirection, crate::UnknownValue> {
        TravelDirection::from_wire(self.direction)
    }

    /// The wheelsets (unknown bits dropped).
    pub fn wheelsets(&self) -> WheelsetMask {
        WheelsetMask::from_bits_truncate(self.wheelsets)
    }
}
