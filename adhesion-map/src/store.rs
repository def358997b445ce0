//! The map's SQLite store (schema in docs/fleet.md).
//!
//! Every alert event is stored once, keyed by (vehicle, event): a re-sent event is a
//! counted duplicate. Per vehicle the store keeps the acknowledgement watermark: the
//! highest event such that it and every one before it is stored, or was dropped on the
//! vehicle (the message's `oldest_queued` says which were).

use std::path::Path;

use fleet_protocol::{AlertMessage, StatusMessage, SummaryMessage};
use rusqlite::types::Type;
use rusqlite::{Connection, OptionalExtension, params};

/// A store failure, with what was being done.
#[derive(Debug, thiserror::Error)]
#[error("{context}: {source}")]
pub struct StoreError {
    context: String,
    #[source]
    source: rusqlite::Error,
}

trait Context<T> {
    fn context(self, what: &str) -> Result<T, StoreError>;
}

impl<T> Context<T> for Result<T, rusqlite::Error> {
    fn context(self, what: &str) -> Result<T, StoreError> {
        self.map_err(|source| StoreError {
            context: what.into(),
            source,
        })
    }
}

/// A message this map stored, decoded again. It was decoded before it was stored, so it
/// decodes; a row that does not (a damaged file) is an error naming it (`what`, and the
/// payload's `column` in the query), not a report left out unseen.
fn stored<T, E: std::error::Error + Send + Sync + 'static>(
    decoded: Result<T, E>,
    column: usize,
    what: &str,
) -> Result<T, StoreError> {
    decoded
        .map_err(|e| rusqlite::Error::FromSqlConversionFailure(column, Type::Text, Box::new(e)))
        .context(what)
}

const SCHEMA: &str = "
CREATE TABLE IF NOT EXISTS alert_events (
    vehicle TEXT NOT NULL,
    event INTEGER NOT NULL,
    episode INTEGER NOT NULL,
    alert_id INTEGER NOT NULL,
    kind TEXT NOT NULL,
    state TEXT NOT NULL,
    level TEXT NOT NULL,
    confidence REAL NOT NULL,
    route TEXT,
    direction TEXT NOT NULL,
    span_low_m REAL,
    span_high_m REAL,
    utc_ms INTEGER NOT NULL,
    received_utc_ms INTEGER NOT NULL,
    payload TEXT NOT NULL,
    PRIMARY KEY (vehicle, event)
);
CREATE INDEX IF NOT EXISTS alert_events_by_route_time ON alert_events (route, utc_ms);
CREATE TABLE IF NOT EXISTS summaries (
    vehicle TEXT NOT NULL,
    event INTEGER NOT NULL,
    route TEXT,
    start_m REAL NOT NULL,
    end_m REAL NOT NULL,
    level TEXT NOT NULL,
    judged INTEGER NOT NULL,
    utc_ms INTEGER NOT NULL,
    received_utc_ms INTEGER NOT NULL,
    payload TEXT NOT NULL,
    PRIMARY KEY (vehicle, event)
);
CREATE INDEX IF NOT EXISTS summaries_by_route_time ON summaries (route, utc_ms);
CREATE TABLE IF NOT EXISTS vehicles (
    vehicle TEXT PRIMARY KEY,
    acked INTEGER NOT NULL DEFAULT 0,
    status TEXT,
    status_utc_ms INTEGER
);
";

/// What storing one alert event did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stored {
    /// It was new (not a re-send).
    pub new: bool,
    /// The vehicle's watermark after it (what to acknowledge).
    pub acked: u64,
}

/// One stored alert event, as the API lists it.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct StoredAlert {
    /// The vehicle.
    pub vehicle: String,
    /// Its event number.
    pub event: u64,
    /// The message.
    pub message: AlertMessage,
    /// When the map stored it (UTC ms).
    pub received_utc_ms: i64,
}

/// A vehicle as the map knows it.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct VehicleRow {
    /// The vehicle id.
    pub vehicle: String,
    /// Its acknowledgement watermark.
    pub acked: u64,
    /// Its last status, if any.
    pub status: Option<serde_json::Value>,
}

