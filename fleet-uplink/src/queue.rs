//! The uplink's bounded on-disk queue: every event stays in it until the map acknowledges it.
//!
//! A directory with two files:
//! - `events.log`, JSON lines appended: an event (`{"e":3,"c":"alert","k":[id,ns],"p":{…}}`)
//!   or the tombstone of one dropped to make room (`{"drop":3}`);
//! - `state.json`, replaced atomically (write, fsync, rename): the highest event
//!   acknowledged, the next event number, the drop counters and the keys of the last alerts
//!   taken from the monitor (so its history, delivered again after a restart, is not queued
//!   twice).
//!
//! **fsync policy.** An alert line is fsynced before [`DiskQueue::push`] returns, so an
//! alert the map may see is on disk first; a power cut loses none that was published. A
//! summary line is fsynced at the next alert or [`DiskQueue::sync`] (the uplink's 1 s tick): a
//! power cut may lose the last second of summaries. Acknowledgements and tombstones are not
//! fsynced: losing one re-sends events the map already has (it de-duplicates) or brings a
//! dropped event back (sent again: a late, counted-twice drop, never a loss). The log is
//! rewritten without its acknowledged events (write, fsync, rename) once they are at least
//! half of it.

use std::collections::VecDeque;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// What an event is: alerts are kept before summaries when the queue is full.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventClass {
    /// An alert event.
    Alert,
    /// A per-100 m summary.
    Summary,
}

/// The identity of one alert of the monitor: its id and decision time. The monitor's ids
/// never repeat with an id file; without one they restart at 1, and the time tells them apart.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct AlertKey {
    /// The monitor's alert id.
    pub id: u64,
    /// Its CLOCK_MONOTONIC decision time (ns).
    pub decision_ns: u64,
}

/// One queued event.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct QueuedEvent {
    /// The event number.
    #[serde(rename = "e")]
    pub event: u64,
    /// Alert or summary.
    #[serde(rename = "c")]
    pub class: EventClass,
    /// The monitor's alert, for an alert.
    #[serde(rename = "k", default, skip_serializing_if = "Option::is_none")]
    pub key: Option<AlertKey>,
    /// The message, without its `oldest_queued` (set when sent).
    #[serde(rename = "p")]
    pub payload: serde_json::Value,
}

/// A line of the log.
#[derive(Deserialize)]
#[serde(untagged)]
enum LogLine {
    Event(QueuedEvent),
    Drop {
        #[serde(rename = "drop")]
        event: u64,
    },
}

/// The drop counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct QueueCounters {
    /// Alert events dropped because alerts alone filled the queue.
    pub alerts_dropped: u64,
    /// Summaries dropped to make room.
    pub summaries_dropped: u64,
}

#[derive(Debug, Default, Serialize, Deserialize)]
struct State {
    acked: u64,
    next_event: u64,
    #[serde(flatten)]
    counters: QueueCounters,
    seen: Vec<AlertKey>,
}

/// A failure of the queue's files, naming the file (and line).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct QueueError(String);

impl QueueError {
    /// An error with this message.
    pub fn new(message: String) -> Self {
        QueueError(message)
    }
}

fn io(path: &Path, what: &str, e: std::io::Error) -> QueueError {
    QueueError(format!("{}: {what}: {e}", path.display()))
}

/// Alert keys remembered, for the monitor's history (128 alerts) with margin.
const SEEN: usize = 512;

/// What [`DiskQueue::push`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pushed {
    /// The new event's number.
    pub event: u64,
    /// The event dropped to make room for it, if any.
    pub dropped: Option<(u64, EventClass)>,
}

/// The queue.
pub struct DiskQueue {
    dir: Option<PathBuf>,
    log: Option<File>,
    entries: VecDeque<QueuedEvent>,
    state: State,
    max_events: usize,
    log_lines: usize,
    unsynced: bool,
}

