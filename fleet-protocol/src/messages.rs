//! The JSON messages, each with a `schema` naming its type and version.

use serde::{Deserialize, Serialize};
use shm_types::{
    AdhesionAlert, AdhesionLevel, AdhesionSummary, AlertKind, AlertState, DriverCategory,
    JudgementSource, TravelDirection, UnknownReason, UnknownValue, WheelsetMask,
};

/// Schema of [`AlertMessage`]: version 2 adds [`AlertMessage::wheelset_judgements`].
pub const ALERT_SCHEMA: &str = "creepforce.fleet.alert/2";
/// The alert schema before [`AlertMessage::wheelset_judgements`]: still decoded (by
/// [`decode_alert`], the field `None`), so that a map upgraded before its vehicles, or
/// holding their earlier events, reads them.
pub const ALERT_SCHEMA_V1: &str = "creepforce.fleet.alert/1";
/// Schema of [`SummaryMessage`].
pub const SUMMARY_SCHEMA: &str = "creepforce.fleet.summary/1";
/// Schema of [`StatusMessage`].
pub const STATUS_SCHEMA: &str = "creepforce.fleet.status/1";
/// Schema of [`AckMessage`].
pub const ACK_SCHEMA: &str = "creepforce.fleet.ack/1";

/// Why a payload was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DecodeError {
    /// Not a JSON object.
    #[error("not a JSON object: {0}")]
    NotJson(String),
    /// A JSON object without a `schema` string, or with another one than expected.
    #[error("unknown schema {found:?} (expected {})", expected.join(" or "))]
    UnknownSchema {
        /// What the payload said (`None`: no `schema` string).
        found: Option<String>,
        /// What this reader reads.
        expected: &'static [&'static str],
    },
    /// The schema is known but a field is missing or wrong.
    #[error("{schema}: {message}")]
    Invalid {
        /// The schema.
        schema: &'static str,
        /// serde's message, after the path of the field it is about.
        message: String,
    },
}

/// Decode `payload` as a `T` if its `schema` is one of `accepted`, parsing it once.
fn decode<T: for<'de> Deserialize<'de>>(
    payload: &[u8],
    accepted: &'static [&'static str],
) -> Result<T, DecodeError> {
    let value: serde_json::Value =
        serde_json::from_slice(payload).map_err(|e| DecodeError::NotJson(e.to_string()))?;
    let Some(object) = value.as_object() else {
        return Err(DecodeError::NotJson("not an object".into()));
    };
    let found = object.get("schema").and_then(|s| s.as_str());
    let Some(schema) = accepted.iter().copied().find(|a| found == Some(*a)) else {
        return Err(DecodeError::UnknownSchema {
            found: found.map(str::to_owned),
            expected: accepted,
        });
    };
    // The path names a nested field: "wheelset_judgements: missing field `RF`".
    serde_path_to_error::deserialize(value).map_err(|e| DecodeError::Invalid {
        schema,
        message: e.to_string(),
    })
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// One alert event of one vehicle, as the map stores it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AlertMessage {
    /// [`ALERT_SCHEMA`].
    pub schema: String,
    /// The vehicle id.
    pub vehicle: String,
    /// The uplink's event number: per vehicle, from 1, contiguous, never reused.
    pub event: u64,
    /// The oldest event still in the vehicle's queue when this was sent: every event below
    /// it was acknowledged or dropped (and counted) on the vehicle, so the map need not wait
    /// for it.
    pub oldest_queued: u64,
    /// The episode: the monitor's id of the raise (raise, updates and clear share it).
    pub episode: u64,
    /// The monitor's id of this event (increasing; gaps after a restart).
    pub alert_id: u64,
    /// What it is about.
    pub kind: AlertKind,
    /// Raised, updated, cleared.
    pub state: AlertState,
    /// The level (for `cleared`, the level now in force).
    pub level: AdhesionLevel,
    /// The driver's category of the level, if it has one.
    pub category: Option<DriverCategory>,
    /// Confidence, 0–1.
    pub confidence: f64,
    /// μ, with its band; null when not estimated.
    pub mu: Option<f64>,
    /// Lower end of μ's band.
    pub mu_low: Option<f64>,
    /// Upper end of μ's band.
    pub mu_high: Option<f64>,
    /// The wheelsets that point to it (FF, FR, RF, RR).
    pub wheelsets: Vec<String>,
    /// Every wheelset's judgement at the decision, by name (FF, FR, RF, RR): its level, why
    /// it is `unknown`, and whether its own evidence or its bogie's gave it. Present in a
    /// version-2 message, absent in a version-1 one ([`decode_alert`] holds both).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wheelset_judgements: Option<WheelsetJudgements>,
    /// The route's name; null without one (the paper's tangent runs).
    pub route: Option<String>,
    /// The installed route's checksum (hex; `0` without a route).
    pub route_checksum: String,
    /// Which way the vehicle ran.
    pub direction: TravelDirection,
    /// The body centre's position on the route (m).
    pub position_m: Option<f64>,
    /// Start of the span the alert is about (m).
    pub span_start_m: Option<f64>,
    /// End of the span (m).
    pub span_end_m: Option<f64>,
    /// Standard deviation of the positions (m).
    pub position_sd_m: Option<f64>,
    /// The vehicle's run time of the triggering estimate (s).
    pub t_s: f64,
    /// The vehicle PC's CLOCK_MONOTONIC at the decision (ns).
    pub monotonic_ns: u64,
    /// UTC of the decision, milliseconds since the Unix epoch.
    pub utc_ms: i64,
    /// The same as RFC 3339 text.
    pub utc: String,
}

