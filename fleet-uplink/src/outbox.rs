//! The monitor's alerts in, numbered fleet messages out: what the uplink queues, sends and
//! sends again. No I/O but the queue's files, no clock: the caller gives the UTC time.

use fleet_protocol::{
    AlertContext, AlertMessage, Channel, LinkState, STATUS_SCHEMA, StatusMessage, SummaryContext,
    SummaryMessage,
};
use shm_types::{AdhesionAlert, AdhesionSummary};

use crate::queue::{AlertKey, DiskQueue, EventClass, QueueError, QueuedEvent};

/// What became of one alert of the monitor.
#[derive(Clone, Debug, PartialEq)]
pub enum Intake {
    /// Queued as `event` (`dropped`: the event that made room for it).
    Queued {
        /// Its event number.
        event: u64,
        /// The event dropped to make room, if any.
        dropped: Option<(u64, EventClass)>,
    },
    /// Queued before (the monitor's history, delivered again to a restarted uplink).
    Duplicate,
    /// Refused: a wire value this build does not know (counted).
    Rejected(String),
}

/// The uplink's counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct OutboxCounters {
    /// Alerts received from the monitor.
    pub alerts_received: u64,
    /// Of them, already queued before (history after a restart).
    pub alerts_duplicate: u64,
    /// Of them, refused.
    pub alerts_rejected: u64,
    /// Messages handed to the MQTT client, first sends and re-sends.
    pub messages_sent: u64,
    /// Of them, re-sends (after a reconnect, or unacknowledged for too long).
    pub messages_resent: u64,
    /// Acknowledgements that removed events.
    pub acks: u64,
    /// Segment summaries received from the monitor.
    pub summaries_received: u64,
    /// Of them, already queued before (history after a restart).
    pub summaries_duplicate: u64,
    /// Of them, refused.
    pub summaries_rejected: u64,
}

/// The seen-key of a summary: its number with the top bit set, apart from the alerts' ids.
const SUMMARY_KEY: u64 = 1 << 63;

/// The outbox of one vehicle.
pub struct Outbox {
    vehicle: String,
    route: Option<String>,
    queue: DiskQueue,
    counters: OutboxCounters,
}

impl Outbox {
    /// The outbox of `vehicle` on `route`, over `queue`.
    pub fn new(vehicle: &str, route: Option<&str>, queue: DiskQueue) -> Self {
        Outbox {
            vehicle: vehicle.into(),
            route: route.map(str::to_owned),
            queue,
            counters: OutboxCounters::default(),
        }
    }

    /// Take one alert of the monitor, decided at `utc_ms` (ms since the epoch).
    pub fn take_alert(&mut self, a: &AdhesionAlert, utc_ms: i64) -> Result<Intake, QueueError> {
        self.counters.alerts_received += 1;
        let key = AlertKey {
            id: a.id,
            decision_ns: a.decision_ns,
        };
        if self.queue.has_seen(key) {
            self.counters.alerts_duplicate += 1;
            return Ok(Intake::Duplicate);
        }
        let ctx = AlertContext {
            vehicle: &self.vehicle,
            event: 0,
            oldest_queued: 0,
            route: self.route.as_deref(),
            utc_ms,
        };
        let message = match AlertMessage::from_wire(a, &ctx) {
            Ok(m) => m,
            Err(e) => {
                self.counters.alerts_rejected += 1;
                return Ok(Intake::Rejected(e.to_string()));
            }
        };
        let payload = serde_json::to_value(&message)
            .map_err(|e| QueueError::new(format!("cannot encode alert {}: {e}", a.id)))?;
        let pushed = self.queue.push(EventClass::Alert, Some(key), payload)?;
        Ok(Intake::Queued {
            event: pushed.event,
            dropped: pushed.dropped,
        })
    }

