//! One vehicle's uplink session: the outbox, the MQTT link, and when to send and send again.
//! The binary drives it from its event loop; `bench fleet` drives hundreds of them.

use std::time::{Duration, Instant, SystemTime};

use anyhow::{Context, Result};
use fleet_protocol::time::unix_ms;
use fleet_protocol::{Channel, LinkState};
use rumqttc::QoS;
use runtime::monotonic_ns;
use shm_types::{AdhesionAlert, AdhesionSummary};

use crate::link::{Link, LinkEvent};
use crate::outbox::{Intake, Outbox};
use crate::queue::EventClass;

/// UTC (ms since the epoch) of a CLOCK_MONOTONIC time on this PC: now's wall clock less the
/// time since.
fn utc_of(decision_ns: u64) -> i64 {
    let age_ms = monotonic_ns().saturating_sub(decision_ns) as i64 / 1_000_000;
    unix_ms(SystemTime::now()) - age_ms
}

/// `eprintln!` when the session is verbose.
macro_rules! say {
    ($verbose:expr, $($arg:tt)*) => {
        if $verbose {
            eprintln!($($arg)*);
        }
    };
}

/// The session.
pub struct Session {
    outbox: Outbox,
    link: Link,
    connected: bool,
    /// Resend every queued event from this one (after a connect, or a silent map).
    resend_from: Option<u64>,
    /// When the queue last made progress (an acknowledgement, or a complete resend).
    progress: Instant,
    bad_acks: u64,
    queue_dropped_reported: u64,
    /// Unacknowledged events are sent again after this long without progress.
    resend_after: Duration,
    /// Print connects, losses and refusals on stderr.
    verbose: bool,
}

impl Session {
    /// A session over `outbox` and `link`; unacknowledged events are sent again after
    /// `resend_after` without progress. `verbose`: report on stderr.
    pub fn new(outbox: Outbox, link: Link, resend_after: Duration, verbose: bool) -> Self {
        Session {
            outbox,
            link,
            connected: false,
            resend_from: None,
            progress: Instant::now(),
            bad_acks: 0,
            queue_dropped_reported: 0,
            resend_after,
            verbose,
        }
    }

    /// The outbox.
    pub fn outbox(&self) -> &Outbox {
        &self.outbox
    }

    /// The outbox, to fsync its queue.
    pub fn outbox_mut(&mut self) -> &mut Outbox {
        &mut self.outbox
    }

    /// Whether the link is up.
    pub fn connected(&self) -> bool {
        self.connected
    }

    /// Acknowledgements that could not be read.
    pub fn bad_acks(&self) -> u64 {
        self.bad_acks
    }

    /// Handle every report of the connection thread that is waiting.
    pub fn pump(&mut self) -> Result<()> {
        while let Ok(e) = self.link.events.try_recv() {
            self.on_link(e)?;
        }
        Ok(())
    }

    /// Leave cleanly: `offline` on status, disconnect, wait up to 2 s for the link to close.
    pub fn shutdown(&mut self) {
        self.publish_status(LinkState::Offline);
        let _ = self.link.client.disconnect();
        let deadline = Instant::now() + Duration::from_secs(2);
        while let Some(left) = deadline.checked_duration_since(Instant::now()) {
            match self.link.events.recv_timeout(left) {
                Ok(LinkEvent::Lost(_)) | Err(_) => break,
                Ok(_) => {}
            }
        }
    }

    fn publish(&mut self, channel: Channel, payload: Vec<u8>, retain: bool) -> bool {
        self.link
            .client
            .try_publish(
                self.link.topics.topic(channel),
                QoS::AtLeastOnce,
                retain,
                payload,
            )
            .is_ok()
    }

    /// Publish the status (retained).
    pub fn publish_status(&mut self, state: LinkState) {
        let s = self.outbox.status(state, unix_ms(SystemTime::now()));
        self.publish(Channel::Status, s.to_json(), true);
    }

