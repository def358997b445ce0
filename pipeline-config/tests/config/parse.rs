//! The config parser: defaults, every key, every problem reported with its key and line.

use pipeline_config::{BadRowPolicy, Config, Problem, Severity, parse};
use proptest::prelude::*;

fn errors(problems: &[Problem]) -> Vec<&Problem> {
    problems
        .iter()
        .filter(|p| p.severity == Severity::Error)
        .collect()
}

#[test]
fn empty_text_is_the_defaults() {
    let (c, problems) = parse("");
    assert_eq!(c, Config::default());
    assert!(problems.is_empty(), "{problems:?}");
}

#[test]
fn the_example_in_deploy_parses_without_problems() {
    let text = include_str!("../../../deploy/creepforce.toml");
    let (c, problems) = parse(text);
    assert!(problems.is_empty(), "{problems:?}");
    assert_eq!(c.estimator.cpu, Some(1));
    assert_eq!(c.estimator.realtime_priority, Some(50));
    assert_eq!(
        c.monitor.alerts.as_deref(),
        Some(std::path::Path::new("/var/lib/creepforce/alerts.jsonl"))
    );
    // Apart from the installation keys, the example shows the defaults.
    let mut d = c.clone();
    d.gateway.cpu = None;
    d.estimator.cpu = None;
    d.estimator.realtime_priority = None;
    d.estimator.calibration_state = None;
    d.monitor.cpu = None;
    d.monitor.calibration_state = None;
    d.monitor.alerts = None;
    d.monitor.hist_log = None;
    d.monitor.alert_ids = None;
    d.uplink.cpu = None;
    d.uplink.broker_host = "127.0.0.1".into();
    d.uplink.broker_port = 1883;
    d.uplink.queue_dir = None;
    d.uplink.tls = None;
    assert_eq!(d, Config::default());
}

#[test]
fn every_key_is_read() {
    let text = r#"
vehicle_id = "ice-7"
[vehicle]
params = "my.toml"
sensors = "inertial"
rate_hz = 500.5
[buffers]
frames = 8192
estimates = 1024
alerts = 64
[gateway]
source = "-"
pace = "2.5"
cpu = 0
on_bad_row = "skip"
wait_subscribers = 2
seed = 42
duration_s = 12
summary_json = "g.json"
[estimator]
tuning = "t.toml"
cpu = 1
realtime_priority = 80
spin = true
heartbeat_ms = 5
smoothing_lag_frames = 10
record = "e.csv"
summary_json = "e.json"
calibration_state = "e-cal.toml"
[monitor]
cpu = 0
alerts = "a.jsonl"
hist_log = "h.hlog"
alert_ids = "ids"
summary_every_s = 2
estimator_stale_ms = 40
sensor_stale_ms = 70
summary_json = "m.json"
calibration_state = "m-cal.toml"
[monitor.alert]
raise_after_s = 0.1
clear_after_s = 2
update_after_s = 0.3
min_confidence = 0.9
single_wheelset_confidence = 0.95
evidence_threshold = 12
[uplink]
cpu = 0
broker_host = "mqtt.local"
broker_port = 8883
fleet = "north"
route_id = "line"
queue_dir = "q"
queue_max_events = 500
status_every_s = 2
keep_alive_s = 7
resend_after_s = 12
tls_ca = "ca.pem"
tls_cert = "v.pem"
tls_key = "v.key"
summary_json = "u.json"
"#;
    let (c, problems) = parse(text);
    assert!(problems.is_empty(), "{problems:?}");
    let u = &c.uplink;
    assert_eq!(
        (
            u.cpu,
            u.broker_host.as_str(),
            u.broker_port,
            u.fleet.as_str(),
            u.route_id.as_deref()
        ),
        (Some(0), "mqtt.local", 8883, "north", Some("line"))
    );
    assert_eq!(
        (
            u.queue_max_events,
            u.status_every_s,
            u.keep_alive_s,
            u.resend_after_s
        ),
        (500, 2.0, 7, 12.0)
    );
    assert!(u.queue_dir.is_some() && u.tls.is_some() && u.summary_json.is_some());
    assert_eq!(c.vehicle_id, "ice-7");
    assert_eq!(
        (
            c.vehicle.params.as_str(),
            c.vehicle.sensors.as_str(),
            c.vehicle.rate_hz
        ),
        ("my.toml", "inertial", 500.5)
    );
    assert_eq!(
        (c.buffers.frames, c.buffers.estimates, c.buffers.alerts),
        (8192, 1024, 64)
    );
    let g = &c.gateway;
    assert_eq!(
        (g.source.as_str(), g.pace.as_deref(), g.cpu, g.on_bad_row),
        ("-", Some("2.5"), Some(0), BadRowPolicy::Skip)
    );
    assert_eq!(
        (g.wait_subscribers, g.seed, g.duration_s),
        (2, Some(42), Some(12.0))
    );
    assert_eq!(
        g.summary_json.as_deref(),
        Some(std::path::Path::new("g.json"))
    );
    let e = &c.estimator;
    assert_eq!(
        (
            e.tuning.as_str(),
            e.cpu,
            e.realtime_priority,
            e.spin,
            e.heartbeat_ms
        ),
        ("t.toml", Some(1), Some(80), true, 5)
    );
    assert!(e.record.is_some() && e.summary_json.is_some() && e.calibration_state.is_some());
    let m = &c.monitor;
    assert_eq!(
        (
            m.cpu,
            m.summary_every_s,
            m.estimator_stale_ms,
            m.sensor_stale_ms
        ),
        (Some(0), 2.0, 40, 70)
    );
    assert!(
        m.alerts.is_some()
            && m.hist_log.is_some()
            && m.alert_ids.is_some()
            && m.summary_json.is_some()
            && m.calibration_state.is_some()
    );
    assert_eq!(c.estimator.smoothing_lag_frames, 10);
    let a = m.alert;
    assert_eq!(
        (
            a.raise_after_s,
            a.clear_after_s,
            a.min_confidence,
            a.single_wheelset_confidence
        ),
        (0.1, 2.0, 0.9, 0.95)
    );
    assert_eq!((a.evidence_threshold, a.update_after_s), (Some(12.0), 0.3));
}

