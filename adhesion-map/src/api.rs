//! The read-only HTTP API: a request (method, URL) in, a response out, from the store and
//! the counters. No sockets here; the binary serves it with tiny_http.
//!
//! | path | parameters | answer |
//! |---|---|---|
//! | `GET /api/segments` | `route` (required), `at` (UTC: ms since the epoch or RFC 3339; default now), `segment_m` (10–10 000, default 100) | the fused segments at that time |
//! | `GET /api/reports` | `route` (required), `since`, `until` (UTC; default the 3 h before now, now), `limit` (1–10 000, default 1000) | the alert events behind them |
//! | `GET /api/summaries` | as `/api/reports` | the segment summaries behind them |
//! | `GET /api/vehicles` | none | each vehicle's acknowledgement watermark and last status |
//! | `GET /api/stats` | none | the map's counters |
//! | `GET /` | none | the web page |
//!
//! A parameter that is unknown, repeated, empty or out of range is refused with 400 and a
//! JSON body naming it; another path is 404, another method 405.

use std::sync::atomic::{AtomicU64, Ordering};

use crate::fusion::{FusionSettings, Report, fuse};
use crate::store::Store;

/// The map's counters, shared by the subscriber and the HTTP threads.
#[derive(Debug, Default)]
pub struct MapCounters {
    /// Messages received on the fleet's topics.
    pub received: AtomicU64,
    /// Alert events stored (new).
    pub stored: AtomicU64,
    /// Alert events received again (re-sends), not stored twice.
    pub duplicates: AtomicU64,
    /// Segment summaries stored (new).
    pub summaries_stored: AtomicU64,
    /// Segment summaries received again, not stored twice.
    pub summary_duplicates: AtomicU64,
    /// Payloads that were not JSON objects: dropped.
    pub not_json: AtomicU64,
    /// Payloads of an unknown schema: dropped.
    pub unknown_schema: AtomicU64,
    /// Payloads of a known schema with a bad field: dropped.
    pub invalid: AtomicU64,
    /// Messages whose vehicle differs from their topic's: dropped.
    pub wrong_vehicle: AtomicU64,
    /// Status messages kept.
    pub statuses: AtomicU64,
    /// Acknowledgements published.
    pub acks_sent: AtomicU64,
    /// HTTP requests refused with 400.
    pub bad_requests: AtomicU64,
}

impl MapCounters {
    /// The counters as JSON.
    pub fn to_json(&self) -> serde_json::Value {
        let g = |c: &AtomicU64| c.load(Ordering::Relaxed);
        serde_json::json!({
            "received": g(&self.received),
            "stored": g(&self.stored),
            "duplicates": g(&self.duplicates),
            "summaries_stored": g(&self.summaries_stored),
            "summary_duplicates": g(&self.summary_duplicates),
            "not_json": g(&self.not_json),
            "unknown_schema": g(&self.unknown_schema),
            "invalid": g(&self.invalid),
            "wrong_vehicle": g(&self.wrong_vehicle),
            "statuses": g(&self.statuses),
            "acks_sent": g(&self.acks_sent),
            "bad_requests": g(&self.bad_requests),
        })
    }
}

/// An HTTP response.
#[derive(Clone, Debug, PartialEq)]
pub struct Response {
    /// Status code.
    pub status: u16,
    /// Content type.
    pub content_type: &'static str,
    /// Body.
    pub body: Vec<u8>,
}

fn json(status: u16, v: &serde_json::Value) -> Response {
    Response {
        status,
        content_type: "application/json",
        body: v.to_string().into_bytes(),
    }
}

/// A refused parameter.
struct BadParameter {
    parameter: String,
    message: String,
}

fn bad(parameter: &str, message: impl Into<String>) -> BadParameter {
    BadParameter {
        parameter: parameter.into(),
        message: message.into(),
    }
}

/// The query's parameters, each once, each one of `known`.
struct Query(Vec<(String, String)>);

impl Query {
    fn parse(query: &str, known: &[&str]) -> Result<Self, BadParameter> {
        let mut out: Vec<(String, String)> = Vec::new();
        for (k, v) in form_urlencoded::parse(query.as_bytes()) {
            if !known.contains(&k.as_ref()) {
                return Err(bad(
                    &k,
                    format!("unknown parameter; this path takes {}", known.join(", ")),
                ));
            }
            if out.iter().any(|(x, _)| *x == k) {
                return Err(bad(&k, "given twice"));
            }
            if v.is_empty() {
                return Err(bad(&k, "empty"));
            }
            out.push((k.into_owned(), v.into_owned()));
        }
        Ok(Query(out))
    }

