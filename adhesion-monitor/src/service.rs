//! The monitor process's work on the estimates stream, free of shared memory, files and
//! clocks: what `adhesion-monitor run` does with each estimate and each liveness tick, in
//! pieces a test can call with its own times. The process shell only moves samples between
//! these and iceoryx2, reads the clock, numbers the alerts and writes the files.

use serde::Serialize;
use shm_types::{
    AdhesionAlert, AdhesionLevel, AlertKind, EstimateFlags, EstimateHealth, ForceEstimate,
    TravelDirection, WIRE_VERSION,
};

use crate::alerts::{AlertEvent, AlertState};
use crate::monitor::Monitor;
use crate::segment_summary::SegmentSummary;

/// When the pipeline counts as stale.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LivenessSettings {
    /// ESTIMATOR_STALE after this long without an estimate or heartbeat (ns).
    pub estimator_stale_ns: u64,
    /// SENSOR_STALE after this long without an estimate of a new frame (ns).
    pub sensor_stale_ns: u64,
}

/// Before the first estimate the estimator is given at least this long to start (ns).
pub const STARTUP_GRACE_NS: u64 = 2_000_000_000;

/// An ESTIMATOR_STALE or SENSOR_STALE alert, raised or cleared.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LivenessEvent {
    /// [`AlertKind::EstimatorStale`] or [`AlertKind::SensorStale`].
    pub kind: AlertKind,
    /// Raised or cleared.
    pub state: AlertState,
    /// Time since the monitor started (s).
    pub t_s: f64,
    /// Seq of the last estimate received (0 before any).
    pub last_seq: u64,
    /// The silence that raised it, or the one that just ended (ms); NaN before any estimate.
    pub silence_ms: f64,
    /// When it was decided (CLOCK_MONOTONIC, ns).
    pub decision_ns: u64,
}

impl LivenessEvent {
    /// The JSON line, numbered `id`, of `episode`: `alert`, `state`, `id`, `episode`, `t_s`,
    /// `last_seq`, `silence_ms`.
    pub fn to_json(&self, id: u64, episode: u64) -> String {
        serde_json::json!({
            "alert": self.kind.name(),
            "state": self.state.name(),
            "id": id,
            "episode": episode,
            "t_s": self.t_s,
            "last_seq": self.last_seq,
            "silence_ms": self.silence_ms,
        })
        .to_string()
    }

    /// The wire form, numbered `id`, of `episode`: no level, position, span or μ.
    pub fn to_wire(&self, id: u64, episode: u64) -> AdhesionAlert {
        AdhesionAlert {
            version: WIRE_VERSION,
            kind: self.kind.to_wire(),
            state: self.state.to_wire(),
            level: AdhesionLevel::Unknown.to_wire(),
            id,
            seq: self.last_seq,
            t: self.t_s,
            position: f64::NAN,
            span_start_m: f64::NAN,
            span_end_m: f64::NAN,
            position_sd_m: f64::NAN,
            confidence: 1.0,
            mu: f64::NAN,
            mu_low: f64::NAN,
            mu_high: f64::NAN,
            wheelsets: 0,
            direction: TravelDirection::Unknown.to_wire(),
            wheelset_levels: [AdhesionLevel::Unknown.to_wire(); 4],
            wheelset_reasons: [0; 4],
            decision_ns: self.decision_ns,
            route_checksum: 0,
            episode,
            wheelset_sources: [0; 4],
        }
    }
}

/// Up to two liveness events (both kinds can clear on one estimate).
pub type LivenessEvents = [Option<LivenessEvent>; 2];

/// What one estimate gave.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EstimateStep {
    /// The estimate's stream is a lossless replay: the alerts outlet follows it.
    pub lossless: bool,
    /// The liveness alerts this estimate cleared.
    pub cleared: LivenessEvents,
    /// An estimate of a frame (not a heartbeat nor the end): its latencies count.
    pub of_frame: bool,
    /// The first estimate whose creepage the sensor set does not measure: warn once that
    /// adhesion cannot be judged from these estimates.
    pub first_unassessable: bool,
    /// The LOW_ADHESION event it caused (id 0: the shell numbers it).
    pub alert: Option<AlertEvent>,
    /// A segment's summary it completed (on a route).
    pub summary: Option<SegmentSummary>,
    /// At the end of the stream: the summaries of the segments still open.
    pub final_summaries: Vec<SegmentSummary>,
}

/// What the stream brought (the `--summary-json` counts).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct StreamCounts {
    /// Estimates of frames received.
    pub estimates_received: u64,
    /// Estimates missing from an estimator's sequence.
    pub estimates_missing: u64,
    /// LOW_ADHESION alerts raised.
    pub alerts_raised: u64,
    /// Liveness alerts raised or cleared.
    pub liveness_events: u64,
    /// Heartbeats received.
    pub heartbeats: u64,
}