    /// Take one segment summary of the monitor, made at `utc_ms`. Summaries go first when
    /// the queue is full.
    pub fn take_summary(&mut self, s: &AdhesionSummary, utc_ms: i64) -> Result<Intake, QueueError> {
        self.counters.summaries_received += 1;
        let key = AlertKey {
            id: SUMMARY_KEY | s.seq,
            decision_ns: s.decision_ns,
        };
        if self.queue.has_seen(key) {
            self.counters.summaries_duplicate += 1;
            return Ok(Intake::Duplicate);
        }
        let ctx = SummaryContext {
            vehicle: &self.vehicle,
            route: self.route.as_deref(),
            utc_ms,
        };
        let message = match SummaryMessage::from_wire(s, &ctx) {
            Ok(m) => m,
            Err(e) => {
                self.counters.summaries_rejected += 1;
                return Ok(Intake::Rejected(e.to_string()));
            }
        };
        let payload = serde_json::to_value(&message)
            .map_err(|e| QueueError::new(format!("cannot encode summary {}: {e}", s.seq)))?;
        let pushed = self.queue.push(EventClass::Summary, Some(key), payload)?;
        Ok(Intake::Queued {
            event: pushed.event,
            dropped: pushed.dropped,
        })
    }

    /// The channel and payload of a queued event, as sent now: its number and the queue's
    /// oldest event filled in.
    pub fn message(&self, e: &QueuedEvent) -> (Channel, Vec<u8>) {
        let mut p = e.payload.clone();
        p["event"] = e.event.into();
        p["oldest_queued"] = self.queue.oldest().into();
        let channel = match e.class {
            EventClass::Alert => Channel::Alerts,
            EventClass::Summary => Channel::Summary,
        };
        (channel, serde_json::to_vec(&p).unwrap_or_default())
    }

    /// Count a message handed to the client; `resend`: it was sent before.
    pub fn count_sent(&mut self, resend: bool) {
        self.counters.messages_sent += 1;
        if resend {
            self.counters.messages_resent += 1;
        }
    }

    /// The map acknowledged every event up to `event`.
    pub fn ack(&mut self, event: u64) -> Result<usize, QueueError> {
        let removed = self.queue.ack(event)?;
        if removed > 0 {
            self.counters.acks += 1;
        }
        Ok(removed)
    }

    /// The queue.
    pub fn queue(&self) -> &DiskQueue {
        &self.queue
    }

    /// The queue, to fsync it.
    pub fn queue_mut(&mut self) -> &mut DiskQueue {
        &mut self.queue
    }

    /// The counters.
    pub fn counters(&self) -> OutboxCounters {
        self.counters
    }

