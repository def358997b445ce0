//! The wire contract shared by `sensor-gateway`, `estimator` and `adhesion-monitor`.
//!
//! Every payload is `#[repr(C)]`, fixed-size, derives iceoryx2's `ZeroCopySend` with an
//! explicit, versioned `type_name` (so separately built binaries agree), and starts with a
//! `version` field. Times are CLOCK_MONOTONIC nanoseconds (system-wide, so comparable across
//! processes); physical values are SI. Fields that carry a set of flags or a choice are plain
//! integers on the wire, read and written through the typed [`bitflags`] sets and enums here
//! ([`FrameFlags`], [`EstimateHealth`], [`EstimateFlags`], [`WheelsetMask`], [`AlertKind`],
//! [`AlertState`], [`AdhesionLevel`], [`JudgementSource`], [`SmoothingStatus`]).
//!
//! Version 2 is planned with the route work: it carries the filtered and the fixed-lag
//! smoothed estimate, room for 48 channels (the on-board set with its tachometers, torques
//! and ground speed), the longitudinal estimate per axle with its calibration and wear
//! number, and an alert with a position span and μ. Fields that a running release does not
//! yet compute are NaN, and a health flag says so.
//!
//! This crate depends on iceoryx2 (for `ZeroCopySend`) and `bitflags` only: it knows nothing
//! of the vehicle model. The conversions between these types and the libraries' own types
//! live in the crates that own those types.

pub mod alert;
pub mod estimate;
pub mod frame;
pub mod service;
pub mod summary;

pub use alert::{
    AdhesionAlert, AdhesionLevel, AlertKind, AlertState, DriverCategory, JudgementSource,
    TravelDirection, UnknownReason, WheelsetMask,
};
pub use estimate::{
    AxleHealth, EstimateFlags, EstimateHealth, ForceEstimate, LongitudinalEstimate, SmoothedForces,
    SmoothingStatus,
};
pub use frame::{FrameFlags, MAX_CHANNELS, SensorFrame};
pub use service::{ServiceSettings, Stream, service_name, settings};
pub use summary::AdhesionSummary;

/// Version of the wire types; bump on any layout change (the type names change with it).
pub const WIRE_VERSION: u32 = 5;

/// Wheelsets per vehicle (FF, FR, RF, RR).
pub const N_WHEELSETS: usize = 4;

/// Bogies per vehicle (front: FF, FR; rear: RF, RR).
pub const N_BOGIES: usize = 2;

/// Mechanical states carried by an estimate (eq 55 order).
pub const N_MECH: usize = 28;

/// A wire value that is not one of its type's values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {value} is not a known value")]
pub struct UnknownValue {
    /// The field.
    pub field: &'static str,
    /// The value found.
    pub value: u32,
}