/// The monitor process's state: the monitor, the stream followed, the liveness state.
pub struct MonitorService {
    monitor: Monitor,
    liveness: LivenessSettings,
    start_ns: u64,
    /// (estimator epoch, seq) of the last estimate of a frame.
    last_seq: Option<(u64, u64)>,
    end_of_stream: bool,
    last_estimate_ns: Option<u64>,
    last_progress_ns: Option<u64>,
    estimator_stale: bool,
    sensor_stale: bool,
    counts: StreamCounts,
}

impl MonitorService {
    /// A service started at `start_ns` (CLOCK_MONOTONIC).
    pub fn new(monitor: Monitor, liveness: LivenessSettings, start_ns: u64) -> Self {
        MonitorService {
            monitor,
            liveness,
            start_ns,
            last_seq: None,
            end_of_stream: false,
            last_estimate_ns: None,
            last_progress_ns: None,
            estimator_stale: false,
            sensor_stale: false,
            counts: StreamCounts::default(),
        }
    }

    fn liveness_event(&mut self, kind: AlertKind, state: AlertState, now: u64) -> LivenessEvent {
        self.counts.liveness_events += 1;
        let since = if kind == AlertKind::EstimatorStale {
            self.last_estimate_ns
        } else {
            self.last_progress_ns
        };
        LivenessEvent {
            kind,
            state,
            t_s: now.saturating_sub(self.start_ns) as f64 / 1e9,
            last_seq: self.last_seq.map_or(0, |(_, s)| s),
            silence_ms: since.map_or(f64::NAN, |t| now.saturating_sub(t) as f64 / 1e6),
            decision_ns: now,
        }
    }

    /// Take one estimate received at `now_ns`. Liveness is judged by the publishers' own
    /// time stamps, so a monitor that was itself descheduled does not blame a live estimator
    /// or sensor.
    pub fn on_estimate(&mut self, e: &ForceEstimate, now_ns: u64) -> EstimateStep {
        let flags = e.flags();
        let mut step = EstimateStep {
            lossless: flags.contains(EstimateFlags::LOSSLESS),
            ..EstimateStep::default()
        };
        if flags.contains(EstimateFlags::END_OF_STREAM) {
            self.end_of_stream = true;
            step.final_summaries = self.monitor.finish_summaries();
            return step;
        }
        self.last_estimate_ns = Some(self.last_estimate_ns.unwrap_or(0).max(e.publish_ns));
        if self.estimator_stale {
            self.estimator_stale = false;
            step.cleared[0] =
                Some(self.liveness_event(AlertKind::EstimatorStale, AlertState::Cleared, now_ns));
        }
        if flags.contains(EstimateFlags::HEARTBEAT) {
            self.counts.heartbeats += 1;
            return step;
        }
        // Sensor progress: an estimate of a new frame (not a heartbeat). Not the frame's own
        // publish time, which a backpressured replay queues for long.
        self.last_progress_ns = Some(self.last_progress_ns.unwrap_or(0).max(e.publish_ns));
        if self.sensor_stale {
            self.sensor_stale = false;
            step.cleared[1] =
                Some(self.liveness_event(AlertKind::SensorStale, AlertState::Cleared, now_ns));
        }
        self.counts.estimates_received += 1;
        step.of_frame = true;
        step.first_unassessable = e.health().contains(EstimateHealth::CREEPAGE_UNMEASURED)
            && self.monitor.counts().unassessable == 0;
        if let Some((epoch, seq)) = self.last_seq
            && epoch == e.estimator_epoch
            && e.seq > seq + 1
        {
            self.counts.estimates_missing += e.seq - seq - 1;
        }
        self.last_seq = Some((e.estimator_epoch, e.seq));
        let m = self.monitor.push_estimate(e);
        if m.alert
            .as_ref()
            .is_some_and(|a| a.state == AlertState::Raised)
        {
            self.counts.alerts_raised += 1;
        }
        step.alert = m.alert;
        step.summary = m.summary;
        step
    }

    /// The liveness alerts raised by the silence up to `now_ns`.
    pub fn check_liveness(&mut self, now_ns: u64) -> LivenessEvents {
        let mut raised: LivenessEvents = [None, None];
        let limit = self.liveness.estimator_stale_ns;
        let quiet = match self.last_estimate_ns {
            Some(t) => now_ns.saturating_sub(t) > limit,
            None => now_ns.saturating_sub(self.start_ns) > limit.max(STARTUP_GRACE_NS),
        };
        if quiet && !self.estimator_stale {
            self.estimator_stale = true;
            raised[0] =
                Some(self.liveness_event(AlertKind::EstimatorStale, AlertState::Raised, now_ns));
        }
        if !self.estimator_stale
            && !self.sensor_stale
            && let Some(t) = self.last_progress_ns.or(self.last_estimate_ns)
            && now_ns.saturating_sub(t) > self.liveness.sensor_stale_ns
        {
            self.sensor_stale = true;
            raised[1] =
                Some(self.liveness_event(AlertKind::SensorStale, AlertState::Raised, now_ns));
        }
        raised
    }

