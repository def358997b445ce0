//! Parsing the config text key by key, collecting every problem instead of stopping at the
//! first.

use std::collections::HashMap;
use std::path::PathBuf;

use toml::{Table, Value};

use crate::{BadRowPolicy, Config, UplinkTls};

/// How bad a problem is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Severity {
    /// The processes refuse to start.
    Error,
    /// Allowed, but probably not what was meant.
    Warning,
}

/// One problem of a config file.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    /// Error or warning.
    pub severity: Severity,
    /// Dotted key (`monitor.alert.min_confidence`); empty for a syntax error.
    pub key: String,
    /// 1-based line of the key (or of the syntax error), when known.
    pub line: Option<usize>,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl std::fmt::Display for Problem {
    /// `12: error: key `monitor.cpu`: …` (the caller puts the file name in front).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if let Some(line) = self.line {
            write!(f, "{line}: ")?;
        } else {
            write!(f, " ")?;
        }
        let sev = match self.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        };
        if self.key.is_empty() {
            write!(f, "{sev}: {}", self.message)
        } else {
            write!(f, "{sev}: key `{}`: {}", self.key, self.message)
        }
    }
}

/// 1-based line of a byte offset (counted in bytes: an offset inside a multi-byte character
/// must not panic).
fn line_of(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    text.as_bytes()[..end]
        .iter()
        .filter(|b| **b == b'\n')
        .count()
        + 1
}

/// Line of every dotted key, from the spanned parse.
fn key_lines(text: &str) -> HashMap<String, usize> {
    fn walk(
        t: &toml::de::DeTable<'_>,
        prefix: &str,
        line: &dyn Fn(usize) -> usize,
        out: &mut HashMap<String, usize>,
    ) {
        for (k, v) in t {
            let key = if prefix.is_empty() {
                k.get_ref().to_string()
            } else {
                format!("{prefix}.{}", k.get_ref())
            };
            out.insert(key.clone(), line(k.span().start));
            if let toml::de::DeValue::Table(inner) = v.get_ref() {
                walk(inner, &key, line, out);
            }
        }
    }
    let line = |offset: usize| line_of(text, offset);
    let mut out = HashMap::new();
    if let Ok(doc) = toml::de::DeTable::parse(text) {
        walk(doc.get_ref(), "", &line, &mut out);
    }
    out
}

/// Collects the problems while the sections are read.
pub(crate) struct Reader {
    pub(crate) problems: Vec<Problem>,
    lines: HashMap<String, usize>,
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::String(_) => "a string",
        Value::Integer(_) => "an integer",
        Value::Float(_) => "a number",
        Value::Boolean(_) => "a boolean",
        Value::Datetime(_) => "a date",
        Value::Array(_) => "an array",
        Value::Table(_) => "a table",
    }
}

impl Reader {
    /// A reader of `text`, with no problem yet.
    pub(crate) fn new(text: &str) -> Self {
        Reader {
            problems: Vec::new(),
            lines: key_lines(text),
        }
    }

    fn report(&mut self, severity: Severity, key: &str, message: String) {
        let line = self.lines.get(key).copied().or_else(|| {
            // A key that is absent: point at its section.
            key.rsplit_once('.')
                .and_then(|(section, _)| self.lines.get(section).copied())
        });
        self.problems.push(Problem {
            severity,
            key: key.to_string(),
            line,
            message,
        });
    }

    pub(crate) fn error(&mut self, key: &str, message: impl Into<String>) {
        self.report(Severity::Error, key, message.into());
    }

    pub(crate) fn warning(&mut self, key: &str, message: impl Into<String>) {
        self.report(Severity::Warning, key, message.into());
    }

    /// A problem between `keys`, reported at the first of them that the file writes: one left
    /// at its default has no line to point at.
    fn between(&mut self, severity: Severity, keys: &[&str], message: String) {
        let key = keys
            .iter()
            .find(|k| self.lines.contains_key(**k))
            .unwrap_or(&keys[0]);
        self.report(severity, key, message);
    }