/// Defines a `#[repr(u32)]` enum with its wire conversions.
macro_rules! wire_enum {
    ($(#[$m:meta])* $name:ident, $field:literal { $($(#[$vm:meta])* $v:ident = $n:literal => $text:literal),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        #[repr(u32)]
        pub enum $name { $($(#[$vm])* $v = $n),+ }

        impl $name {
            /// Every value.
            pub const ALL: &'static [$name] = &[$($name::$v),+];

            /// The value on the wire.
            pub const fn to_wire(self) -> u32 {
                self as u32
            }

            /// The value a wire field holds.
            pub fn from_wire(v: u32) -> Result<Self, $crate::UnknownValue> {
                match v {
                    $($n => Ok($name::$v),)+
                    _ => Err($crate::UnknownValue { field: $field, value: v }),
                }
            }

            /// The name used in files and JSON.
            pub const fn name(self) -> &'static str {
                match self { $($name::$v => $text),+ }
            }

            /// The value of a name (as [`Self::name`] gives it).
            pub fn from_name(s: &str) -> Option<Self> {
                match s { $($text => Some($name::$v),)+ _ => None }
            }
        }

        impl core::fmt::Display for $name {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str(self.name())
            }
        }

        /// As its name.
        impl serde::Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.name())
            }
        }

        /// From its name; any other string is an error that lists the names.
        impl<'de> serde::Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let text = <std::borrow::Cow<'de, str> as serde::Deserialize>::deserialize(d)?;
                $name::from_name(&text).ok_or_else(|| {
                    serde::de::Error::custom(format!(
                        "unknown {} `{text}`; expected one of: {}",
                        $field,
                        [$($text),+].join(", ")
                    ))
                })
            }
        }
    };
}
pub(crate) use wire_enum;

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, offset_of, size_of};

    #[test]
    fn layouts_are_fixed() {
        assert_eq!(size_of::<SensorFrame>(), 456);
        assert_eq!(align_of::<SensorFrame>(), 8);
        assert_eq!(offset_of!(SensorFrame, seq), 8);
        assert_eq!(offset_of!(SensorFrame, source_epoch), 64);
        assert_eq!(offset_of!(SensorFrame, values), 72);
        assert_eq!(size_of::<SmoothedForces>(), 120);
        assert_eq!(size_of::<LongitudinalEstimate>(), 224);
        assert_eq!(offset_of!(ForceEstimate, force), 72);
        assert_eq!(offset_of!(ForceEstimate, states), 232);
        assert_eq!(offset_of!(ForceEstimate, smoothed), 456);
        assert_eq!(offset_of!(ForceEstimate, longitudinal), 576);
        assert_eq!(size_of::<ForceEstimate>(), 856);
        assert_eq!(size_of::<AdhesionAlert>(), 184);
        assert_eq!(offset_of!(AdhesionAlert, wheelset_levels), 112);
        assert_eq!(offset_of!(AdhesionAlert, wheelset_reasons), 128);
        assert_eq!(offset_of!(AdhesionAlert, decision_ns), 144);
        assert_eq!(offset_of!(AdhesionAlert, episode), 160);
        assert_eq!(offset_of!(AdhesionAlert, wheelset_sources), 168);
        assert_eq!(size_of::<AdhesionSummary>(), 112);
        assert_eq!(offset_of!(AdhesionSummary, judged), 64);
        assert_eq!(offset_of!(AdhesionSummary, route_checksum), 104);
    }

    #[test]
    fn type_names_are_explicit_and_versioned() {
        use iceoryx2::prelude::ZeroCopySend;
        assert_eq!(
            unsafe { SensorFrame::type_name() },
            "creepforce::SensorFrame::v2"
        );
        assert_eq!(
            unsafe { ForceEstimate::type_name() },
            "creepforce::ForceEstimate::v4"
        );
        assert_eq!(
            unsafe { AdhesionAlert::type_name() },
            "creepforce::AdhesionAlert::v4"
        );
        assert_eq!(
            unsafe { AdhesionSummary::type_name() },
            "creepforce::AdhesionSummary::v1"
        );
        assert_eq!(service_name("42", Stream::Frames), "train/42/frames");
    }

    #[test]
    fn enums_round_trip_and_reject_unknown_values() {
        for &k in AlertKind::ALL {
            assert_eq!(AlertKind::from_wire(k.to_wire()), Ok(k));
            assert_eq!(AlertKind::from_name(k.name()), Some(k));
        }
        for &s in JudgementSource::ALL {
            assert_eq!(JudgementSource::from_wire(s.to_wire()), Ok(s));
            assert_eq!(JudgementSource::from_name(s.name()), Some(s));
        }
        assert!(JudgementSource::from_wire(5).is_err());
        for &l in AdhesionLevel::ALL {
            assert_eq!(AdhesionLevel::from_wire(l.to_wire()), Ok(l));
            assert!(l.holds(l));
        }
        assert!(AdhesionLevel::DryOrWet.holds(AdhesionLevel::Wet));
        assert!(!AdhesionLevel::DryOrWet.holds(AdhesionLevel::Low));
        assert!(AdhesionLevel::WetOrLow.holds(AdhesionLevel::Low));
        assert!(AdhesionLevel::Unknown.holds(AdhesionLevel::Unknown));
        assert!(!AdhesionLevel::Unknown.holds(AdhesionLevel::Dry));
        assert!(!AdhesionLevel::Dry.holds(AdhesionLevel::Unknown));
        assert!(!AdhesionLevel::Low.holds(AdhesionLevel::LowOrVeryLow));
        for l in AdhesionLevel::ALL {
            assert_eq!(AdhesionLevel::of_members(l.members()), *l);
        }
        // Dry and low are not neighbours: no pair holds them.
        assert_eq!(AdhesionLevel::of_members(0b0101), AdhesionLevel::Unknown);
        assert!(AdhesionLevel::LowOrVeryLow.is_low() && AdhesionLevel::VeryLow.is_low());
        assert!(AdhesionLevel::DryOrWet.is_not_low() && !AdhesionLevel::Unknown.is_not_low());
        assert!(!AdhesionLevel::WetOrLow.is_low() && !AdhesionLevel::WetOrLow.is_not_low());
        assert_eq!(AdhesionLevel::WetOrLow.driver_category(), None);
        assert_eq!(
            AdhesionLevel::LowOrVeryLow.driver_category(),
            Some(DriverCategory::Reportable)
        );
        assert_eq!(
            AdhesionLevel::Wet.driver_category(),
            Some(DriverCategory::Expected)
        );
        assert_eq!(
            AlertState::from_wire(7),
            Err(UnknownValue {
                field: "state",
                value: 7
            })
        );
        assert_eq!(
            WheelsetMask::of(2) | WheelsetMask::of(0),
            WheelsetMask::FF | WheelsetMask::RF
        );
    }
}
