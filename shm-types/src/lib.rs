//! The wire contract shared by `sensor-gateway`, `estimator` and `adhesion-monitor`.
//!
//! Every payload is `#[repr(C)]`, fixed-size, derives iceoryx2's `ZeroCopySend` with an
//! explicit, versioned `type_name` (so separately built binaries agree), and starts with a
//! `version` field. Times are CLOCK_MONOTONIC nanoseconds (system-wide, so comparable across
//! processes); physical values are SI.

use iceoryx2::prelude::ZeroCopySend;

pub mod ipc;
pub mod os;

/// Version of the wire types; bump on any layout change (the type names change with it).
pub const WIRE_VERSION: u32 = 1;

/// Most channels in a frame (the full-state set).
pub const MAX_CHANNELS: usize = 28;

/// Frame flag: the last frame of a finite source (replay or simulation); carries no data.
pub const FRAME_END_OF_STREAM: u32 = 1 << 0;

/// One sensor frame.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("creepforce::SensorFrame::v1")]
pub struct SensorFrame {
    /// [`WIRE_VERSION`].
    pub version: u32,
    /// Sensor set id: 1 full-state, 2 inertial.
    pub sensor_set: u32,
    /// Frame sequence number (consecutive; gaps are lost frames).
    pub seq: u64,
    /// Sample time (s).
    pub t: f64,
    /// CLOCK_MONOTONIC time at publication (ns).
    pub publish_ns: u64,
    /// Forward speed (m/s), NaN when unknown.
    pub speed: f64,
    /// Track position of the body centre (m), NaN when unknown.
    pub position: f64,
    /// Bit i set when channel i is valid.
    pub valid: u32,
    /// Flags ([`FRAME_END_OF_STREAM`]).
    pub flags: u32,
    /// Identifies one run of the gateway (changes on restart).
    pub source_epoch: u64,
    /// Channel values in the sensor set's order (SI).
    pub values: [f64; MAX_CHANNELS],
}

/// Estimate flag: a heartbeat without a new frame.
pub const ESTIMATE_HEARTBEAT: u32 = 1 << 0;
/// Estimate flag: the frame source ended; the stream ends here.
pub const ESTIMATE_END_OF_STREAM: u32 = 1 << 1;

/// The estimate after one frame.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("creepforce::ForceEstimate::v1")]
pub struct ForceEstimate {
    /// [`WIRE_VERSION`].
    pub version: u32,
    /// Estimator health flags (see `estimator::health`).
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
    /// Lumped lateral force F per wheelset (N).
    pub force: [f64; 4],
    /// Lumped yaw moment M per wheelset (N m).
    pub moment: [f64; 4],
    /// Standard deviation of F (N).
    pub force_sd: [f64; 4],
    /// Standard deviation of M (N m).
    pub moment_sd: [f64; 4],
    /// Lateral creepage ẏ/V − ψ per wheelset.
    pub creepage: [f64; 4],
    /// Estimated mechanical states (eq 55 order).
    pub states: [f64; 28],
    /// Frames received so far.
    pub frames_received: u64,
    /// Frames missing (sequence gaps) so far.
    pub frames_missing: u64,
    /// Channels rejected (invalid or non-finite) so far.
    pub channels_rejected: u64,
    /// Filter resets so far.
    pub resets: u64,
    /// Flags ([`ESTIMATE_HEARTBEAT`], [`ESTIMATE_END_OF_STREAM`]).
    pub flags: u32,
    /// Reserved, zero.
    pub reserved: u32,
    /// Identifies one run of the estimator (changes on restart).
    pub estimator_epoch: u64,
}

/// An alert event.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("creepforce::AdhesionAlert::v1")]
pub struct AdhesionAlert {
    /// [`WIRE_VERSION`].
    pub version: u32,
    /// Alert kind: 1 `LOW_ADHESION`, 2 `ESTIMATOR_STALE`, 3 `SENSOR_STALE`.
    pub kind: u32,
    /// 1 raised, 2 updated, 3 cleared.
    pub state: u32,
    /// Adhesion level: 0 dry, 1 wet, 2 low, 3 very low.
    pub level: u32,
    /// Event number within the monitor's run.
    pub id: u64,
    /// Seq of the triggering estimate.
    pub seq: u64,
    /// Time of the triggering estimate (s).
    pub t: f64,
    /// Along-track position (m).
    pub position: f64,
    /// Confidence (0–1).
    pub confidence: f64,
    /// Bit w set for each wheelset (FF, FR, RF, RR) that points to low adhesion (its own
    /// window fit or its own evidence; see `adhesion_monitor::AlertEvent::wheelsets`).
    pub wheelsets: u32,
    /// Reserved, zero.
    pub reserved: u32,
    /// CLOCK_MONOTONIC time of the decision (ns).
    pub decision_ns: u64,
}

