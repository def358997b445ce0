//! The model's types on the wire: a [`Frame`] to `shm_types::SensorFrame` and back, and an
//! adhesion level to the level an alert reports. The one place that maps them (feature
//! `wire`; the model itself knows no wire).

use shm_types::{FrameFlags, SensorFrame, WIRE_VERSION};

use crate::SensorSet;
use crate::sensors::{Frame, MAX_CHANNELS};

// The model's frame is the wire's, channel for channel.
const _: () = assert!(MAX_CHANNELS == shm_types::MAX_CHANNELS);

/// Why a wire frame is not a frame of this model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FrameWireError {
    /// Another version of the contract.
    #[error("wire version {0}, this build reads {WIRE_VERSION}")]
    Version(u32),
    /// An unknown sensor set id.
    #[error("unknown sensor set id {0}")]
    SensorSet(u32),
}

impl Frame {
    /// The wire form of this frame of `sensors`, from the source run `source_epoch`, with
    /// `flags`. `publish_ns` is left 0 for the publisher.
    pub fn to_wire(&self, sensors: SensorSet, source_epoch: u64, flags: FrameFlags) -> SensorFrame {
        let mut values = [0.0; shm_types::MAX_CHANNELS];
        values[..MAX_CHANNELS].copy_from_slice(&self.values);
        SensorFrame {
            version: WIRE_VERSION,
            sensor_set: u32::from(sensors.id()),
            seq: self.seq,
            t: self.t,
            publish_ns: 0,
            speed: self.speed,
            position: self.position,
            valid: self.valid,
            flags: flags.bits(),
            reserved: 0,
            source_epoch,
            values,
        }
    }

    /// The frame a wire sample carries, and its sensor set. Channels past this model's
    /// [`MAX_CHANNELS`] (today the wire's own) are not read.
    pub fn from_wire(w: &SensorFrame) -> Result<(Frame, SensorSet), FrameWireError> {
        if w.version != WIRE_VERSION {
            return Err(FrameWireError::Version(w.version));
        }
        let set = u8::try_from(w.sensor_set)
            .ok()
            .and_then(SensorSet::from_id)
            .ok_or(FrameWireError::SensorSet(w.sensor_set))?;
        let mut values = [0.0; MAX_CHANNELS];
        values.copy_from_slice(&w.values[..MAX_CHANNELS]);
        let frame = Frame {
            seq: w.seq,
            t: w.t,
            speed: w.speed,
            position: w.position,
            values,
            valid: w.valid & ((1u64 << MAX_CHANNELS) - 1),
        };
        Ok((frame, set))
    }
}

impl From<crate::AdhesionLevel> for shm_types::AdhesionLevel {
    fn from(l: crate::AdhesionLevel) -> Self {
        match l {
            crate::AdhesionLevel::Dry => shm_types::AdhesionLevel::Dry,
            crate::AdhesionLevel::Wet => shm_types::AdhesionLevel::Wet,
            crate::AdhesionLevel::Low => shm_types::AdhesionLevel::Low,
            crate::AdhesionLevel::VeryLow => shm_types::AdhesionLevel::VeryLow,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_model_levels_keep_their_names_on_the_wire() {
        for l in crate::AdhesionLevel::ALL {
            assert_eq!(shm_types::AdhesionLevel::from(l).name(), l.name());
        }
    }

    #[test]
    fn a_frame_survives_the_wire_bit_for_bit() {
        let values: Vec<f64> = (0..MAX_CHANNELS)
            .map(|i| {
                if i == 5 {
                    f64::NAN
                } else {
                    (i as f64 + 0.5).sqrt() * 1e-3
                }
            })
            .collect();
        let f = Frame::new(77, 0.077, f64::NAN, f64::NAN, &values);
        assert!(
            f.is_valid(MAX_CHANNELS - 1),
            "all 48 channels and a 64-bit mask"
        );
        let w = f.to_wire(SensorSet::Onboard, 9, FrameFlags::LOSSLESS);
        assert_eq!(w.flags(), FrameFlags::LOSSLESS);
        let (back, set) = Frame::from_wire(&w).expect("a frame of this model");
        assert_eq!(set, SensorSet::Onboard);
        assert!(back.speed.is_nan() && back.position.is_nan());
        assert_eq!(back.valid, f.valid);
        assert_eq!(back.valid & (1 << 5), 0);
        for i in (0..MAX_CHANNELS).filter(|&i| i != 5) {
            assert_eq!(back.values[i].to_bits(), f.values[i].to_bits());
        }
        let mut other = w;
        other.version = 1;
        assert_eq!(Frame::from_wire(&other), Err(FrameWireError::Version(1)));
        other = w;
        other.sensor_set = 9;
        assert_eq!(Frame::from_wire(&other), Err(FrameWireError::SensorSet(9)));
    }
}