/// One wheelset's judgement in an [`AlertMessage`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelsetJudgement {
    /// Its level (`unknown` where not judged).
    pub level: AdhesionLevel,
    /// Why it is `unknown`; null when judged.
    pub reason: Option<UnknownReason>,
    /// What the level rests on: the wheelset's own evidence, its bogie's, or none.
    pub source: JudgementSource,
}

/// The judgement of each of the four wheelsets, by name: serde requires every one and
/// refuses any other.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelsetJudgements {
    /// The front bogie's leading wheelset.
    #[serde(rename = "FF")]
    pub ff: WheelsetJudgement,
    /// The front bogie's trailing wheelset.
    #[serde(rename = "FR")]
    pub fr: WheelsetJudgement,
    /// The rear bogie's leading wheelset.
    #[serde(rename = "RF")]
    pub rf: WheelsetJudgement,
    /// The rear bogie's trailing wheelset.
    #[serde(rename = "RR")]
    pub rr: WheelsetJudgement,
}

impl WheelsetJudgements {
    /// Build from each wheelset's index (0–3, FF FR RF RR, as [`WheelsetMask::NAMES`]).
    pub fn try_from_fn<E>(
        mut judge: impl FnMut(usize) -> Result<WheelsetJudgement, E>,
    ) -> Result<Self, E> {
        Ok(WheelsetJudgements {
            ff: judge(0)?,
            fr: judge(1)?,
            rf: judge(2)?,
            rr: judge(3)?,
        })
    }

    /// Each wheelset's name and judgement, in [`WheelsetMask::NAMES`]' order.
    pub fn iter(&self) -> impl Iterator<Item = (&'static str, &WheelsetJudgement)> {
        WheelsetMask::NAMES
            .into_iter()
            .zip([&self.ff, &self.fr, &self.rf, &self.rr])
    }
}

/// What the uplink adds to the monitor's alert.
#[derive(Clone, Debug, PartialEq)]
pub struct AlertContext<'a> {
    /// The vehicle id.
    pub vehicle: &'a str,
    /// The event number the uplink gives it.
    pub event: u64,
    /// The oldest event in the uplink's queue (this one, if the queue was empty).
    pub oldest_queued: u64,
    /// The route's name.
    pub route: Option<&'a str>,
    /// UTC of the decision (ms since the epoch): the uplink's wall clock at receipt, less
    /// the monotonic time since the decision.
    pub utc_ms: i64,
}