    /// The summaries of the segments still open (the run ends without its end of stream).
    pub fn finish_summaries(&mut self) -> Vec<SegmentSummary> {
        self.monitor.finish_summaries()
    }

    /// The estimates signalled their end.
    pub fn end_of_stream(&self) -> bool {
        self.end_of_stream
    }

    /// What the stream brought so far.
    pub fn counts(&self) -> StreamCounts {
        self.counts
    }

    /// The monitor (its classifier counts and smoothing lag).
    pub fn monitor(&self) -> &Monitor {
        &self.monitor
    }

    /// The time the service started (CLOCK_MONOTONIC, ns).
    pub fn start_ns(&self) -> u64 {
        self.start_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::monitor::MonitorSettings;
    use vehicle_model::VehicleParams;

    const MS: u64 = 1_000_000;

    fn service() -> MonitorService {
        let monitor = Monitor::new(
            &VehicleParams::ward2011(),
            1000.0,
            MonitorSettings::shipped(),
        );
        let liveness = LivenessSettings {
            estimator_stale_ns: 50 * MS,
            sensor_stale_ns: 100 * MS,
        };
        MonitorService::new(monitor, liveness, 1_000 * MS)
    }

    fn estimate(seq: u64, publish_ns: u64, flags: EstimateFlags) -> ForceEstimate {
        let mut e = ForceEstimate::signal(flags, seq, seq as f64 * 1e-3, 5);
        e.publish_ns = publish_ns;
        e
    }

    fn kinds(events: &LivenessEvents) -> Vec<(AlertKind, AlertState)> {
        events.iter().flatten().map(|e| (e.kind, e.state)).collect()
    }

    #[test]
    fn silence_raises_and_the_next_estimates_clear_the_stale_alerts() {
        let mut s = service();
        // The estimator gets its start-up grace, then one frame estimate.
        assert!(kinds(&s.check_liveness(2_500 * MS)).is_empty());
        let step = s.on_estimate(&estimate(1, 2_600 * MS, EstimateFlags::empty()), 2_600 * MS);
        assert!(step.of_frame && step.cleared == [None, None]);
        // Heartbeats only: the estimator lives, the sensor is silent.
        for k in 1..=15 {
            s.on_estimate(
                &estimate(1, (2_600 + 10 * k) * MS, EstimateFlags::HEARTBEAT),
                (2_600 + 10 * k) * MS,
            );
        }
        let raised = s.check_liveness(2_751 * MS);
        assert_eq!(
            kinds(&raised),
            vec![(AlertKind::SensorStale, AlertState::Raised)]
        );
        assert!((raised[1].unwrap().silence_ms - 151.0).abs() < 1e-9);
        // Nothing at all: the estimator is stale too.
        let raised = s.check_liveness(2_900 * MS);
        assert_eq!(
            kinds(&raised),
            vec![(AlertKind::EstimatorStale, AlertState::Raised)]
        );
        assert!(
            kinds(&s.check_liveness(3_000 * MS)).is_empty(),
            "raised once"
        );
        // A frame estimate clears both.
        let step = s.on_estimate(&estimate(3, 3_010 * MS, EstimateFlags::empty()), 3_010 * MS);
        assert_eq!(
            kinds(&step.cleared),
            vec![
                (AlertKind::EstimatorStale, AlertState::Cleared),
                (AlertKind::SensorStale, AlertState::Cleared)
            ]
        );
        let c = s.counts();
        assert_eq!(
            (c.estimates_received, c.estimates_missing, c.heartbeats),
            (2, 1, 15)
        );
        assert_eq!(c.liveness_events, 4);
        let w = step.cleared[0].unwrap().to_wire(42, 42);
        assert_eq!((w.id, w.seq), (42, 1));
        let line: serde_json::Value =
            serde_json::from_str(&step.cleared[1].unwrap().to_json(43, 43)).unwrap();
        assert_eq!(line["alert"], "SENSOR_STALE");
        assert_eq!(line["state"], "cleared");
    }

    #[test]
    fn the_end_and_the_lossless_flag_are_passed_on_and_not_counted_as_estimates() {
        let mut s = service();
        let step = s.on_estimate(
            &estimate(
                9,
                1_001 * MS,
                EstimateFlags::LOSSLESS | EstimateFlags::END_OF_STREAM,
            ),
            1_001 * MS,
        );
        assert!(step.lossless && !step.of_frame && s.end_of_stream());
        assert_eq!(s.counts(), StreamCounts::default());
    }
}