    /// Send queued events from `resend_from` on, as far as the client takes them.
    fn resend(&mut self) {
        let Some(from) = self.resend_from else {
            return;
        };
        let todo: Vec<_> = self
            .outbox
            .queue()
            .unacked()
            .filter(|e| e.event >= from)
            .map(|e| (e.event, self.outbox.message(e)))
            .collect();
        for (event, (channel, payload)) in todo {
            if !self.publish(channel, payload, false) {
                self.resend_from = Some(event);
                return;
            }
            self.outbox.count_sent(true);
        }
        self.resend_from = None;
        self.progress = Instant::now();
    }

    /// Take one alert of the monitor: queue it and, if the link is up, send it.
    pub fn on_alert(&mut self, a: &AdhesionAlert) -> Result<()> {
        let utc_ms = utc_of(a.decision_ns);
        let intake = self.outbox.take_alert(a, utc_ms).context("the queue")?;
        self.after_intake(intake, "alert", a.id);
        Ok(())
    }

    /// Take one segment summary of the monitor: queue it and, if the link is up, send it.
    pub fn on_summary(&mut self, s: &AdhesionSummary) -> Result<()> {
        let utc_ms = utc_of(s.decision_ns);
        let intake = self.outbox.take_summary(s, utc_ms).context("the queue")?;
        self.after_intake(intake, "summary", s.seq);
        Ok(())
    }

    /// Send what was just queued (if the link is up and nothing waits to be sent again).
    fn after_intake(&mut self, intake: Intake, what: &str, number: u64) {
        match intake {
            Intake::Queued { event, dropped } => {
                if let Some((d, class)) = dropped {
                    say!(
                        self.verbose,
                        "fleet-uplink: queue full: dropped event {d} ({}) for event {event}",
                        if class == EventClass::Alert {
                            "an alert"
                        } else {
                            "a summary"
                        }
                    );
                }
                if self.connected && self.resend_from.is_none() {
                    // The event just pushed is the queue's last.
                    let msg = self.outbox.queue().last().map(|e| self.outbox.message(e));
                    if let Some((channel, payload)) = msg {
                        if self.publish(channel, payload, false) {
                            self.outbox.count_sent(false);
                        } else {
                            self.resend_from = Some(event);
                        }
                    }
                }
            }
            Intake::Duplicate => {}
            Intake::Rejected(why) => {
                say!(self.verbose, "fleet-uplink: {what} {number} refused: {why}");
            }
        }
    }

    /// Handle one report of the connection thread.
    pub fn on_link(&mut self, e: LinkEvent) -> Result<()> {
        match e {
            LinkEvent::Connected => {
                say!(
                    self.verbose,
                    "fleet-uplink: connected; {} event(s) queued",
                    self.outbox.queue().len()
                );
                self.connected = true;
                let _ = self
                    .link
                    .client
                    .try_subscribe(self.link.topics.topic(Channel::Ack), QoS::AtLeastOnce);
                self.publish_status(LinkState::Online);
                self.resend_from = Some(0);
                self.resend();
            }
            LinkEvent::Ack(n) => {
                if self.outbox.ack(n).context("the queue")? > 0 {
                    self.progress = Instant::now();
                }
            }
            LinkEvent::BadAck(why) => {
                self.bad_acks += 1;
                say!(self.verbose, "fleet-uplink: acknowledgement refused: {why}");
            }
            LinkEvent::Lost(why) => {
                if self.connected {
                    say!(self.verbose, "fleet-uplink: link lost: {why}; reconnecting");
                }
                self.connected = false;
            }
        }
        Ok(())
    }

    /// The 1 s tick: fsync summaries, send again what the map has not acknowledged for
    /// `resend_after`.
    pub fn every_second(&mut self) -> Result<()> {
        self.outbox.queue_mut().sync().context("the queue")?;
        if self.connected
            && self.resend_from.is_none()
            && !self.outbox.queue().is_empty()
            && self.progress.elapsed() > self.resend_after
        {
            self.resend_from = Some(0);
        }
        self.resend();
        let dropped = self.outbox.queue().counters().alerts_dropped;
        if dropped > self.queue_dropped_reported {
            say!(
                self.verbose,
                "fleet-uplink: {dropped} alert event(s) dropped so far: the queue was full of alerts"
            );
            self.queue_dropped_reported = dropped;
        }
        Ok(())
    }
}