    fn get(&self, k: &str) -> Option<&str> {
        self.0.iter().find(|(x, _)| x == k).map(|(_, v)| v.as_str())
    }

    fn route(&self) -> Result<&str, BadParameter> {
        let r = self.get("route").ok_or_else(|| bad("route", "required"))?;
        if r.len() > 64
            || !r
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
        {
            return Err(bad(
                "route",
                "a route name: letters, digits, - _ . (at most 64)",
            ));
        }
        Ok(r)
    }

    fn time(&self, k: &str, default: i64) -> Result<i64, BadParameter> {
        let Some(v) = self.get(k) else {
            return Ok(default);
        };
        v.parse::<i64>()
            .ok()
            .filter(|ms| (0..=253_402_300_799_000).contains(ms))
            .or_else(|| fleet_protocol::time::parse_rfc3339_ms(v))
            .ok_or_else(|| {
                bad(
                    k,
                    format!("`{v}` is neither ms since the epoch nor RFC 3339 UTC"),
                )
            })
    }

    fn number(&self, k: &str, default: f64, lo: f64, hi: f64) -> Result<f64, BadParameter> {
        let Some(v) = self.get(k) else {
            return Ok(default);
        };
        v.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite() && (lo..=hi).contains(x))
            .ok_or_else(|| bad(k, format!("`{v}` is not a number in {lo}–{hi}")))
    }
}

/// The page.
const PAGE: &str = include_str!("page.html");

/// Answer `method url` at `now_ms`.
pub fn handle(
    store: &Store,
    counters: &MapCounters,
    method: &str,
    url: &str,
    now_ms: i64,
) -> Response {
    if method != "GET" && method != "HEAD" {
        return json(405, &serde_json::json!({ "error": "read-only: GET only" }));
    }
    let (path, query) = url.split_once('?').unwrap_or((url, ""));
    let result = match path {
        "/" | "/index.html" => {
            return Response {
                status: 200,
                content_type: "text/html; charset=utf-8",
                body: PAGE.as_bytes().to_vec(),
            };
        }
        "/api/segments" => segments_of(store, query, now_ms),
        "/api/reports" => reports_of(store, query, now_ms),
        "/api/summaries" => summaries_of(store, query, now_ms),
        "/api/vehicles" => Query::parse(query, &[]).map(|_| match store.vehicles() {
            Ok(v) => json(200, &serde_json::json!({ "vehicles": v })),
            Err(e) => json(500, &serde_json::json!({ "error": e.to_string() })),
        }),
        "/api/stats" => Query::parse(query, &[]).map(|_| {
            let mut v = counters.to_json();
            if let Ok(n) = store.alert_count() {
                v["alert_events"] = n.into();
            }
            if let Ok(n) = store.summary_count() {
                v["summaries"] = n.into();
            }
            json(200, &v)
        }),
        _ => {
            return json(
                404,
                &serde_json::json!({ "error": format!("no such path: {path}") }),
            );
        }
    };
    result.unwrap_or_else(|b| {
        counters.bad_requests.fetch_add(1, Ordering::Relaxed);
        json(
            400,
            &serde_json::json!({ "error": b.message, "parameter": b.parameter }),
        )
    })
}

fn segments_of(store: &Store, query: &str, now_ms: i64) -> Result<Response, BadParameter> {
    let q = Query::parse(query, &["route", "at", "segment_m"])?;
    let route = q.route()?;
    let at = q.time("at", now_ms)?;
    let settings = FusionSettings {
        segment_m: q.number("segment_m", 100.0, 10.0, 10_000.0)?,
        ..FusionSettings::default()
    };
    let since = at - settings.horizon_ms;
    let reports = store
        .alerts(route, since, at, 1_000_000)
        .and_then(|alerts| {
            let summaries = store.summaries(route, since, at, 1_000_000)?;
            Ok(alerts
                .iter()
                .filter_map(|r| Report::of_alert(&r.message))
                .chain(summaries.iter().filter_map(Report::of_summary))
                .collect::<Vec<_>>())
        });
    Ok(match reports {
        Ok(reports) => json(
            200,
            &serde_json::json!({
                "route": route,
                "at_ms": at,
                "at": fleet_protocol::time::rfc3339_ms(at),
                "segment_m": settings.segment_m,
                "tau_s": settings.tau_ms / 1000.0,
                "segments": fuse(&reports, at, &settings),
            }),
        ),
        Err(e) => json(500, &serde_json::json!({ "error": e.to_string() })),
    })
}