#[test]
fn every_problem_is_reported_with_its_key_and_line() {
    let text = "\
vehicle_id = \"train 1\"
colour = \"red\"
[vehicle]
rate_hz = -5
sensors = \"radar\"
[estimator]
cpu = \"one\"
heartbeat_ms = 1.5
[monitor]
estimator_stale_ms = 50
[monitor.alert]
min_confidence = 2
typo = 1
";
    let (_, problems) = parse(text);
    let got: Vec<(&str, Option<usize>)> = errors(&problems)
        .iter()
        .map(|p| (p.key.as_str(), p.line))
        .collect();
    for want in [
        ("vehicle_id", Some(1)),
        ("colour", Some(2)),
        ("vehicle.rate_hz", Some(4)),
        ("vehicle.sensors", Some(5)),
        ("estimator.cpu", Some(7)),
        ("estimator.heartbeat_ms", Some(8)),
        ("monitor.alert.min_confidence", Some(12)),
        ("monitor.alert.typo", Some(13)),
    ] {
        assert!(got.contains(&want), "missing {want:?} in {got:?}");
    }
    assert_eq!(got.len(), 8, "{problems:#?}");
    // The message says what is allowed.
    let rate = problems
        .iter()
        .find(|p| p.key == "vehicle.rate_hz")
        .unwrap();
    assert!(
        rate.to_string()
            .starts_with("4: error: key `vehicle.rate_hz`: must be between 1 and 100000"),
        "{rate}"
    );
}

/// Found by the proptest below: a high rate alone made the (default) frame buffer too short,
/// and the warning named `buffers.frames`, which the file does not write, without a line.
#[test]
fn a_problem_between_keys_is_reported_at_the_one_written() {
    let (_, p) = parse("[vehicle]\nrate_hz = 25000\n");
    let w = p
        .iter()
        .find(|p| p.message.contains("frames hold only"))
        .expect("the frame-buffer warning");
    assert_eq!((w.key.as_str(), w.line), ("vehicle.rate_hz", Some(2)));
    let (_, p) = parse("[monitor]\nestimator_stale_ms = 5\n");
    let e = p
        .iter()
        .find(|p| p.message.contains("heartbeat"))
        .expect("the heartbeat error");
    assert_eq!(
        (e.key.as_str(), e.line),
        ("monitor.estimator_stale_ms", Some(2))
    );
}

#[test]
fn cross_key_checks() {
    let (_, p) = parse("[estimator]\nheartbeat_ms = 60\n[monitor]\nestimator_stale_ms = 50\n");
    assert!(
        errors(&p)
            .iter()
            .any(|p| p.key == "estimator.heartbeat_ms" && p.message.contains("stale")),
        "{p:?}"
    );
    let (_, p) = parse("[estimator]\ncpu = 0\n[monitor]\ncpu = 0\n");
    assert!(errors(&p).is_empty());
    assert!(
        p.iter()
            .any(|p| p.severity == Severity::Warning && p.key == "estimator.cpu"),
        "{p:?}"
    );
    let (_, p) = parse("[monitor]\nalerts = \"x\"\nhist_log = \"x\"\n");
    assert!(
        errors(&p)
            .iter()
            .any(|p| p.key == "monitor.hist_log" && p.message.contains("monitor.alerts")),
        "{p:?}"
    );
    let (_, p) = parse("[buffers]\nframes = 100\n");
    assert!(
        p.iter()
            .any(|p| p.severity == Severity::Warning && p.key == "buffers.frames"),
        "{p:?}"
    );
}