    /// The sub-table `name` of `parent`, reporting keys not in `known`.
    fn section<'a>(
        &mut self,
        parent: Option<&'a Table>,
        path: &str,
        name: &str,
        known: &[&str],
    ) -> Option<&'a Table> {
        let key = join(path, name);
        let t = match parent?.get(name)? {
            Value::Table(t) => t,
            other => {
                self.error(&key, format!("must be a table, got {}", kind(other)));
                return None;
            }
        };
        self.unknown_keys(t, &key, known);
        Some(t)
    }

    fn unknown_keys(&mut self, t: &Table, path: &str, known: &[&str]) {
        for k in t.keys() {
            if !known.contains(&k.as_str()) {
                self.error(
                    &join(path, k),
                    format!("unknown key; `{path}` has {}", known.join(", ")),
                );
            }
        }
    }

    fn string(&mut self, t: Option<&Table>, path: &str, key: &str) -> Option<String> {
        let full = join(path, key);
        match t?.get(key)? {
            Value::String(s) if s.is_empty() => {
                self.error(&full, "is empty (leave the key out for the default)");
                None
            }
            Value::String(s) => Some(s.clone()),
            other => {
                self.error(&full, format!("must be a string, got {}", kind(other)));
                None
            }
        }
    }

    fn path(&mut self, t: Option<&Table>, path: &str, key: &str) -> Option<PathBuf> {
        self.string(t, path, key).map(PathBuf::from)
    }

    fn boolean(&mut self, t: Option<&Table>, path: &str, key: &str) -> Option<bool> {
        match t?.get(key)? {
            Value::Boolean(b) => Some(*b),
            other => {
                self.error(
                    &join(path, key),
                    format!("must be true or false, got {}", kind(other)),
                );
                None
            }
        }
    }

    /// A number (an integer is accepted) in `[lo, hi]`.
    fn number(
        &mut self,
        t: Option<&Table>,
        path: &str,
        key: &str,
        lo: f64,
        hi: f64,
    ) -> Option<f64> {
        let full = join(path, key);
        let v = match t?.get(key)? {
            Value::Float(x) => *x,
            Value::Integer(i) => *i as f64,
            other => {
                self.error(&full, format!("must be a number, got {}", kind(other)));
                return None;
            }
        };
        if !(v.is_finite() && (lo..=hi).contains(&v)) {
            self.error(&full, format!("must be between {lo} and {hi}, got {v}"));
            return None;
        }
        Some(v)
    }

    /// An integer in `[lo, hi]`.
    fn integer(
        &mut self,
        t: Option<&Table>,
        path: &str,
        key: &str,
        lo: i64,
        hi: i64,
    ) -> Option<i64> {
        let full = join(path, key);
        let v = match t?.get(key)? {
            Value::Integer(i) => *i,
            other => {
                self.error(&full, format!("must be an integer, got {}", kind(other)));
                return None;
            }
        };
        if !(lo..=hi).contains(&v) {
            self.error(&full, format!("must be between {lo} and {hi}, got {v}"));
            return None;
        }
        Some(v)
    }

    fn cpu(&mut self, t: Option<&Table>, path: &str) -> Option<usize> {
        self.integer(t, path, "cpu", 0, 4095).map(|c| c as usize)
    }
}

const TOP: &[&str] = &[
    "vehicle_id",
    "vehicle",
    "buffers",
    "gateway",
    "estimator",
    "monitor",
    "uplink",
];
const VEHICLE: &[&str] = &["params", "sensors", "rate_hz", "route"];
const BUFFERS: &[&str] = &["frames", "estimates", "alerts"];
const GATEWAY: &[&str] = &[
    "source",
    "pace",
    "cpu",
    "on_bad_row",
    "wait_subscribers",
    "seed",
    "duration_s",
    "summary_json",
];
const ESTIMATOR: &[&str] = &[
    "tuning",
    "cpu",
    "realtime_priority",
    "spin",
    "heartbeat_ms",
    "smoothing_lag_frames",
    "record",
    "summary_json",
    "calibration_state",
];
const MONITOR: &[&str] = &[
    "cpu",
    "alerts",
    "hist_log",
    "alert_ids",
    "summary_every_s",
    "estimator_stale_ms",
    "sensor_stale_ms",
    "alert",
    "summary_json",
    "calibration_state",
];
const UPLINK: &[&str] = &[
    "cpu",
    "broker_host",
    "broker_port",
    "fleet",
    "route_id",
    "queue_dir",
    "queue_max_events",
    "status_every_s",
    "keep_alive_s",
    "resend_after_s",
    "tls_ca",
    "tls_cert",
    "tls_key",
    "summary_json",
];
const ALERT: &[&str] = &[
    "raise_after_s",
    "clear_after_s",
    "update_after_s",
    "min_confidence",
    "single_wheelset_confidence",
    "evidence_threshold",
];