    /// The status message at `utc_ms`.
    pub fn status(&self, state: LinkState, utc_ms: i64) -> StatusMessage {
        let q = self.queue.counters();
        StatusMessage {
            schema: STATUS_SCHEMA.into(),
            vehicle: self.vehicle.clone(),
            state,
            utc_ms,
            queued: self.queue.len() as u64,
            acked: self.queue.acked(),
            alerts_dropped: q.alerts_dropped,
            summaries_dropped: q.summaries_dropped,
            alerts_received: self.counters.alerts_received,
            alerts_rejected: self.counters.alerts_rejected,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::{AdhesionLevel, AlertKind, AlertState, TravelDirection};

    fn alert(id: u64, state: AlertState) -> AdhesionAlert {
        AdhesionAlert {
            version: shm_types::WIRE_VERSION,
            kind: AlertKind::LowAdhesion.to_wire(),
            state: state.to_wire(),
            level: AdhesionLevel::Low.to_wire(),
            id,
            seq: 10 * id,
            t: id as f64,
            position: 100.0 * id as f64,
            span_start_m: f64::NAN,
            span_end_m: f64::NAN,
            position_sd_m: f64::NAN,
            confidence: 0.99,
            mu: 0.05,
            mu_low: 0.05,
            mu_high: 0.05,
            wheelsets: 1,
            direction: TravelDirection::Increasing.to_wire(),
            wheelset_levels: [0; 4],
            wheelset_reasons: [0; 4],
            decision_ns: 1_000_000 * id,
            route_checksum: 1,
            episode: 1,
            wheelset_sources: [0; 4],
        }
    }

    #[test]
    fn alerts_are_numbered_history_is_not_queued_twice_and_unknown_values_are_counted() {
        let mut o = Outbox::new("317", Some("line"), DiskQueue::open(None, 100).unwrap());
        let a = alert(1, AlertState::Raised);
        assert_eq!(
            o.take_alert(&a, 5).unwrap(),
            Intake::Queued {
                event: 1,
                dropped: None
            }
        );
        assert_eq!(o.take_alert(&a, 5).unwrap(), Intake::Duplicate);
        let mut bad = alert(2, AlertState::Updated);
        bad.state = 77;
        assert!(matches!(
            o.take_alert(&bad, 6).unwrap(),
            Intake::Rejected(_)
        ));
        o.take_alert(&alert(3, AlertState::Cleared), 7).unwrap();
        let c = o.counters();
        assert_eq!(
            (c.alerts_received, c.alerts_duplicate, c.alerts_rejected),
            (4, 1, 1)
        );
        // The message as sent: its number, the queue's oldest, and a valid alert.
        let events: Vec<_> = o.queue().unacked().cloned().collect();
        assert_eq!(events.len(), 2);
        let (channel, payload) = o.message(&events[1]);
        assert_eq!(channel, Channel::Alerts);
        let m = fleet_protocol::decode_alert(&payload).unwrap();
        assert_eq!((m.event, m.oldest_queued, m.alert_id), (2, 1, 3));
        assert_eq!(m.route.as_deref(), Some("line"));
        o.ack(1).unwrap();
        let (_, payload) = o.message(&events[1]);
        assert_eq!(
            fleet_protocol::decode_alert(&payload)
                .unwrap()
                .oldest_queued,
            2
        );
        let s = o.status(LinkState::Online, 9);
        assert_eq!((s.queued, s.acked, s.alerts_received), (1, 1, 4));
    }

    fn summary(seq: u64) -> AdhesionSummary {
        AdhesionSummary {
            version: shm_types::WIRE_VERSION,
            level: AdhesionLevel::Wet.to_wire(),
            seq,
            start_m: 100.0 * seq as f64,
            end_m: 100.0 * (seq + 1) as f64,
            confidence: 0.9,
            mu: 0.2,
            mu_low: 0.15,
            mu_high: 0.25,
            judged: 40,
            unknown: 8,
            at_level: 40,
            direction: TravelDirection::Increasing.to_wire(),
            t_first: 1.0,
            t_last: 4.0,
            decision_ns: 1_000_000 * seq,
            route_checksum: 1,
        }
    }

    #[test]
    fn summaries_share_the_event_numbers_are_not_queued_twice_and_go_first_when_full() {
        let mut o = Outbox::new("317", Some("line"), DiskQueue::open(None, 16).unwrap());
        // Alert id 1 and summary seq 1 made at the same instant are different events.
        let a = alert(1, AlertState::Raised);
        let s1 = AdhesionSummary {
            decision_ns: a.decision_ns,
            ..summary(1)
        };
        assert!(matches!(
            o.take_alert(&a, 0).unwrap(),
            Intake::Queued { event: 1, .. }
        ));
        assert!(matches!(
            o.take_summary(&s1, 0).unwrap(),
            Intake::Queued { event: 2, .. }
        ));
        assert_eq!(o.take_summary(&s1, 0).unwrap(), Intake::Duplicate);
        let events: Vec<_> = o.queue().unacked().cloned().collect();
        let (channel, payload) = o.message(&events[1]);
        assert_eq!(channel, Channel::Summary);
        let m = fleet_protocol::decode_summary(&payload).unwrap();
        assert_eq!((m.event, m.summary_seq, m.start_m), (2, 1, 100.0));
        // Full of summaries: the next alert takes the oldest summary's place.
        for seq in 2..=15 {
            o.take_summary(&summary(seq), 0).unwrap();
        }
        let Intake::Queued { dropped, .. } =
            o.take_alert(&alert(2, AlertState::Raised), 0).unwrap()
        else {
            panic!("queued");
        };
        assert_eq!(dropped, Some((2, EventClass::Summary)));
        let bad = AdhesionSummary {
            level: 77,
            ..summary(16)
        };
        assert!(matches!(
            o.take_summary(&bad, 0).unwrap(),
            Intake::Rejected(_)
        ));
        let c = o.counters();
        assert_eq!(
            (
                c.summaries_received,
                c.summaries_duplicate,
                c.summaries_rejected
            ),
            (17, 1, 1)
        );
    }
}