impl AlertMessage {
    /// The message of the monitor's alert `a`.
    pub fn from_wire(a: &AdhesionAlert, ctx: &AlertContext<'_>) -> Result<Self, UnknownValue> {
        let level = a.level()?;
        Ok(AlertMessage {
            schema: ALERT_SCHEMA.into(),
            vehicle: ctx.vehicle.into(),
            event: ctx.event,
            oldest_queued: ctx.oldest_queued,
            episode: a.episode,
            alert_id: a.id,
            kind: a.kind()?,
            state: a.state()?,
            level,
            category: level.driver_category(),
            confidence: a.confidence,
            mu: finite(a.mu),
            mu_low: finite(a.mu_low),
            mu_high: finite(a.mu_high),
            wheelsets: a
                .wheelsets()
                .names()
                .into_iter()
                .map(str::to_owned)
                .collect(),
            wheelset_judgements: Some(WheelsetJudgements::try_from_fn(|w| {
                let reason = UnknownReason::from_wire(a.wheelset_reasons[w])?;
                Ok(WheelsetJudgement {
                    level: a.wheelset_level(w)?,
                    reason: (reason != UnknownReason::None).then_some(reason),
                    source: a.wheelset_source(w)?,
                })
            })?),
            route: ctx.route.map(str::to_owned),
            route_checksum: format!("{:x}", a.route_checksum),
            direction: a.direction()?,
            position_m: finite(a.position),
            span_start_m: finite(a.span_start_m),
            span_end_m: finite(a.span_end_m),
            position_sd_m: finite(a.position_sd_m),
            t_s: a.t,
            monotonic_ns: a.decision_ns,
            utc_ms: ctx.utc_ms,
            utc: crate::time::rfc3339_ms(ctx.utc_ms),
        })
    }

    /// The JSON payload.
    pub fn to_json(&self) -> Vec<u8> {
        serde_json::to_vec(self).unwrap_or_default()
    }

    /// The span on the route this alert is about (m, low end first): its span, or its
    /// position when it has no span; `None` without either.
    pub fn span(&self) -> Option<(f64, f64)> {
        match (self.span_start_m, self.span_end_m, self.position_m) {
            (Some(a), Some(b), _) => Some((a.min(b), a.max(b))),
            (_, _, Some(x)) => Some((x, x)),
            _ => None,
        }
    }
}

/// Decode an alert payload, of [`ALERT_SCHEMA`] or [`ALERT_SCHEMA_V1`]. A version-2 alert
/// must carry `wheelset_judgements` and a version-1 alert must not; which wheelsets it
/// judges serde checks ([`WheelsetJudgements`]).
pub fn decode_alert(payload: &[u8]) -> Result<AlertMessage, DecodeError> {
    let m: AlertMessage = decode(payload, &[ALERT_SCHEMA, ALERT_SCHEMA_V1])?;
    let (schema, message) = match (m.schema == ALERT_SCHEMA, m.wheelset_judgements.is_some()) {
        (true, true) | (false, false) => return Ok(m),
        (true, false) => (
            ALERT_SCHEMA,
            "wheelset_judgements: missing (version 2 judges every wheelset)",
        ),
        (false, true) => (
            ALERT_SCHEMA_V1,
            "wheelset_judgements: not in version 1 (added in version 2)",
        ),
    };
    Err(DecodeError::Invalid {
        schema,
        message: message.into(),
    })
}