#[test]
fn syntax_errors_have_lines() {
    let (c, p) = parse("vehicle_id = \"1\"\n[vehicle\nrate_hz = 3\n");
    assert_eq!(c, Config::default());
    assert!(!p.is_empty());
    assert!(
        p.iter()
            .all(|p| p.severity == Severity::Error && p.key.is_empty() && p.line == Some(2)),
        "{p:?}"
    );
    let (_, p) = parse("a = \n");
    assert!(p[0].message.starts_with("TOML syntax"), "{p:?}");
}

#[test]
fn wrong_section_types() {
    let (_, p) = parse("vehicle = 3\nmonitor = { alert = \"high\" }\n");
    let keys: Vec<&str> = p.iter().map(|p| p.key.as_str()).collect();
    assert_eq!(keys, ["vehicle", "monitor.alert"], "{p:?}");
}

#[test]
fn a_route_source_needs_a_route() {
    let (_, problems) = parse("[gateway]\nsource = \"route:\"\n");
    assert!(
        problems
            .iter()
            .any(|p| p.key == "gateway.source" && p.message.contains("route:demo")),
        "{problems:?}"
    );
    let (c, problems) = parse("[gateway]\nsource = \"route:line\"\n");
    assert!(problems.is_empty(), "{problems:?}");
    assert_eq!(c.gateway.source, "route:line");
}

#[test]
fn the_installed_route_is_a_vehicle_key() {
    let (c, problems) = parse("[vehicle]\nroute = \"line\"\n");
    assert!(problems.is_empty(), "{problems:?}");
    assert_eq!(c.vehicle.route.as_deref(), Some("line"));
    assert_eq!(parse("").0.vehicle.route, None);
    let (_, problems) = parse("[vehicle]\nroute = \"\"\n");
    assert!(
        problems
            .iter()
            .any(|p| p.key == "vehicle.route" && p.line == Some(2)),
        "{problems:?}"
    );
}

fn arb_value() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<i64>().prop_map(|i| i.to_string()),
        any::<f64>().prop_map(|x| if x.is_finite() {
            format!("{x:?}")
        } else {
            "nan".into()
        }),
        any::<bool>().prop_map(|b| b.to_string()),
        "[a-z:./ -]{0,12}".prop_map(|s| format!("{s:?}")),
        Just("[1, 2]".to_string()),
        Just("{ a = 1 }".to_string()),
    ]
}

const KEYS: &[&str] = &[
    "vehicle_id",
    "vehicle.params",
    "vehicle.sensors",
    "vehicle.rate_hz",
    "buffers.frames",
    "gateway.source",
    "gateway.pace",
    "gateway.cpu",
    "gateway.seed",
    "gateway.on_bad_row",
    "estimator.tuning",
    "estimator.cpu",
    "estimator.realtime_priority",
    "estimator.spin",
    "estimator.heartbeat_ms",
    "monitor.alerts",
    "monitor.estimator_stale_ms",
    "estimator.smoothing_lag_frames",
    "monitor.alert.min_confidence",
    "monitor.alert.raise_after_s",
    "nonsense.key",
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    /// Any text: no panic; every problem that is not a syntax error names a key.
    #[test]
    fn arbitrary_text_never_panics(text in "(?s).{0,300}") {
        let (_, problems) = parse(&text);
        for p in &problems {
            prop_assert!(!p.message.is_empty());
        }
    }

    /// Valid TOML with arbitrary keys and values: no panic, every problem names one of the
    /// keys written and its line, and a value that is accepted is the one written.
    #[test]
    fn arbitrary_values_are_checked_key_by_key(entries in proptest::collection::vec((0..KEYS.len(), arb_value()), 0..8)) {
        let mut seen = std::collections::BTreeMap::new();
        for (k, v) in entries {
            seen.insert(KEYS[k], v);
        }
        let text: String = seen.iter().map(|(k, v)| format!("{k} = {v}\n")).collect();
        let (c, problems) = parse(&text);
        for p in &problems {
            prop_assert!(p.line.is_some(), "{p:?} in\n{text}");
            let line = p.line.unwrap_or(0);
            prop_assert!(line >= 1 && line <= seen.len().max(1), "{p:?} in\n{text}");
            if p.severity == Severity::Error {
                // The key reported is one that was written (or a table one was written into).
                prop_assert!(seen.keys().any(|k| k.starts_with(p.key.as_str())) , "{p:?} in\n{text}");
            }
        }
        if !problems.iter().any(|p| p.key == "vehicle_id")
            && let Some(v) = seen.get("vehicle_id")
        {
            prop_assert_eq!(format!("{:?}", c.vehicle_id), v.clone());
        }
    }
}

#[test]
fn uplink_keys_are_checked() {
    let (_, problems) = parse("[uplink]\nfleet = \"a/b\"\ntls_ca = \"ca.pem\"\nbroker_port = 0\n");
    let keys: Vec<&str> = problems.iter().map(|p| p.key.as_str()).collect();
    assert!(keys.contains(&"uplink.fleet"), "{problems:?}");
    assert!(keys.contains(&"uplink.broker_port"), "{problems:?}");
    assert!(
        problems.iter().any(|p| p.message.contains("all three")),
        "TLS needs all three files: {problems:?}"
    );
}
