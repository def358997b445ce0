//! Sensor frames: gateway → estimator.

use iceoryx2::prelude::ZeroCopySend;

/// Most channels in a frame: room for the full-state set with the longitudinal channels
/// (28 + 15) and the on-board set (29).
pub const MAX_CHANNELS: usize = 48;

bitflags::bitflags! {
    /// Flags of a [`SensorFrame`].
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
    pub struct FrameFlags: u32 {
        /// The last frame of a finite source (replay or simulation); carries no data.
        const END_OF_STREAM = 1 << 0;
        /// The source is a replay that waits for room rather than drop a frame: every
        /// stage downstream should do the same (backpressure through the whole pipeline).
        /// Live sources never set it and never block.
        const LOSSLESS = 1 << 1;
    }
}

/// One sensor frame.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("creepforce::SensorFrame::v2")]
pub struct SensorFrame {
    /// [`crate::WIRE_VERSION`].
    pub version: u32,
    /// Sensor set id (`vehicle_model::SensorSet::id`: 1 full-state, 2 inertial).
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
    pub valid: u64,
    /// [`FrameFlags`] bits.
    pub flags: u32,
    /// Reserved, zero.
    pub reserved: u32,
    /// Identifies one run of the gateway (changes on restart).
    pub source_epoch: u64,
    /// Channel values in the sensor set's order (SI); unused channels 0.
    pub values: [f64; MAX_CHANNELS],
}

impl SensorFrame {
    /// The flags (unknown bits dropped).
    pub fn flags(&self) -> FrameFlags {
        FrameFlags::from_bits_truncate(self.flags)
    }

    /// An end-of-stream frame after `seq`, at `t`.
    pub fn end_of_stream(seq: u64, t: f64, source_epoch: u64) -> Self {
        SensorFrame {
            version: crate::WIRE_VERSION,
            sensor_set: 0,
            seq,
            t,
            publish_ns: 0,
            speed: f64::NAN,
            position: f64::NAN,
            valid: 0,
            flags: FrameFlags::END_OF_STREAM.bits(),
            reserved: 0,
            source_epoch,
            values: [0.0; MAX_CHANNELS],
        }
    }
}