/// One segment's summary of one vehicle's judgements: what its wheelsets were judged on
/// `start_m`–`end_m` of the route as it passed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SummaryMessage {
    /// [`SUMMARY_SCHEMA`].
    pub schema: String,
    /// The vehicle id.
    pub vehicle: String,
    /// The uplink's event number (shared with the alerts: per vehicle, from 1, contiguous).
    pub event: u64,
    /// As [`AlertMessage::oldest_queued`].
    pub oldest_queued: u64,
    /// The monitor's number of the summary in its run.
    pub summary_seq: u64,
    /// The route's name.
    pub route: Option<String>,
    /// The installed route's checksum (hex).
    pub route_checksum: String,
    /// Start of the segment (m).
    pub start_m: f64,
    /// End of the segment (m).
    pub end_m: f64,
    /// The level judged in most wheelset-windows there; `unknown` when none was judged.
    pub level: AdhesionLevel,
    /// The driver's category of the level, if it has one.
    pub category: Option<DriverCategory>,
    /// Mean confidence of the windows at `level`.
    pub confidence: Option<f64>,
    /// Mean μ of those windows.
    pub mu: Option<f64>,
    /// Lowest lower end of their μ bands.
    pub mu_low: Option<f64>,
    /// Highest upper end of their μ bands.
    pub mu_high: Option<f64>,
    /// Observations: wheelset-windows judged there.
    pub judged: u32,
    /// Wheelset-windows `unknown` there.
    pub unknown: u32,
    /// Wheelset-windows at `level`.
    pub at_level: u32,
    /// Which way the vehicle ran.
    pub direction: TravelDirection,
    /// The vehicle's run time of the first and last window (s).
    pub t_first_s: f64,
    /// See `t_first_s`.
    pub t_last_s: f64,
    /// The vehicle PC's CLOCK_MONOTONIC when it was made (ns).
    pub monotonic_ns: u64,
    /// UTC when it was made, ms since the Unix epoch.
    pub utc_ms: i64,
    /// The same as RFC 3339 text.
    pub utc: String,
}

/// What the uplink adds to the monitor's summary.
#[derive(Clone, Debug, PartialEq)]
pub struct SummaryContext<'a> {
    /// The vehicle id.
    pub vehicle: &'a str,
    /// The route's name.
    pub route: Option<&'a str>,
    /// UTC when it was made (ms since the epoch).
    pub utc_ms: i64,
}

impl SummaryMessage {
    /// The message of the monitor's summary `s` (event numbers 0: the queue gives them).
    pub fn from_wire(s: &AdhesionSummary, ctx: &SummaryContext<'_>) -> Result<Self, UnknownValue> {
        let level = s.level()?;
        Ok(SummaryMessage {
            schema: SUMMARY_SCHEMA.into(),
            vehicle: ctx.vehicle.into(),
            event: 0,
            oldest_queued: 0,
            summary_seq: s.seq,
            route: ctx.route.map(str::to_owned),
            route_checksum: format!("{:x}", s.route_checksum),
            start_m: s.start_m,
            end_m: s.end_m,
            level,
            category: level.driver_category(),
            confidence: finite(s.confidence),
            mu: finite(s.mu),
            mu_low: finite(s.mu_low),
            mu_high: finite(s.mu_high),
            judged: s.judged,
            unknown: s.unknown,
            at_level: s.at_level,
            direction: s.direction()?,
            t_first_s: s.t_first,
            t_last_s: s.t_last,
            monotonic_ns: s.decision_ns,
            utc_ms: ctx.utc_ms,
            utc: crate::time::rfc3339_ms(ctx.utc_ms),
        })
    }

    /// The JSON payload.
    pub fn to_json(&self) -> Vec<u8> {
        serde_json::to_vec(self).unwrap_or_default()
    }
}

/// Decode a summary payload.
pub fn decode_summary(payload: &[u8]) -> Result<SummaryMessage, DecodeError> {
    decode(payload, &[SUMMARY_SCHEMA])
}

/// Whether the uplink is connected (its last will says `offline`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LinkState {
    /// Connected and sending.
    Online,
    /// Gone: the broker's last will for the vehicle, or the uplink's clean exit.
    Offline,
}

/// The uplink's state and counters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StatusMessage {
    /// [`STATUS_SCHEMA`].
    pub schema: String,
    /// The vehicle id.
    pub vehicle: String,
    /// Online or offline.
    pub state: LinkState,
    /// UTC (ms since the epoch); 0 in the last will, which is written at connection.
    pub utc_ms: i64,
    /// Events in the queue, not yet acknowledged.
    pub queued: u64,
    /// The highest event acknowledged by the map.
    pub acked: u64,
    /// Alert events dropped because the queue was full of alerts.
    pub alerts_dropped: u64,
    /// Summaries dropped to make room.
    pub summaries_dropped: u64,
    /// Alerts received from the monitor.
    pub alerts_received: u64,
    /// Alerts of the monitor refused (unknown wire values), counted.
    pub alerts_rejected: u64,
}

