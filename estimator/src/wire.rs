//! The estimate on the wire: [`Estimate`] to and from `shm_types::ForceEstimate`, the one
//! place that maps the two, so that what the estimator publishes is what the monitor (and its
//! smoother) reads back.

use shm_types::{ForceEstimate, WIRE_VERSION};

use crate::estimate::{Counters, Estimate};

/// The wire form of `e`, estimated from the frame published at `frame_publish_ns` and received
/// at `receive_ns` (CLOCK_MONOTONIC ns) by the estimator run `epoch`. `publish_ns` and `flags`
/// are left 0 for the caller.
pub fn to_wire(e: &Estimate, frame_publish_ns: u64, receive_ns: u64, epoch: u64) -> ForceEstimate {
    ForceEstimate {
        version: WIRE_VERSION,
        health: e.health,
        seq: e.seq,
        t: e.t,
        frame_publish_ns,
        receive_ns,
        publish_ns: 0,
        speed: e.speed,
        position: e.position,
        force: e.force,
        moment: e.moment,
        force_sd: e.force_sd,
        moment_sd: e.moment_sd,
        creepage: e.creepage,
        states: e.states,
        frames_received: e.counters.frames,
        frames_missing: e.counters.gap_frames,
        channels_rejected: e.counters.invalid_channels,
        resets: e.counters.resets,
        flags: 0,
        reserved: 0,
        estimator_epoch: epoch,
    }
}

/// The estimate a wire sample carries. The wire has no count of sequence restarts, so
/// `counters.restarts` is 0.
pub fn from_wire(w: &ForceEstimate) -> Estimate {
    Estimate {
        seq: w.seq,
        t: w.t,
        speed: w.speed,
        position: w.position,
        force: w.force,
        moment: w.moment,
        force_sd: w.force_sd,
        moment_sd: w.moment_sd,
        creepage: w.creepage,
        states: w.states,
        health: w.health,
        counters: Counters {
            frames: w.frames_received,
            gap_frames: w.frames_missing,
            invalid_channels: w.channels_rejected,
            resets: w.resets,
            restarts: 0,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vehicle_model::body::N_MECH;

    #[test]
    fn an_estimate_survives_the_wire_bit_for_bit() {
        let v = |i: usize| (i as f64 + 0.5).sqrt() * 1e-3;
        let e = Estimate {
            seq: 12_345,
            t: 12.345,
            speed: 19.75,
            position: f64::NAN,
            force: std::array::from_fn(|i| 1e3 * v(i)),
            moment: std::array::from_fn(|i| -2e3 * v(i + 4)),
            force_sd: std::array::from_fn(|i| v(i + 8)),
            moment_sd: std::array::from_fn(|i| v(i + 12)),
            creepage: std::array::from_fn(|i| 1e-4 * v(i + 16)),
            states: std::array::from_fn::<f64, N_MECH, _>(|i| v(i + 20)),
            health: 0b101,
            counters: Counters {
                frames: 12_346,
                gap_frames: 3,
                invalid_channels: 7,
                resets: 1,
                restarts: 0,
            },
        };
        let w = to_wire(&e, 11, 22, 33);
        assert_eq!(
            (w.frame_publish_ns, w.receive_ns, w.estimator_epoch),
            (11, 22, 33)
        );
        let back = from_wire(&w);
        assert!(back.position.is_nan());
        let same = |a: &Estimate| Estimate {
            position: 0.0,
            ..*a
        };
        assert_eq!(same(&back), same(&e));
    }
}