/// The time window and limit of `/api/reports` and `/api/summaries`.
fn listing(q: &Query, now_ms: i64) -> Result<(i64, i64, usize), BadParameter> {
    let until = q.time("until", now_ms)?;
    let since = q.time("since", until - FusionSettings::default().horizon_ms)?;
    if since > until {
        return Err(bad("since", "after `until`"));
    }
    let limit = q.number("limit", 1000.0, 1.0, 10_000.0)? as usize;
    Ok((since, until, limit))
}

fn reports_of(store: &Store, query: &str, now_ms: i64) -> Result<Response, BadParameter> {
    let q = Query::parse(query, &["route", "since", "until", "limit"])?;
    let route = q.route()?;
    let (since, until, limit) = listing(&q, now_ms)?;
    Ok(match store.alerts(route, since, until, limit) {
        Ok(rows) => json(200, &serde_json::json!({ "route": route, "reports": rows })),
        Err(e) => json(500, &serde_json::json!({ "error": e.to_string() })),
    })
}

fn summaries_of(store: &Store, query: &str, now_ms: i64) -> Result<Response, BadParameter> {
    let q = Query::parse(query, &["route", "since", "until", "limit"])?;
    let route = q.route()?;
    let (since, until, limit) = listing(&q, now_ms)?;
    Ok(match store.summaries(route, since, until, limit) {
        Ok(rows) => json(
            200,
            &serde_json::json!({ "route": route, "summaries": rows }),
        ),
        Err(e) => json(500, &serde_json::json!({ "error": e.to_string() })),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn get(store: &Store, url: &str) -> (u16, serde_json::Value) {
        let r = handle(store, &MapCounters::default(), "GET", url, 10_000_000);
        (
            r.status,
            serde_json::from_slice(&r.body).unwrap_or_default(),
        )
    }

    #[test]
    fn bad_parameters_are_refused_with_400_naming_them() {
        let store = Store::open(None).unwrap();
        for (url, parameter) in [
            ("/api/segments", "route"),
            ("/api/segments?route=line&at=yesterday", "at"),
            ("/api/segments?route=line&at=-5", "at"),
            ("/api/segments?route=line&segment_m=0", "segment_m"),
            ("/api/segments?route=line&segment_m=NaN", "segment_m"),
            ("/api/segments?route=li%2Fne", "route"),
            ("/api/segments?route=line&route=demo", "route"),
            ("/api/segments?route=line&colour=red", "colour"),
            ("/api/reports?route=line&limit=0", "limit"),
            ("/api/summaries?route=line&until=soon", "until"),
            ("/api/reports?route=line&since=9000000&until=1000", "since"),
            ("/api/vehicles?x=1", "x"),
            ("/api/segments?route=", "route"),
        ] {
            let (status, body) = get(&store, url);
            assert_eq!(status, 400, "{url}: {body}");
            assert_eq!(body["parameter"], parameter, "{url}: {body}");
        }
        assert_eq!(get(&store, "/api/nothing").0, 404);
        let r = handle(&store, &MapCounters::default(), "POST", "/api/stats", 0);
        assert_eq!(r.status, 405);
    }

    #[test]
    fn good_requests_answer_json() {
        let store = Store::open(None).unwrap();
        let (status, body) = get(
            &store,
            "/api/segments?route=line&at=2026-12-18T10:00:00Z&segment_m=50",
        );
        assert_eq!(status, 200, "{body}");
        assert_eq!(body["segment_m"], 50.0);
        assert_eq!(body["at"], "2026-12-18T10:00:00.000Z");
        assert_eq!(get(&store, "/api/reports?route=line").0, 200);
        assert_eq!(
            get(&store, "/api/summaries?route=line").1["summaries"],
            serde_json::json!([])
        );
        assert_eq!(
            get(&store, "/api/vehicles").1["vehicles"],
            serde_json::json!([])
        );
        assert_eq!(get(&store, "/api/stats").1["alert_events"], 0);
        let page = handle(&store, &MapCounters::default(), "GET", "/", 0);
        assert_eq!(
            (page.status, page.content_type),
            (200, "text/html; charset=utf-8")
        );
    }
}