/// The largest subscriber buffer accepted (samples).
const MAX_BUFFER: i64 = 1 << 20;

/// Parse a config text. Returns the config (defaults where a key is absent or wrong) and every
/// problem found; the config is usable only when no problem is an [`Severity::Error`].
pub fn parse(text: &str) -> (Config, Vec<Problem>) {
    let (c, r) = parse_with_reader(text);
    (c, r.problems)
}

/// [`parse`], keeping the reader (its problems, and the lines of the keys) for further checks.
/// A text with a syntax error gives a reader holding only those problems.
pub(crate) fn parse_with_reader(text: &str) -> (Config, Reader) {
    let mut c = Config::default();
    let table: Table = match text.parse::<Table>() {
        Ok(t) => t,
        Err(_) => {
            let (_, errors) = toml::de::DeTable::parse_recoverable(text);
            let problems = errors
                .iter()
                .map(|e| Problem {
                    severity: Severity::Error,
                    key: String::new(),
                    line: e.span().map(|s| line_of(text, s.start)),
                    message: format!("TOML syntax: {}", e.message().trim()),
                })
                .collect();
            return (
                c,
                Reader {
                    problems,
                    lines: HashMap::new(),
                },
            );
        }
    };
    let mut r = Reader::new(text);
    let root = Some(&table);
    r.unknown_keys(&table, "", TOP);

    if let Some(id) = r.string(root, "", "vehicle_id") {
        if id.len() > 32
            || !id
                .chars()
                .all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-')
        {
            r.error(
                "vehicle_id",
                format!("`{id}`: use at most 32 letters, digits, `-` or `_` (it names the shared-memory services)"),
            );
        } else {
            c.vehicle_id = id;
        }
    }

    let v = r.section(root, "", "vehicle", VEHICLE);
    if let Some(p) = r.string(v, "vehicle", "params") {
        c.vehicle.params = p;
    }
    if let Some(s) = r.string(v, "vehicle", "sensors") {
        if s == "full-state" || s == "inertial" {
            c.vehicle.sensors = s;
        } else {
            r.error(
                "vehicle.sensors",
                format!("`{s}` is neither `full-state` nor `inertial`"),
            );
        }
    }
    if let Some(x) = r.number(v, "vehicle", "rate_hz", 1.0, 100_000.0) {
        c.vehicle.rate_hz = x;
    }
    if let Some(route) = r.string(v, "vehicle", "route") {
        if route.is_empty() {
            r.error(
                "vehicle.route",
                "must name a route preset or file".to_string(),
            );
        } else {
            c.vehicle.route = Some(route);
        }
    }

    let b = r.section(root, "", "buffers", BUFFERS);
    for (key, slot) in [
        ("frames", &mut c.buffers.frames),
        ("estimates", &mut c.buffers.estimates),
        ("alerts", &mut c.buffers.alerts),
    ] {
        if let Some(n) = r.integer(b, "buffers", key, 1, MAX_BUFFER) {
            *slot = n as usize;
        }
    }

    let g = r.section(root, "", "gateway", GATEWAY);
    if let Some(s) = r.string(g, "gateway", "source") {
        if s.strip_prefix("sim:").is_some_and(str::is_empty) {
            r.error(
                "gateway.source",
                "`sim:` needs a scenario: `sim:switching`, `sim:dry`, … or `sim:<file.toml>`",
            );
        } else if s.strip_prefix("route:").is_some_and(str::is_empty) {
            r.error(
                "gateway.source",
                "`route:` needs a route: `route:demo`, `route:line` or `route:<file.toml>`",
            );
        } else {
            c.gateway.source = s;
        }
    }
    if let Some(p) = r.string(g, "gateway", "pace") {
        let ok = p == "realtime"
            || p == "max"
            || p.parse::<f64>().is_ok_and(|x| x.is_finite() && x > 0.0);
        if ok {
            c.gateway.pace = Some(p);
        } else {
            r.error(
                "gateway.pace",
                format!("`{p}`: use `realtime`, `max` or a positive speed-up factor"),
            );
        }
    }
    c.gateway.cpu = r.cpu(g, "gateway");
    if let Some(p) = r.string(g, "gateway", "on_bad_row") {
        match BadRowPolicy::from_name(&p) {
            Ok(policy) => c.gateway.on_bad_row = policy,
            Err(e) => r.error("gateway.on_bad_row", e),
        }
    }
    if let Some(n) = r.integer(g, "gateway", "wait_subscribers", 0, 8) {
        c.gateway.wait_subscribers = n as usize;
    }
    c.gateway.seed = r
        .integer(g, "gateway", "seed", 0, i64::MAX)
        .map(|s| s as u64);
    c.gateway.duration_s = r.number(g, "gateway", "duration_s", 1e-3, 1e7);
    c.gateway.summary_json = r.path(g, "gateway", "summary_json");

    let e = r.section(root, "", "estimator", ESTIMATOR);
    if let Some(t) = r.string(e, "estimator", "tuning") {
        c.estimator.tuning = t;
    }
    c.estimator.cpu = r.cpu(e, "estimator");
    c.estimator.realtime_priority = r
        .integer(e, "estimator", "realtime_priority", 1, 99)
        .map(|p| p as i32);
    if let Some(s) = r.boolean(e, "estimator", "spin") {
        c.estimator.spin = s;
    }
    if let Some(ms) = r.integer(e, "estimator", "heartbeat_ms", 1, 10_000) {
        c.estimator.heartbeat_ms = ms as u64;
    }
    if let Some(n) = r.integer(e, "estimator", "smoothing_lag_frames", 0, 200) {
        c.estimator.smoothing_lag_frames = n as usize;
    }
    c.estimator.record = r.path(e, "estimator", "record");
    c.estimator.summary_json = r.path(e, "estimator", "summary_json");
    c.estimator.calibration_state = r.path(e, "estimator", "calibration_state");

    let m = r.section(root, "", "monitor", MONITOR);
    c.monitor.cpu = r.cpu(m, "monitor");
    c.monitor.alerts = r.path(m, "monitor", "alerts");
    c.monitor.hist_log = r.path(m, "monitor", "hist_log");
    c.monitor.alert_ids = r.path(m, "monitor", "alert_ids");
    c.monitor.summary_json = r.path(m, "monitor", "summary_json");
    c.monitor.calibration_state = r.path(m, "monitor", "calibration_state");
    if let Some(x) = r.number(m, "monitor", "summary_every_s", 0.1, 86_400.0) {
        c.monitor.summary_every_s = x;
    }
    if let Some(ms) = r.integer(m, "monitor", "estimator_stale_ms", 1, 600_000) {
        c.monitor.estimator_stale_ms = ms as u64;
    }
    if let Some(ms) = r.integer(m, "monitor", "sensor_stale_ms", 1, 600_000) {
        c.monitor.sensor_stale_ms = ms as u64;
    }
    let a = r.section(m, "monitor", "alert", ALERT);
    let path = "monitor.alert";
    if let Some(x) = r.number(a, path, "raise_after_s", 0.0, 60.0) {
        c.monitor.alert.raise_after_s = x;
    }
    if let Some(x) = r.number(a, path, "clear_after_s", 0.0, 600.0) {
        c.monitor.alert.clear_after_s = x;
    }
    if let Some(x) = r.number(a, path, "update_after_s", 0.0, 60.0) {
        c.monitor.alert.update_after_s = x;
    }
    if let Some(x) = r.number(a, path, "min_confidence", 0.5, 1.0) {
        c.monitor.alert.min_confidence = x;
    }
    if let Some(x) = r.number(a, path, "single_wheelset_confidence", 0.5, 1.0) {
        c.monitor.alert.single_wheelset_confidence = x;
    }
    c.monitor.alert.evidence_threshold = r.number(a, path, "evidence_threshold", 1.0, 1000.0);

    let u = r.section(root, "", "uplink", UPLINK);
    let path = "uplink";
    c.uplink.cpu = r.cpu(u, path);
    if let Some(h) = r.string(u, path, "broker_host") {
        c.uplink.broker_host = h;
    }
    if let Some(p) = r.integer(u, path, "broker_port", 1, 65_535) {
        c.uplink.broker_port = p as u16;
    }
    for key in ["fleet", "route_id"] {
        if let Some(name) = r.string(u, path, key) {
            if name.contains(['/', '+', '#']) || name.chars().any(char::is_whitespace) {
                r.error(
                    &join(path, key),
                    format!("`{name}` is part of an MQTT topic: no `/`, `+`, `#` or spaces"),
                );
            } else if key == "fleet" {
                c.uplink.fleet = name;
            } else {
                c.uplink.route_id = Some(name);
            }
        }
    }
    c.uplink.queue_dir = r.path(u, path, "queue_dir");
    if let Some(n) = r.integer(u, path, "queue_max_events", 16, 10_000_000) {
        c.uplink.queue_max_events = n as usize;
    }
    if let Some(x) = r.number(u, path, "status_every_s", 0.1, 3600.0) {
        c.uplink.status_every_s = x;
    }
    if let Some(n) = r.integer(u, path, "keep_alive_s", 1, 3600) {
        c.uplink.keep_alive_s = n as u64;
    }
    if let Some(x) = r.number(u, path, "resend_after_s", 0.5, 86_400.0) {
        c.uplink.resend_after_s = x;
    }
    let tls = [
        r.path(u, path, "tls_ca"),
        r.path(u, path, "tls_cert"),
        r.path(u, path, "tls_key"),
    ];
    match tls {
        [Some(ca), Some(cert), Some(key)] => c.uplink.tls = Some(UplinkTls { ca, cert, key }),
        [None, None, None] => {}
        _ => r.between(
            Severity::Error,
            &["uplink.tls_ca", "uplink.tls_cert", "uplink.tls_key"],
            "TLS needs all three of uplink.tls_ca, uplink.tls_cert and uplink.tls_key, or none (plain TCP)".into(),
        ),
    }
    c.uplink.summary_json = r.path(u, path, "summary_json");

    cross_checks(&c, &mut r);
    (c, r)
}