/// Move `vehicle`'s watermark on over every event stored (alert or summary) and every one
/// below its `oldest_queued` (dropped or acknowledged on the vehicle); return it.
fn advance_watermark(
    tx: &rusqlite::Transaction<'_>,
    vehicle: &str,
    oldest_queued: u64,
) -> Result<u64, StoreError> {
    tx.execute(
        "INSERT OR IGNORE INTO vehicles (vehicle) VALUES (?1)",
        params![vehicle],
    )
    .context("adding the vehicle")?;
    let mut acked: u64 = tx
        .query_row(
            "SELECT acked FROM vehicles WHERE vehicle = ?1",
            params![vehicle],
            |r| r.get::<_, i64>(0),
        )
        .context("reading the watermark")? as u64;
    // Below the vehicle's oldest queued event, nothing more will come.
    acked = acked.max(oldest_queued.saturating_sub(1));
    {
        let mut next = tx
            .prepare_cached(
                "SELECT 1 FROM alert_events WHERE vehicle = ?1 AND event = ?2
                 UNION ALL SELECT 1 FROM summaries WHERE vehicle = ?1 AND event = ?2",
            )
            .context("preparing the watermark query")?;
        while next
            .exists(params![vehicle, (acked + 1) as i64])
            .context("advancing the watermark")?
        {
            acked += 1;
        }
    }
    tx.execute(
        "UPDATE vehicles SET acked = ?2 WHERE vehicle = ?1",
        params![vehicle, acked as i64],
    )
    .context("writing the watermark")?;
    Ok(acked)
}

/// The store.
pub struct Store {
    db: Connection,
}

impl Store {
    /// Open (creating) the database at `path`; `None`: in memory.
    pub fn open(path: Option<&Path>) -> Result<Self, StoreError> {
        let db = match path {
            Some(p) => Connection::open(p).context(&format!("opening {}", p.display()))?,
            None => Connection::open_in_memory().context("opening an in-memory database")?,
        };
        // WAL: the HTTP threads read while the subscriber writes. synchronous=NORMAL in WAL
        // mode: a committed event survives a crash of the process; a power cut may lose the
        // last transactions, which the vehicles then send again (they are not yet
        // acknowledged: the acknowledgement follows the commit).
        db.pragma_update(None, "journal_mode", "WAL")
            .context("setting WAL mode")?;
        db.pragma_update(None, "synchronous", "NORMAL")
            .context("setting synchronous")?;
        db.busy_timeout(std::time::Duration::from_secs(5))
            .context("setting the busy timeout")?;
        db.execute_batch(SCHEMA).context("creating the schema")?;
        Ok(Store { db })
    }

    /// Store one alert event received at `received_utc_ms`.
    pub fn store_alert(
        &mut self,
        m: &AlertMessage,
        received_utc_ms: i64,
    ) -> Result<Stored, StoreError> {
        let tx = self.db.transaction().context("starting a transaction")?;
        let payload = serde_json::to_string(m).unwrap_or_default();
        let span = m.span();
        let new = tx
            .execute(
                "INSERT OR IGNORE INTO alert_events (vehicle, event, episode, alert_id, kind, state, level, confidence, route, direction, span_low_m, span_high_m, utc_ms, received_utc_ms, payload)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15)",
                params![
                    m.vehicle,
                    m.event as i64,
                    m.episode as i64,
                    m.alert_id as i64,
                    m.kind.name(),
                    m.state.name(),
                    m.level.name(),
                    m.confidence,
                    m.route,
                    m.direction.name(),
                    span.map(|s| s.0),
                    span.map(|s| s.1),
                    m.utc_ms,
                    received_utc_ms,
                    payload
                ],
            )
            .context("storing an alert event")?
            == 1;
        let acked = advance_watermark(&tx, &m.vehicle, m.oldest_queued)?;
        tx.commit().context("committing")?;
        Ok(Stored { new, acked })
    }

    /// Store one segment summary received at `received_utc_ms` (its event number is shared
    /// with the vehicle's alerts).
    pub fn store_summary(
        &mut self,
        m: &SummaryMessage,
        received_utc_ms: i64,
    ) -> Result<Stored, StoreError> {
        let tx = self.db.transaction().context("starting a transaction")?;
        let payload = serde_json::to_string(m).unwrap_or_default();
        let new = tx
            .execute(
                "INSERT OR IGNORE INTO summaries (vehicle, event, route, start_m, end_m, level, judged, utc_ms, received_utc_ms, payload)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)",
                params![
                    m.vehicle,
                    m.event as i64,
                    m.route,
                    m.start_m.min(m.end_m),
                    m.start_m.max(m.end_m),
                    m.level.name(),
                    m.judged,
                    m.utc_ms,
                    received_utc_ms,
                    payload
                ],
            )
            .context("storing a summary")?
            == 1;
        let acked = advance_watermark(&tx, &m.vehicle, m.oldest_queued)?;
        tx.commit().context("committing")?;
        Ok(Stored { new, acked })
    }