impl StatusMessage {
    /// The last will: `offline`, counters zero (unknown at that moment).
    pub fn last_will(vehicle: &str) -> Self {
        StatusMessage {
            schema: STATUS_SCHEMA.into(),
            vehicle: vehicle.into(),
            state: LinkState::Offline,
            utc_ms: 0,
            queued: 0,
            acked: 0,
            alerts_dropped: 0,
            summaries_dropped: 0,
            alerts_received: 0,
            alerts_rejected: 0,
        }
    }

    /// The JSON payload.
    pub fn to_json(&self) -> Vec<u8> {
        serde_json::to_vec(self).unwrap_or_default()
    }
}

/// Decode a status payload.
pub fn decode_status(payload: &[u8]) -> Result<StatusMessage, DecodeError> {
    decode(payload, &[STATUS_SCHEMA])
}

/// The map's acknowledgement to one vehicle: every event up to `event` is stored (or was
/// dropped on the vehicle, by its `oldest_queued`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AckMessage {
    /// [`ACK_SCHEMA`].
    pub schema: String,
    /// The vehicle id.
    pub vehicle: String,
    /// The highest event such that it and every one before it is stored.
    pub event: u64,
}

impl AckMessage {
    /// The acknowledgement of `event` to `vehicle`.
    pub fn new(vehicle: &str, event: u64) -> Self {
        AckMessage {
            schema: ACK_SCHEMA.into(),
            vehicle: vehicle.into(),
            event,
        }
    }

    /// The JSON payload.
    pub fn to_json(&self) -> Vec<u8> {
        serde_json::to_vec(self).unwrap_or_default()
    }
}