/// Checks between keys.
fn cross_checks(c: &Config, r: &mut Reader) {
    if c.estimator.heartbeat_ms >= c.monitor.estimator_stale_ms {
        r.between(
            Severity::Error,
            &["estimator.heartbeat_ms", "monitor.estimator_stale_ms"],
            format!(
                "estimator.heartbeat_ms ({} ms) is not below monitor.estimator_stale_ms ({} ms): the monitor would report a live estimator as stale",
                c.estimator.heartbeat_ms, c.monitor.estimator_stale_ms
            ),
        );
    }
    if let Some(cpu) = c.estimator.cpu {
        for (key, other) in [
            ("gateway.cpu", c.gateway.cpu),
            ("monitor.cpu", c.monitor.cpu),
        ] {
            if other == Some(cpu) {
                r.between(
                    Severity::Warning,
                    &["estimator.cpu", key],
                    format!("core {cpu} is shared with {key}; the estimator should have a core of its own"),
                );
            }
        }
    }
    if c.estimator.spin && c.estimator.cpu.is_none() {
        r.between(
            Severity::Warning,
            &["estimator.spin", "estimator.cpu"],
            "a spinning estimator takes a whole core: pin it with estimator.cpu".into(),
        );
    }
    let frames_ms = c.buffers.frames as f64 / c.vehicle.rate_hz * 1e3;
    if frames_ms < 500.0 {
        r.between(
            Severity::Warning,
            &["buffers.frames", "vehicle.rate_hz"],
            format!("{} frames hold only {frames_ms:.0} ms at {} Hz: a longer stall of the estimator loses frames", c.buffers.frames, c.vehicle.rate_hz),
        );
    }
    let estimates_ms = c.buffers.estimates as f64 / c.vehicle.rate_hz * 1e3;
    if estimates_ms < 500.0 {
        r.between(
            Severity::Warning,
            &["buffers.estimates", "vehicle.rate_hz"],
            format!("{} estimates hold only {estimates_ms:.0} ms at {} Hz: a longer stall of the monitor loses estimates", c.buffers.estimates, c.vehicle.rate_hz),
        );
    }
    if c.estimator.tuning == "inertial" && c.vehicle.sensors == "full-state"
        || c.estimator.tuning == "default" && c.vehicle.sensors == "inertial"
    {
        r.between(
            Severity::Warning,
            &["estimator.tuning", "vehicle.sensors"],
            format!("`{}` is the tuning of the other sensor set than vehicle.sensors = `{}`; `auto` picks by the frames", c.estimator.tuning, c.vehicle.sensors),
        );
    }
    // Two outputs into one file would interleave.
    let outputs = c.outputs();
    for (i, (key, path)) in outputs.iter().enumerate() {
        if let Some(p) = path
            && let Some((first, _)) = outputs[..i].iter().find(|(_, q)| q.as_ref() == Some(p))
        {
            r.between(
                Severity::Error,
                &[key, first],
                format!("`{}` is also {first}", p.display()),
            );
        }
    }
}