    /// The summaries on `route` with `utc_ms` in `[since, until]`, oldest first, at most
    /// `limit`.
    pub fn summaries(
        &self,
        route: &str,
        since: i64,
        until: i64,
        limit: usize,
    ) -> Result<Vec<SummaryMessage>, StoreError> {
        let mut q = self
            .db
            .prepare_cached(
                "SELECT payload, vehicle, event FROM summaries
                 WHERE route = ?1 AND utc_ms BETWEEN ?2 AND ?3
                 ORDER BY utc_ms, vehicle, event LIMIT ?4",
            )
            .context("preparing the summaries query")?;
        let rows = q
            .query_map(params![route, since, until, limit as i64], |r| {
                Ok((
                    r.get::<_, String>(0)?,
                    r.get::<_, String>(1)?,
                    r.get::<_, i64>(2)?,
                ))
            })
            .context("querying the summaries")?;
        let mut out = Vec::new();
        for row in rows {
            let (payload, vehicle, event) = row.context("reading a summary")?;
            out.push(stored(
                fleet_protocol::decode_summary(payload.as_bytes()),
                0,
                &format!("decoding the stored summary of vehicle {vehicle}, event {event}"),
            )?);
        }
        Ok(out)
    }

    /// Summaries stored.
    pub fn summary_count(&self) -> Result<u64, StoreError> {
        Ok(self
            .db
            .query_row("SELECT COUNT(*) FROM summaries", [], |r| r.get::<_, i64>(0))
            .context("counting")? as u64)
    }

    /// Keep a vehicle's last status.
    pub fn store_status(
        &mut self,
        s: &StatusMessage,
        received_utc_ms: i64,
    ) -> Result<(), StoreError> {
        let text = serde_json::to_string(s).unwrap_or_default();
        self.db
            .execute(
                "INSERT INTO vehicles (vehicle, status, status_utc_ms) VALUES (?1, ?2, ?3)
                 ON CONFLICT (vehicle) DO UPDATE SET status = ?2, status_utc_ms = ?3",
                params![s.vehicle, text, received_utc_ms],
            )
            .context("storing a status")?;
        Ok(())
    }

    /// The watermark of `vehicle` (0 if unknown).
    pub fn acked(&self, vehicle: &str) -> Result<u64, StoreError> {
        Ok(self
            .db
            .query_row(
                "SELECT acked FROM vehicles WHERE vehicle = ?1",
                params![vehicle],
                |r| r.get::<_, i64>(0),
            )
            .optional()
            .context("reading the watermark")?
            .unwrap_or(0) as u64)
    }

    /// The LOW_ADHESION events on `route` with `utc_ms` in `[since, until]`, oldest first,
    /// at most `limit`.
    pub fn alerts(
        &self,
        route: &str,
        since: i64,
        until: i64,
        limit: usize,
    ) -> Result<Vec<StoredAlert>, StoreError> {
        let mut q = self
            .db
            .prepare_cached(
                "SELECT vehicle, event, payload, received_utc_ms FROM alert_events
                 WHERE route = ?1 AND kind = 'LOW_ADHESION' AND utc_ms BETWEEN ?2 AND ?3
                 ORDER BY utc_ms, vehicle, event LIMIT ?4",
            )
            .context("preparing the alerts query")?;
        let rows = q
            .query_map(params![route, since, until, limit as i64], |r| {
                Ok((
                    r.get::<_, String>(0)?,
                    r.get::<_, i64>(1)?,
                    r.get::<_, String>(2)?,
                    r.get::<_, i64>(3)?,
                ))
            })
            .context("querying the alerts")?;
        let mut out = Vec::new();
        for row in rows {
            let (vehicle, event, payload, received) = row.context("reading an alert")?;
            let message = stored(
                fleet_protocol::decode_alert(payload.as_bytes()),
                2,
                &format!("decoding the stored alert of vehicle {vehicle}, event {event}"),
            )?;
            out.push(StoredAlert {
                vehicle,
                event: event as u64,
                message,
                received_utc_ms: received,
            });
        }
        Ok(out)
    }

