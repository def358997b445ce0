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
        /// No judgement: the sensors give no answer here.
        Unknown = 255 => "unknown",
    }
}

impl AdhesionLevel {
    /// Whether the level holds `other` (a pair holds its two members; a level itself).
    pub fn holds(self, other: AdhesionLevel) -> bool {
        use AdhesionLevel::*;
        self == other
            || matches!(
                (self, other),
                (DryOrWet, Dry) | (DryOrWet, Wet) | (LowOrVeryLow, Low) | (LowOrVeryLow, VeryLow)
            )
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
    /// The mask of wheelset index `w` (0–3).
    pub fn of(w: usize) -> Self {
        WheelsetMask::from_bits_truncate(1 << w)
    }
}

/// An alert event.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("creepforce::AdhesionAlert::v2")]
pub struct AdhesionAlert {
    /// [`crate::WIRE_VERSION`].
    pub version: u32,
    /// [`AlertKind`].
    pub kind: u32,
    /// [`AlertState`].
    pub state: u32,
    /// [`AdhesionLevel`].
    pub level: u32,
    /// Event number within the monitor's run (kept over restarts with an id file).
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
    /// Reserved, zero.
    pub reserved: u32,
    /// CLOCK_MONOTONIC time of the decision (ns).
    pub decision_ns: u64,
    /// Checksum of the installed route the positions refer to; 0 without a route.
    pub route_checksum: u64,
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

    /// The wheelsets (unknown bits dropped).
    pub fn wheelsets(&self) -> WheelsetMask {
        WheelsetMask::from_bits_truncate(self.wheelsets)
    }
}
