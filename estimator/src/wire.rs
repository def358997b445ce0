//! The estimate on the wire: an [`Estimate`] and the smoothed estimate of an earlier frame
//! to `shm_types::ForceEstimate`, the one place that maps them. The estimates file holds the
//! same record (`run_files::estimates`), so a recorded run and a replayed one compare bit
//! for bit.

use shm_types::{
    EstimateHealth, ForceEstimate, LongitudinalEstimate, SmoothedForces, SmoothingStatus,
    WIRE_VERSION,
};

use crate::estimate::Estimate;
use crate::smoother::SmoothedEstimate;

/// What the smoother gave at this frame: nothing (no smoother), nothing yet (its window is
/// filling), or the estimate of frame k − `lag`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Smoothing {
    /// No smoother runs.
    Off,
    /// A smoother of `lag` frames whose window is still filling.
    Filling {
        /// Lag (frames).
        lag: usize,
    },
    /// The output for frame k − `lag`.
    Output {
        /// Lag (frames).
        lag: usize,
        /// The smoothed (or passed-on) estimate.
        estimate: SmoothedEstimate,
    },
}

impl Smoothing {
    /// Its wire form.
    pub fn to_wire(&self) -> SmoothedForces {
        match *self {
            Smoothing::Off => SmoothedForces::OFF,
            Smoothing::Filling { lag } => SmoothedForces {
                lag: lag as u32,
                status: SmoothingStatus::Filling.to_wire(),
                ..SmoothedForces::OFF
            },
            Smoothing::Output { lag, estimate: s } => SmoothedForces {
                seq: s.seq,
                t: s.t,
                lag: lag as u32,
                status: if s.smoothed {
                    SmoothingStatus::Smoothed
                } else {
                    SmoothingStatus::Unsmoothed
                }
                .to_wire(),
                force: s.force,
                moment: s.moment,
                creepage: s.creepage,
            },
        }
    }
}

/// The wire form of `e` with the smoother's output at its frame. Time stamps, flags, the
/// epoch and the route checksum are left 0 for the caller; the longitudinal estimate is not
/// computed by this filter (NaN, flagged [`EstimateHealth::LONGITUDINAL_UNOBSERVED`] and
/// [`EstimateHealth::WEAR_NUMBER_UNOBSERVED`]): the stage fills it for the onboard set
/// ([`crate::longitudinal`]).
pub fn to_wire(e: &Estimate, smoothing: &Smoothing) -> ForceEstimate {
    ForceEstimate {
        version: WIRE_VERSION,
        health: (e.health
            | EstimateHealth::LONGITUDINAL_UNOBSERVED
            | EstimateHealth::WEAR_NUMBER_UNOBSERVED)
            .bits(),
        seq: e.seq,
        t: e.t,
        frame_publish_ns: 0,
        receive_ns: 0,
        publish_ns: 0,
        speed: e.speed,
        position: e.position,
        position_sd: f64::NAN,
        force: e.force,
        moment: e.moment,
        force_sd: e.force_sd,
        moment_sd: e.moment_sd,
        creepage: e.creepage,
        states: e.states,
        smoothed: smoothing.to_wire(),
        longitudinal: LongitudinalEstimate::UNOBSERVED,
        frames_received: e.counters.frames,
        frames_missing: e.counters.gap_frames,
        channels_rejected: e.counters.invalid_channels,
        resets: e.counters.resets,
        flags: 0,
        reserved: 0,
        route_checksum: 0,
        estimator_epoch: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::Counters;
    use vehicle_model::body::N_MECH;

    #[test]
    fn the_wire_carries_the_estimate_and_the_smoothed_one() {
        let v = |i: usize| (i as f64 + 0.5).sqrt() * 1e-3;
        let e = Estimate {
            seq: 12_345,
            t: 12.345,
            speed: 19.75,
            position: 246.9,
            force: std::array::from_fn(|i| 1e3 * v(i)),
            moment: std::array::from_fn(|i| -2e3 * v(i + 4)),
            force_sd: std::array::from_fn(|i| v(i + 8)),
            moment_sd: std::array::from_fn(|i| v(i + 12)),
            creepage: std::array::from_fn(|i| 1e-4 * v(i + 16)),
            states: std::array::from_fn::<f64, N_MECH, _>(|i| v(i + 20)),
            health: EstimateHealth::GAP | EstimateHealth::CONVERGING,
            counters: Counters {
                frames: 12_346,
                gap_frames: 3,
                invalid_channels: 7,
                resets: 1,
                restarts: 0,
            },
        };
        let s = SmoothedEstimate {
            seq: 12_330,
            t: 12.330,
            force: [1.0, 2.0, 3.0, 4.0],
            moment: [5.0, 6.0, 7.0, 8.0],
            creepage: [9e-5; 4],
            smoothed: true,
        };
        let w = to_wire(
            &e,
            &Smoothing::Output {
                lag: 15,
                estimate: s,
            },
        );
        assert_eq!(
            w.health(),
            e.health
                | EstimateHealth::LONGITUDINAL_UNOBSERVED
                | EstimateHealth::WEAR_NUMBER_UNOBSERVED
        );
        assert_eq!(
            (w.seq, w.t, w.force, w.states),
            (e.seq, e.t, e.force, e.states)
        );
        assert_eq!((w.frames_missing, w.channels_rejected), (3, 7));
        assert_eq!(w.smoothed.status(), SmoothingStatus::Smoothed);
        assert_eq!((w.smoothed.seq, w.smoothed.lag), (12_330, 15));
        assert_eq!(w.smoothed.force, s.force);
        let filling = to_wire(&e, &Smoothing::Filling { lag: 15 });
        assert_eq!(filling.smoothed.status(), SmoothingStatus::Filling);
        assert!(filling.smoothed.force[0].is_nan());
        assert_eq!(
            to_wire(&e, &Smoothing::Off).smoothed.status(),
            SmoothingStatus::Off
        );
    }
}