    /// Every vehicle, by id.
    pub fn vehicles(&self) -> Result<Vec<VehicleRow>, StoreError> {
        let mut q = self
            .db
            .prepare_cached("SELECT vehicle, acked, status FROM vehicles ORDER BY vehicle")
            .context("preparing the vehicles query")?;
        let rows = q
            .query_map([], |r| {
                Ok((
                    r.get::<_, String>(0)?,
                    r.get::<_, i64>(1)?,
                    r.get::<_, Option<String>>(2)?,
                ))
            })
            .context("querying the vehicles")?;
        let mut out = Vec::new();
        for row in rows {
            let (vehicle, acked, status) = row.context("reading a vehicle")?;
            let status = status
                .map(|s| {
                    stored(
                        serde_json::from_str::<serde_json::Value>(&s),
                        2,
                        &format!("decoding the stored status of vehicle {vehicle}"),
                    )
                })
                .transpose()?;
            out.push(VehicleRow {
                vehicle,
                acked: acked as u64,
                status,
            });
        }
        Ok(out)
    }

    /// Alert events stored.
    pub fn alert_count(&self) -> Result<u64, StoreError> {
        Ok(self
            .db
            .query_row("SELECT COUNT(*) FROM alert_events", [], |r| {
                r.get::<_, i64>(0)
            })
            .context("counting")? as u64)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use fleet_protocol::{ALERT_SCHEMA, WheelsetJudgement, WheelsetJudgements};
    use shm_types::{AdhesionLevel, AlertKind, AlertState, JudgementSource, TravelDirection};

    /// Every wheelset's judgement in [`message`]: a version-2 alert judges all four.
    const LOW: WheelsetJudgement = WheelsetJudgement {
        level: AdhesionLevel::Low,
        reason: None,
        source: JudgementSource::Longitudinal,
    };

    pub(crate) fn message(vehicle: &str, event: u64, oldest: u64) -> AlertMessage {
        AlertMessage {
            schema: ALERT_SCHEMA.into(),
            vehicle: vehicle.into(),
            event,
            oldest_queued: oldest,
            episode: 1,
            alert_id: event,
            kind: AlertKind::LowAdhesion,
            state: AlertState::Raised,
            level: AdhesionLevel::Low,
            category: AdhesionLevel::Low.driver_category(),
            confidence: 0.99,
            mu: Some(0.05),
            mu_low: Some(0.05),
            mu_high: Some(0.05),
            wheelsets: vec!["FF".into()],
            wheelset_judgements: Some(WheelsetJudgements {
                ff: LOW,
                fr: LOW,
                rf: LOW,
                rr: LOW,
            }),
            route: Some("line".into()),
            route_checksum: "1".into(),
            direction: TravelDirection::Increasing,
            position_m: Some(1000.0),
            span_start_m: Some(990.0),
            span_end_m: Some(1010.0),
            position_sd_m: None,
            t_s: 1.0,
            monotonic_ns: 1,
            utc_ms: 1_000 * event as i64,
            utc: String::new(),
        }
    }

    #[test]
    fn a_stored_message_that_no_longer_decodes_is_an_error_naming_it() {
        let mut s = Store::open(None).unwrap();
        s.store_alert(&message("a", 1, 1), 0).unwrap();
        s.store_alert(&message("a", 2, 1), 0).unwrap();
        assert_eq!(s.alerts("line", 0, i64::MAX, 10).unwrap().len(), 2);
        s.db.execute(
            "UPDATE alert_events SET payload = '{\"schema\":\"creepforce.fleet.alert/2\"}' \
             WHERE vehicle = 'a' AND event = 2",
            [],
        )
        .unwrap();
        let e = s.alerts("line", 0, i64::MAX, 10).unwrap_err().to_string();
        assert!(e.contains("vehicle a, event 2"), "{e}");
        assert!(e.contains("creepforce.fleet.alert/2"), "{e}");
        // A summary likewise.
        s.store_summary(&summary("a", 3, AdhesionLevel::Dry), 0)
            .unwrap();
        assert_eq!(s.summaries("line", 0, i64::MAX, 10).unwrap().len(), 1);
        s.db.execute("UPDATE summaries SET payload = '[]' WHERE event = 3", [])
            .unwrap();
        let e = s
            .summaries("line", 0, i64::MAX, 10)
            .unwrap_err()
            .to_string();
        assert!(e.contains("summary of vehicle a, event 3"), "{e}");
        // And a vehicle's last status.
        s.store_status(&StatusMessage::last_will("a"), 0).unwrap();
        assert!(s.vehicles().unwrap()[0].status.is_some());
        s.db.execute("UPDATE vehicles SET status = '{' WHERE vehicle = 'a'", [])
            .unwrap();
        let e = s.vehicles().unwrap_err().to_string();
        assert!(e.contains("status of vehicle a"), "{e}");
    }

    #[test]
    fn events_are_stored_once_and_the_watermark_waits_for_gaps() {
        let mut s = Store::open(None).unwrap();
        assert_eq!(
            s.store_alert(&message("a", 1, 1), 0).unwrap(),
            Stored {
                new: true,
                acked: 1
            }
        );
        // Event 3 before 2 (2 lost on the way): the watermark waits.
        assert_eq!(
            s.store_alert(&message("a", 3, 2), 0).unwrap(),
            Stored {
                new: true,
                acked: 1
            }
        );
        // A re-send of 3 is a duplicate.
        assert_eq!(
            s.store_alert(&message("a", 3, 2), 0).unwrap(),
            Stored {
                new: false,
                acked: 1
            }
        );
        // 2 comes again: the watermark runs to 3.
        assert_eq!(
            s.store_alert(&message("a", 2, 2), 0).unwrap(),
            Stored {
                new: true,
                acked: 3
            }
        );
        // Another vehicle has its own numbers.
        assert_eq!(s.store_alert(&message("b", 1, 1), 0).unwrap().acked, 1);
        // Events 4–6 dropped on the vehicle (queue full): its oldest queued is 7.
        assert_eq!(s.store_alert(&message("a", 7, 7), 0).unwrap().acked, 7);
        assert_eq!(s.alert_count().unwrap(), 5);
        assert_eq!(s.acked("a").unwrap(), 7);
        assert_eq!(s.alerts("line", 0, i64::MAX, 10).unwrap().len(), 5);
        assert_eq!(s.alerts("line", 2_000, 3_000, 10).unwrap().len(), 2);
    }

    pub(crate) fn summary(vehicle: &str, event: u64, level: AdhesionLevel) -> SummaryMessage {
        SummaryMessage {
            schema: fleet_protocol::SUMMARY_SCHEMA.into(),
            vehicle: vehicle.into(),
            event,
            oldest_queued: 1,
            summary_seq: event,
            route: Some("line".into()),
            route_checksum: "1".into(),
            start_m: 1000.0,
            end_m: 1100.0,
            level,
            category: level.driver_category(),
            confidence: Some(0.9),
            mu: Some(0.3),
            mu_low: Some(0.25),
            mu_high: Some(0.35),
            judged: 40,
            unknown: 0,
            at_level: 40,
            direction: TravelDirection::Increasing,
            t_first_s: 1.0,
            t_last_s: 5.0,
            monotonic_ns: 1,
            utc_ms: 1_000 * event as i64,
            utc: String::new(),
        }
    }

    #[test]
    fn summaries_and_alerts_share_the_watermark() {
        let mut s = Store::open(None).unwrap();
        // Events 1 (alert), 2 (summary), 3 (alert), stored 3, 1, 2.
        assert_eq!(s.store_alert(&message("v", 3, 1), 0).unwrap().acked, 0);
        assert_eq!(s.store_alert(&message("v", 1, 1), 0).unwrap().acked, 1);
        let st = s
            .store_summary(&summary("v", 2, AdhesionLevel::Dry), 0)
            .unwrap();
        assert_eq!((st.new, st.acked), (true, 3));
        let again = s
            .store_summary(&summary("v", 2, AdhesionLevel::Dry), 0)
            .unwrap();
        assert_eq!((again.new, again.acked), (false, 3));
        assert_eq!(
            (s.alert_count().unwrap(), s.summary_count().unwrap()),
            (2, 1)
        );
        let rows = s.summaries("line", 0, 10_000, 10).unwrap();
        assert_eq!(rows, vec![summary("v", 2, AdhesionLevel::Dry)]);
        assert!(s.summaries("demo", 0, 10_000, 10).unwrap().is_empty());
    }

    #[test]
    fn the_store_survives_a_reopen() {
        let d = ::tests::TestDir::new("map-store", "reopen");
        let path = d.join("map.sqlite");
        {
            let mut s = Store::open(Some(&path)).unwrap();
            s.store_alert(&message("a", 1, 1), 0).unwrap();
        }
        let mut s = Store::open(Some(&path)).unwrap();
        assert_eq!(s.acked("a").unwrap(), 1);
        assert!(!s.store_alert(&message("a", 1, 1), 0).unwrap().new);
    }
}