/// The kinds of service.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stream {
    /// Sensor frames.
    Frames,
    /// Force estimates.
    Estimates,
    /// Alerts.
    Alerts,
}

/// Service name of a stream for a vehicle: `train/<vehicle id>/frames|estimates|alerts`.
/// The publish–subscribe service and its wake-up event service share the name.
pub fn service_name(vehicle_id: &str, stream: Stream) -> String {
    let s = match stream {
        Stream::Frames => "frames",
        Stream::Estimates => "estimates",
        Stream::Alerts => "alerts",
    };
    format!("train/{vehicle_id}/{s}")
}

/// Buffer settings every process uses for a service (they must agree to open it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ServiceSettings {
    /// Samples each subscriber can hold: at 1 kHz, 4096 frames is 4 s of stall.
    pub subscriber_buffer: usize,
    /// Most publishers (a restarted process may briefly overlap its dead predecessor).
    pub max_publishers: usize,
    /// Most subscribers (monitors, recorders, tests).
    pub max_subscribers: usize,
    /// Most nodes.
    pub max_nodes: usize,
}

/// The default settings of a stream.
pub const fn settings(stream: Stream) -> ServiceSettings {
    match stream {
        Stream::Frames | Stream::Estimates => ServiceSettings {
            subscriber_buffer: 4096,
            max_publishers: 2,
            max_subscribers: 8,
            max_nodes: 16,
        },
        Stream::Alerts => ServiceSettings {
            subscriber_buffer: 256,
            max_publishers: 2,
            max_subscribers: 8,
            max_nodes: 16,
        },
    }
}

/// CLOCK_MONOTONIC now (ns): one system-wide clock, so stamps compare across processes.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    if rc != 0 {
        return 0;
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

impl SensorFrame {
    /// The wire form of a frame.
    pub fn from_frame(
        f: &vehicle_model::sensors::Frame,
        sensors: vehicle_model::SensorSet,
        source_epoch: u64,
    ) -> Self {
        SensorFrame {
            version: WIRE_VERSION,
            sensor_set: sensors.id() as u32,
            seq: f.seq,
            t: f.t,
            publish_ns: 0,
            speed: f.speed,
            position: f.position,
            valid: f.valid,
            flags: 0,
            source_epoch,
            values: f.values,
        }
    }

    /// The frame it carries, and its sensor set (`None` for an unknown id).
    pub fn to_frame(
        &self,
    ) -> (
        vehicle_model::sensors::Frame,
        Option<vehicle_model::SensorSet>,
    ) {
        let frame = vehicle_model::sensors::Frame {
            seq: self.seq,
            t: self.t,
            speed: self.speed,
            position: self.position,
            values: self.values,
            valid: self.valid,
        };
        (
            frame,
            vehicle_model::SensorSet::from_id(self.sensor_set as u8),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, offset_of, size_of};

    #[test]
    fn layouts_are_fixed() {
        assert_eq!(size_of::<SensorFrame>(), 288);
        assert_eq!(align_of::<SensorFrame>(), 8);
        assert_eq!(offset_of!(SensorFrame, seq), 8);
        assert_eq!(offset_of!(SensorFrame, source_epoch), 56);
        assert_eq!(offset_of!(SensorFrame, values), 64);
        assert_eq!(size_of::<ForceEstimate>(), 496);
        assert_eq!(offset_of!(ForceEstimate, force), 64);
        assert_eq!(offset_of!(ForceEstimate, states), 224);
        assert_eq!(offset_of!(ForceEstimate, flags), 480);
        assert_eq!(offset_of!(ForceEstimate, estimator_epoch), 488);
        assert_eq!(size_of::<AdhesionAlert>(), 72);
        assert_eq!(offset_of!(AdhesionAlert, decision_ns), 64);
    }

    #[test]
    fn type_names_are_explicit_and_versioned() {
        use iceoryx2::prelude::ZeroCopySend;
        assert_eq!(
            unsafe { SensorFrame::type_name() },
            "creepforce::SensorFrame::v1"
        );
        assert_eq!(
            unsafe { ForceEstimate::type_name() },
            "creepforce::ForceEstimate::v1"
        );
        assert_eq!(
            unsafe { AdhesionAlert::type_name() },
            "creepforce::AdhesionAlert::v1"
        );
        assert_eq!(service_name("42", Stream::Frames), "train/42/frames");
    }

    #[test]
    fn monotonic_clock_advances() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(a > 0 && b >= a);
    }
}