/// Decode an acknowledgement.
pub fn decode_ack(payload: &[u8]) -> Result<AckMessage, DecodeError> {
    decode(payload, &[ACK_SCHEMA])
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::WheelsetMask;

    #[test]
    fn a_summary_round_trips_and_an_unknown_level_is_null_filled() {
        let wire = AdhesionSummary {
            version: shm_types::WIRE_VERSION,
            level: AdhesionLevel::Unknown.to_wire(),
            seq: 4,
            start_m: 300.0,
            end_m: 400.0,
            confidence: f64::NAN,
            mu: f64::NAN,
            mu_low: f64::NAN,
            mu_high: f64::NAN,
            judged: 0,
            unknown: 96,
            at_level: 0,
            direction: TravelDirection::Increasing.to_wire(),
            t_first: 10.0,
            t_last: 15.0,
            decision_ns: 5,
            route_checksum: 0xfe,
        };
        let ctx = SummaryContext {
            vehicle: "317",
            route: Some("line"),
            utc_ms: 1_700_000_000_000,
        };
        let m = SummaryMessage::from_wire(&wire, &ctx).expect("known values");
        assert_eq!(
            (m.level, m.confidence, m.category),
            (AdhesionLevel::Unknown, None, None)
        );
        assert_eq!(m.route_checksum, "fe");
        let back = decode_summary(&m.to_json()).expect("decodes");
        assert_eq!(back, m);
        // An alert is not a summary.
        assert!(matches!(
            decode_summary(br#"{"schema":"creepforce.fleet.alert/1"}"#),
            Err(DecodeError::UnknownSchema { .. })
        ));
        let bad = AdhesionSummary { level: 99, ..wire };
        assert!(SummaryMessage::from_wire(&bad, &ctx).is_err());
    }

    fn wire() -> AdhesionAlert {
        AdhesionAlert {
            version: shm_types::WIRE_VERSION,
            kind: AlertKind::LowAdhesion.to_wire(),
            state: AlertState::Raised.to_wire(),
            level: AdhesionLevel::Low.to_wire(),
            id: 7,
            seq: 1000,
            t: 12.5,
            position: 850.0,
            span_start_m: 830.0,
            span_end_m: 862.0,
            position_sd_m: f64::NAN,
            confidence: 0.97,
            mu: 0.05,
            mu_low: 0.04,
            mu_high: 0.06,
            wheelsets: (WheelsetMask::FF | WheelsetMask::RR).bits(),
            direction: TravelDirection::Increasing.to_wire(),
            wheelset_levels: [
                AdhesionLevel::Low.to_wire(),
                AdhesionLevel::Unknown.to_wire(),
                AdhesionLevel::Wet.to_wire(),
                AdhesionLevel::Low.to_wire(),
            ],
            wheelset_reasons: [0, UnknownReason::NoExcitation.to_wire(), 0, 0],
            decision_ns: 123_456_789,
            route_checksum: 0xabc,
            episode: 7,
            wheelset_sources: [
                JudgementSource::Longitudinal.to_wire(),
                JudgementSource::None.to_wire(),
                JudgementSource::Longitudinal.to_wire(),
                JudgementSource::Bogie.to_wire(),
            ],
        }
    }

    fn ctx() -> AlertContext<'static> {
        AlertContext {
            vehicle: "317",
            event: 3,
            oldest_queued: 2,
            route: Some("line"),
            utc_ms: 1_800_000_000_000,
        }
    }

    #[test]
    fn an_alert_round_trips_with_nan_as_null() {
        let m = AlertMessage::from_wire(&wire(), &ctx()).unwrap();
        let json = m.to_json();
        let text = String::from_utf8(json.clone()).unwrap();
        assert!(text.contains(r#""position_sd_m":null"#), "{text}");
        assert!(text.contains(r#""kind":"LOW_ADHESION""#), "{text}");
        assert!(text.contains(r#""wheelsets":["FF","RR"]"#), "{text}");
        assert!(text.contains(r#""category":"reportable""#), "{text}");
        assert!(
            text.contains(r#""schema":"creepforce.fleet.alert/2""#),
            "{text}"
        );
        assert_eq!(decode_alert(&json).unwrap(), m);
        assert_eq!(m.span(), Some((830.0, 862.0)));
    }

    #[test]
    fn an_alert_carries_every_wheelsets_judgement() {
        let m = AlertMessage::from_wire(&wire(), &ctx()).unwrap();
        let text = String::from_utf8(m.to_json()).unwrap();
        assert!(
            text.contains(r#""FR":{"level":"unknown","reason":"no_excitation","source":"none"}"#),
            "{text}"
        );
        assert!(
            text.contains(r#""RR":{"level":"low","reason":null,"source":"bogie"}"#),
            "{text}"
        );
        let judged = m.wheelset_judgements.expect("a version-2 alert");
        let names: Vec<&str> = judged.iter().map(|(name, _)| name).collect();
        assert_eq!(names, ["FF", "FR", "RF", "RR"]);
        assert_eq!(judged.rf.level, AdhesionLevel::Wet);
        // An unknown source on the wire is refused, as an unknown level is.
        let mut a = wire();
        a.wheelset_sources[2] = 99;
        assert!(AlertMessage::from_wire(&a, &ctx()).is_err());
    }

    #[test]
    fn a_version_1_alert_still_decodes_without_wheelset_judgements() {
        let mut v: serde_json::Value =
            serde_json::from_slice(&AlertMessage::from_wire(&wire(), &ctx()).unwrap().to_json())
                .unwrap();
        v["schema"] = ALERT_SCHEMA_V1.into();
        v.as_object_mut().unwrap().remove("wheelset_judgements");
        let m = decode_alert(v.to_string().as_bytes()).expect("a version-1 alert");
        assert_eq!(m.schema, ALERT_SCHEMA_V1);
        assert!(m.wheelset_judgements.is_none());
        // And is written again as it came, without the field.
        assert!(
            !String::from_utf8(m.to_json())
                .unwrap()
                .contains("wheelset_judgements")
        );
        assert_eq!(m.level, AdhesionLevel::Low);
        // A bad version-1 alert is told as such, not retried as version 2.
        let mut bad = v.clone();
        bad["extra"] = 1.into();
        assert!(matches!(
            decode_alert(bad.to_string().as_bytes()),
            Err(DecodeError::Invalid { schema, .. }) if schema == ALERT_SCHEMA_V1
        ));
        // Nor does a version-1 alert carry judgements.
        let mut judged: serde_json::Value =
            serde_json::from_slice(&AlertMessage::from_wire(&wire(), &ctx()).unwrap().to_json())
                .unwrap();
        judged["schema"] = ALERT_SCHEMA_V1.into();
        assert!(matches!(
            decode_alert(judged.to_string().as_bytes()),
            Err(DecodeError::Invalid { schema, .. }) if schema == ALERT_SCHEMA_V1
        ));
    }

    #[test]
    fn a_version_2_alert_must_judge_every_wheelset() {
        let full: serde_json::Value =
            serde_json::from_slice(&AlertMessage::from_wire(&wire(), &ctx()).unwrap().to_json())
                .unwrap();
        assert!(decode_alert(full.to_string().as_bytes()).is_ok());
        let mut none = full.clone();
        none.as_object_mut().unwrap().remove("wheelset_judgements");
        let mut three = full.clone();
        three["wheelset_judgements"]
            .as_object_mut()
            .unwrap()
            .remove("RF");
        let mut renamed = full.clone();
        let rr = three["wheelset_judgements"]["RR"].clone();
        renamed["wheelset_judgements"]
            .as_object_mut()
            .unwrap()
            .remove("RR");
        renamed["wheelset_judgements"]["R3"] = rr;
        // Each refusal names the field and what is wrong with it.
        for (v, names) in [(none, "missing"), (three, "`RF`"), (renamed, "`R3`")] {
            let e = decode_alert(v.to_string().as_bytes()).unwrap_err();
            assert!(
                matches!(&e, DecodeError::Invalid { schema, message }
                    if *schema == ALERT_SCHEMA
                        && message.starts_with("wheelset_judgements")
                        && message.contains(names)),
                "{names}: {e}"
            );
        }
    }

    #[test]
    fn bad_payloads_are_told_apart() {
        assert!(matches!(
            decode_alert(b"{not json"),
            Err(DecodeError::NotJson(_))
        ));
        assert!(matches!(
            decode_alert(b"[1,2]"),
            Err(DecodeError::NotJson(_))
        ));
        let e = decode_alert(br#"{"schema":"creepforce.fleet.alert/9"}"#).unwrap_err();
        assert!(matches!(
            e,
            DecodeError::UnknownSchema { found: Some(_), .. }
        ));
        // The error names every schema the reader accepts.
        assert_eq!(
            e.to_string(),
            "unknown schema Some(\"creepforce.fleet.alert/9\") \
             (expected creepforce.fleet.alert/2 or creepforce.fleet.alert/1)"
        );
        assert!(matches!(
            decode_alert(br#"{"event":1}"#),
            Err(DecodeError::UnknownSchema { found: None, .. })
        ));
        let mut v: serde_json::Value =
            serde_json::from_slice(&AlertMessage::from_wire(&wire(), &ctx()).unwrap().to_json())
                .unwrap();
        v["level"] = "slippery".into();
        let e = decode_alert(v.to_string().as_bytes()).unwrap_err();
        assert!(
            matches!(&e, DecodeError::Invalid { message, .. } if message.starts_with("level: unknown level `slippery`")),
            "{e}"
        );
        // An ack is not an alert.
        assert!(matches!(
            decode_alert(&AckMessage::new("317", 1).to_json()),
            Err(DecodeError::UnknownSchema { .. })
        ));
    }

    #[test]
    fn an_unknown_wire_value_is_refused() {
        let mut a = wire();
        a.level = 99;
        assert!(AlertMessage::from_wire(&a, &ctx()).is_err());
    }

    #[test]
    fn status_and_ack_round_trip() {
        let s = StatusMessage::last_will("317");
        assert_eq!(decode_status(&s.to_json()).unwrap(), s);
        let a = AckMessage::new("317", 42);
        assert_eq!(decode_ack(&a.to_json()).unwrap(), a);
    }
}