impl DiskQueue {
    /// Open the queue in `dir` (created if missing), holding at most `max_events`; `None`:
    /// in memory only (a loopback test). Events acknowledged before are gone; the rest are
    /// queued again in order.
    pub fn open(dir: Option<&Path>, max_events: usize) -> Result<Self, QueueError> {
        let max_events = max_events.max(1);
        let mut q = DiskQueue {
            dir: dir.map(Path::to_path_buf),
            log: None,
            entries: VecDeque::new(),
            state: State {
                next_event: 1,
                ..State::default()
            },
            max_events,
            log_lines: 0,
            unsynced: false,
        };
        let Some(dir) = dir else {
            return Ok(q);
        };
        std::fs::create_dir_all(dir).map_err(|e| io(dir, "cannot create", e))?;
        let state_path = dir.join("state.json");
        match std::fs::read(&state_path) {
            Ok(bytes) => {
                q.state = serde_json::from_slice(&bytes).map_err(|e| {
                    QueueError(format!("{}: not a queue state: {e}", state_path.display()))
                })?;
                q.state.next_event = q.state.next_event.max(1);
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(io(&state_path, "cannot read", e)),
        }
        let log_path = dir.join("events.log");
        match File::open(&log_path) {
            Ok(f) => q.replay(&log_path, f)?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(io(&log_path, "cannot read", e)),
        }
        // Over the bound after a change of `max_events`: drop by the policy.
        while q.entries.len() > q.max_events {
            q.drop_one();
        }
        // Start the log afresh with what is left (and the state with it).
        q.compact()?;
        Ok(q)
    }

    fn replay(&mut self, path: &Path, f: File) -> Result<(), QueueError> {
        for (i, line) in BufReader::new(f).lines().enumerate() {
            let line = line.map_err(|e| io(path, "cannot read", e))?;
            if line.trim().is_empty() {
                continue;
            }
            let parsed: LogLine = match serde_json::from_str(&line) {
                Ok(l) => l,
                // A torn last line (power cut during an unsynced summary append): what
                // follows it cannot exist, so stop here.
                Err(_) if line.ends_with('}') => {
                    return Err(QueueError(format!(
                        "{}:{}: not a queue line: {line}",
                        path.display(),
                        i + 1
                    )));
                }
                Err(_) => break,
            };
            match parsed {
                LogLine::Event(e) => {
                    self.state.next_event = self.state.next_event.max(e.event + 1);
                    if e.event > self.state.acked {
                        if let Some(k) = e.key {
                            self.remember(k);
                        }
                        self.entries.push_back(e);
                    }
                }
                LogLine::Drop { event } => self.entries.retain(|e| e.event != event),
            }
        }
        Ok(())
    }

    fn remember(&mut self, key: AlertKey) {
        if !self.state.seen.contains(&key) {
            self.state.seen.push(key);
            let over = self.state.seen.len().saturating_sub(SEEN);
            self.state.seen.drain(..over);
        }
    }

    /// Whether the monitor's alert `key` was queued already (its history after a restart).
    pub fn has_seen(&self, key: AlertKey) -> bool {
        self.state.seen.contains(&key)
    }

    /// Drop one event by the policy: the oldest summary, else the oldest alert.
    fn drop_one(&mut self) -> Option<(u64, EventClass)> {
        let at = self
            .entries
            .iter()
            .position(|e| e.class == EventClass::Summary)
            .or(if self.entries.is_empty() {
                None
            } else {
                Some(0)
            })?;
        let e = self.entries.remove(at)?;
        match e.class {
            EventClass::Summary => self.state.counters.summaries_dropped += 1,
            EventClass::Alert => self.state.counters.alerts_dropped += 1,
        }
        Some((e.event, e.class))
    }

    fn append(&mut self, line: &str, sync: bool) -> Result<(), QueueError> {
        let Some(dir) = &self.dir else {
            return Ok(());
        };
        let path = dir.join("events.log");
        if self.log.is_none() {
            let f = OpenOptions::new()
                .create(true)
                .append(true)
                .open(&path)
                .map_err(|e| io(&path, "cannot open", e))?;
            self.log = Some(f);
        }
        let Some(f) = self.log.as_mut() else {
            return Ok(());
        };
        writeln!(f, "{line}").map_err(|e| io(&path, "cannot append", e))?;
        self.log_lines += 1;
        if sync {
            f.sync_data().map_err(|e| io(&path, "cannot fsync", e))?;
            self.unsynced = false;
        } else {
            self.unsynced = true;
        }
        Ok(())
    }

    /// Queue a new event of `class` with `payload`, numbering it; an alert carries the
    /// monitor's `key`. When the queue is full, one event is dropped first by the policy.
    pub fn push(
        &mut self,
        class: EventClass,
        key: Option<AlertKey>,
        payload: serde_json::Value,
    ) -> Result<Pushed, QueueError> {
        let dropped = if self.entries.len() >= self.max_events {
            self.drop_one()
        } else {
            None
        };
        if let Some((event, _)) = dropped {
            self.append(&format!(r#"{{"drop":{event}}}"#), false)?;
            self.write_state()?;
        }
        let event = self.state.next_event;
        self.state.next_event += 1;
        let e = QueuedEvent {
            event,
            class,
            key,
            payload,
        };
        let line = serde_json::to_string(&e)
            .map_err(|err| QueueError(format!("cannot encode event {event}: {err}")))?;
        self.append(&line, class == EventClass::Alert)?;
        if let Some(k) = key {
            self.remember(k);
        }
        self.entries.push_back(e);
        Ok(Pushed { event, dropped })
    }

    /// Fsync appended summaries (the 1 s tick).
    pub fn sync(&mut self) -> Result<(), QueueError> {
        if self.unsynced
            && let (Some(f), Some(dir)) = (self.log.as_mut(), &self.dir)
        {
            f.sync_data()
                .map_err(|e| io(&dir.join("events.log"), "cannot fsync", e))?;
            self.unsynced = false;
        }
        Ok(())
    }

    /// The map has stored every event up to `event`: forget them. Returns how many went.
    pub fn ack(&mut self, event: u64) -> Result<usize, QueueError> {
        if event <= self.state.acked {
            return Ok(0);
        }
        self.state.acked = event.min(self.state.next_event - 1);
        let before = self.entries.len();
        self.entries.retain(|e| e.event > event);
        let removed = before - self.entries.len();
        if self.log_lines >= 64 && self.entries.len() * 2 <= self.log_lines {
            self.compact()?;
        } else {
            self.write_state()?;
        }
        Ok(removed)
    }

    fn write_state(&self) -> Result<(), QueueError> {
        let Some(dir) = &self.dir else {
            return Ok(());
        };
        let text = serde_json::to_vec(&self.state)
            .map_err(|e| QueueError(format!("cannot encode the queue state: {e}")))?;
        replace(&dir.join("state.json"), &text)
    }

    /// Rewrite the log with the queued events only, then the state.
    fn compact(&mut self) -> Result<(), QueueError> {
        let Some(dir) = self.dir.clone() else {
            return Ok(());
        };
        self.sync()?;
        let mut text = Vec::new();
        for e in &self.entries {
            serde_json::to_writer(&mut text, e)
                .map_err(|err| QueueError(format!("cannot encode event {}: {err}", e.event)))?;
            text.push(b'\n');
        }
        // The state first: if the log's rename is lost, the old log's acknowledged events
        // are dropped again on open by the new state's `acked`.
        self.write_state()?;
        let path = dir.join("events.log");
        self.log = None;
        replace(&path, &text)?;
        self.log_lines = self.entries.len();
        Ok(())
    }

    /// The events not yet acknowledged, oldest first.
    pub fn unacked(&self) -> impl Iterator<Item = &QueuedEvent> {
        self.entries.iter()
    }

    /// The newest event queued.
    pub fn last(&self) -> Option<&QueuedEvent> {
        self.entries.back()
    }

    /// Events queued.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether nothing waits for an acknowledgement.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The oldest event still queued; the next event's number when none is.
    pub fn oldest(&self) -> u64 {
        self.entries
            .front()
            .map_or(self.state.next_event, |e| e.event)
    }

    /// The highest event acknowledged.
    pub fn acked(&self) -> u64 {
        self.state.acked
    }

    /// The drop counters (kept over restarts).
    pub fn counters(&self) -> QueueCounters {
        self.state.counters
    }
}

/// Replace `path` with `bytes`: write a temporary file beside it, fsync it, rename it over,
/// fsync the directory.
fn replace(path: &Path, bytes: &[u8]) -> Result<(), QueueError> {
    let tmp = path.with_extension("tmp");
    let mut f = File::create(&tmp).map_err(|e| io(&tmp, "cannot create", e))?;
    f.write_all(bytes)
        .map_err(|e| io(&tmp, "cannot write", e))?;
    f.sync_all().map_err(|e| io(&tmp, "cannot fsync", e))?;
    std::fs::rename(&tmp, path).map_err(|e| io(path, "cannot replace", e))?;
    if let Some(dir) = path.parent()
        && let Ok(d) = File::open(dir)
    {
        let _ = d.sync_all();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn alert(i: u64) -> (Option<AlertKey>, serde_json::Value) {
        (
            Some(AlertKey {
                id: i,
                decision_ns: 1000 * i,
            }),
            serde_json::json!({ "n": i }),
        )
    }

    fn push_alert(q: &mut DiskQueue, i: u64) -> Pushed {
        let (k, p) = alert(i);
        q.push(EventClass::Alert, k, p).unwrap()
    }

    fn events(q: &DiskQueue) -> Vec<u64> {
        q.unacked().map(|e| e.event).collect()
    }

    #[test]
    fn events_survive_a_restart_until_acknowledged() {
        let d = ::tests::TestDir::new("uplink-queue", "restart");
        let dir = d.join("q");
        {
            let mut q = DiskQueue::open(Some(&dir), 100).unwrap();
            for i in 1..=5 {
                assert_eq!(push_alert(&mut q, i).event, i);
            }
            assert_eq!(q.ack(2).unwrap(), 2);
            // Dropped without a shutdown, as by SIGKILL.
        }
        let mut q = DiskQueue::open(Some(&dir), 100).unwrap();
        assert_eq!(events(&q), [3, 4, 5]);
        assert_eq!((q.acked(), q.oldest()), (2, 3));
        assert!(q.has_seen(AlertKey {
            id: 5,
            decision_ns: 5000
        }));
        assert!(
            q.has_seen(AlertKey {
                id: 1,
                decision_ns: 1000
            }),
            "acked keys are kept"
        );
        assert!(!q.has_seen(AlertKey {
            id: 5,
            decision_ns: 1
        }));
        // Numbers go on, never reused.
        assert_eq!(push_alert(&mut q, 6).event, 6);
        q.ack(6).unwrap();
        drop(q);
        let q = DiskQueue::open(Some(&dir), 100).unwrap();
        assert!(q.is_empty());
        assert_eq!(q.oldest(), 7);
    }

    #[test]
    fn a_full_queue_drops_summaries_first_then_the_oldest_alerts_and_counts() {
        let d = ::tests::TestDir::new("uplink-queue", "full");
        let dir = d.join("q");
        let mut q = DiskQueue::open(Some(&dir), 4).unwrap();
        push_alert(&mut q, 1);
        q.push(EventClass::Summary, None, serde_json::json!({}))
            .unwrap();
        push_alert(&mut q, 2);
        q.push(EventClass::Summary, None, serde_json::json!({}))
            .unwrap();
        // Full: the summaries go, oldest first.
        assert_eq!(
            push_alert(&mut q, 3).dropped,
            Some((2, EventClass::Summary))
        );
        assert_eq!(
            push_alert(&mut q, 4).dropped,
            Some((4, EventClass::Summary))
        );
        // Alerts alone: the oldest alert goes.
        assert_eq!(push_alert(&mut q, 5).dropped, Some((1, EventClass::Alert)));
        assert_eq!(events(&q), [3, 5, 6, 7]);
        let c = q.counters();
        assert_eq!((c.summaries_dropped, c.alerts_dropped), (2, 1));
        drop(q);
        let q = DiskQueue::open(Some(&dir), 4).unwrap();
        assert_eq!(
            events(&q),
            [3, 5, 6, 7],
            "the tombstones hold over a restart"
        );
        assert_eq!(q.counters(), c);
        assert_eq!(q.oldest(), 3);
    }

    #[test]
    fn the_log_is_compacted_and_a_torn_last_line_is_ignored() {
        let d = ::tests::TestDir::new("uplink-queue", "compact");
        let dir = d.join("q");
        let mut q = DiskQueue::open(Some(&dir), 1000).unwrap();
        for i in 1..=200 {
            push_alert(&mut q, i);
        }
        q.ack(150).unwrap();
        let lines = std::fs::read_to_string(dir.join("events.log"))
            .unwrap()
            .lines()
            .count();
        assert_eq!(lines, 50, "compacted to the unacknowledged events");
        drop(q);
        // A torn append: half a line at the end.
        let mut f = OpenOptions::new()
            .append(true)
            .open(dir.join("events.log"))
            .unwrap();
        write!(f, r#"{{"e":201,"c":"summ"#).unwrap();
        drop(f);
        let q = DiskQueue::open(Some(&dir), 1000).unwrap();
        assert_eq!(q.len(), 50);
        assert_eq!(q.oldest(), 151);
    }

    #[test]
    fn a_corrupt_line_is_an_error_naming_file_and_line() {
        let d = ::tests::TestDir::new("uplink-queue", "corrupt");
        let dir = d.join("q");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("events.log"),
            "{\"e\":1,\"c\":\"alert\",\"p\":{}}\n{\"x\":2}\n",
        )
        .unwrap();
        let e = DiskQueue::open(Some(&dir), 10)
            .err()
            .expect("refused")
            .to_string();
        assert!(e.contains("events.log:2:"), "{e}");
    }
}
