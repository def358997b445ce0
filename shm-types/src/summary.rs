//! Segment summaries: monitor → fleet uplink. What the vehicle's wheelsets were judged on one
//! segment of the route (100 m by default) once the last of them has left it.

use iceoryx2::prelude::ZeroCopySend;

use crate::alert::{AdhesionLevel, TravelDirection};

/// One segment's summary of the per-wheelset judgements.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("creepforce::AdhesionSummary::v1")]
pub struct AdhesionSummary {
    /// [`crate::WIRE_VERSION`].
    pub version: u32,
    /// [`AdhesionLevel`] judged in most wheelset-windows on the segment; `unknown` when no
    /// wheelset was judged there.
    pub level: u32,
    /// Number within the monitor's run: 1, 2, … in the order emitted.
    pub seq: u64,
    /// Start of the segment along the route (m).
    pub start_m: f64,
    /// End of the segment (m).
    pub end_m: f64,
    /// Mean confidence of the windows at `level` (0–1); NaN when unknown.
    pub confidence: f64,
    /// Mean μ estimate of those windows; NaN when unknown.
    pub mu: f64,
    /// Lowest lower end of their μ bands; NaN when unknown.
    pub mu_low: f64,
    /// Highest upper end of their μ bands; NaN when none has one.
    pub mu_high: f64,
    /// Wheelset-windows judged on the segment (one wheelset over one judgement window).
    pub judged: u32,
    /// Wheelset-windows there that were `unknown`.
    pub unknown: u32,
    /// Wheelset-windows at `level`.
    pub at_level: u32,
    /// [`TravelDirection`] when the last wheelset left it.
    pub direction: u32,
    /// Time of the first and the last window on the segment (s, the estimates' clock).
    pub t_first: f64,
    /// See `t_first`.
    pub t_last: f64,
    /// CLOCK_MONOTONIC time the summary was made (ns).
    pub decision_ns: u64,
    /// Checksum of the installed route the positions refer to.
    pub route_checksum: u64,
}

impl AdhesionSummary {
    /// The level.
    pub fn level(&self) -> Result<AdhesionLevel, crate::UnknownValue> {
        AdhesionLevel::from_wire(self.level)
    }

    /// The direction of travel.
    pub fn direction(&self) -> Result<TravelDirection, crate::UnknownValue> {
        TravelDirection::from_wire(self.direction)
    }
}
