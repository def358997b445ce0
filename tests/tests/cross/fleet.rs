//! The fleet path with the real processes: alerts published on the monitor's iceoryx2
//! service, `fleet-uplink`, an in-memory rumqttd broker (`embedded-broker`) and
//! `adhesion-map`, read back through the map's HTTP API. The uplink and the broker are
//! killed with SIGKILL mid-run and started again; every alert must be stored once.

use std::process::Child;
use std::time::Duration;

use bench::fleet::{http_get, http_get_json};
use runtime::ipc::{Backpressure, Outlet, create_node};
use shm_types::{
    AdhesionAlert, AdhesionLevel, AdhesionSummary, AlertKind, AlertState, JudgementSource, Stream,
    TravelDirection, WIRE_VERSION,
};
use tests::{eventually, s, signal, spawn, wait};

pub(crate) const LIMIT: Duration = Duration::from_secs(60);

pub(crate) fn free_port() -> u16 {
    bench::fleet::free_port().expect("a free port")
}

/// Kills the processes it was given when the test ends, passed or failed (a failed test
/// would otherwise leave a broker, a map and an uplink running).
#[derive(Default)]
pub(crate) struct Reaper(Vec<u32>);

impl Reaper {
    pub(crate) fn add(&mut self, c: &Child) {
        self.0.push(c.id());
    }
}

impl Drop for Reaper {
    fn drop(&mut self) {
        for &pid in &self.0 {
            // SAFETY: kill(2) on a pid this test started; an exited one is ESRCH.
            unsafe { libc::kill(pid as i32, libc::SIGKILL) };
        }
    }
}

/// A broker the crash scenario can kill and start again on its port: the in-memory
/// `embedded-broker` here, Mosquitto with TLS in the long suite (`mosquitto.rs`).
pub(crate) trait Broker {
    /// Its loopback port.
    fn port(&self) -> u16;
    /// Start (again) on its port; return when it listens.
    fn start(&mut self);
    /// SIGKILL: what it held only in memory is lost.
    fn kill(&mut self);
    /// The map's arguments for this broker (its TLS identity; none on plain TCP).
    fn map_args(&self) -> Vec<String>;
    /// The uplink's config file for `vehicle` (its TLS keys), if it needs one.
    fn uplink_config(&self, vehicle: &str) -> Option<std::path::PathBuf>;
}

/// `embedded-broker` (rumqttd, in memory, plain TCP), killed when dropped.
pub(crate) struct Embedded {
    port: u16,
    child: Option<Child>,
}

impl Embedded {
    pub(crate) fn started() -> Self {
        let mut b = Self {
            port: free_port(),
            child: None,
        };
        b.start();
        b
    }
}

impl Broker for Embedded {
    fn port(&self) -> u16 {
        self.port
    }
    fn start(&mut self) {
        self.child = Some(spawn(
            "embedded-broker",
            &["--port", &self.port.to_string()],
            None,
        ));
        listening(self.port);
    }
    fn kill(&mut self) {
        if let Some(c) = self.child.take() {
            kill(c);
        }
    }
    fn map_args(&self) -> Vec<String> {
        Vec::new()
    }
    fn uplink_config(&self, _vehicle: &str) -> Option<std::path::PathBuf> {
        None
    }
}

impl Drop for Embedded {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Wait until something listens on the loopback `port`.
pub(crate) fn listening(port: u16) {
    eventually("the broker listens", LIMIT, || {
        std::net::TcpStream::connect(("127.0.0.1", port)).ok()
    });
}

/// The map on `broker`, serving HTTP on `http`, for fleet `test`.
pub(crate) fn start_map(
    broker: &dyn Broker,
    http: &str,
    db: &std::path::Path,
    client_id: &str,
) -> Child {
    let addr = format!("127.0.0.1:{}", broker.port());
    let mut args = vec![
        "run",
        "--broker",
        &addr,
        "--fleet",
        "test",
        "--db",
        s(db),
        "--http",
        http,
        "--client-id",
        client_id,
    ];
    let extra = broker.map_args();
    args.extend(extra.iter().map(String::as_str));
    spawn("adhesion-map", &args, None)
}

pub(crate) fn stop(mut child: Child, name: &str) {
    signal(&child, libc::SIGTERM);
    assert_eq!(wait(&mut child, name, LIMIT), 0, "{name} exits cleanly");
}

pub(crate) fn kill(mut child: Child) {
    signal(&child, libc::SIGKILL);
    let _ = child.wait();
}

/// The monitor's alert `id` of an episode raised at `episode`: raise, updates, clear; decided
/// 1 s apart, the first 100 s before `now_ns` (the monitor's own spacing is 0.2 s or more).
pub(crate) fn alert(id: u64, episode: u64, now_ns: u64) -> AdhesionAlert {
    let state = match id - episode {
        0 => AlertState::Raised,
        4 => AlertState::Cleared,
        _ => AlertState::Updated,
    };
    let x = 1000.0 + 100.0 * episode as f64;
    AdhesionAlert {
        version: WIRE_VERSION,
        kind: AlertKind::LowAdhesion.to_wire(),
        state: state.to_wire(),
        level: if state == AlertState::Cleared {
            AdhesionLevel::Wet
        } else {
            AdhesionLevel::Low
        }
        .to_wire(),
        id,
        seq: id,
        t: id as f64,
        position: x,
        span_start_m: x - 20.0,
        span_end_m: x + 10.0,
        position_sd_m: f64::NAN,
        confidence: 0.99,
        mu: 0.05,
        mu_low: 0.04,
        mu_high: 0.06,
        wheelsets: 1,
        direction: TravelDirection::Increasing.to_wire(),
        wheelset_levels: [AdhesionLevel::Low.to_wire(); 4],
        wheelset_reasons: [0; 4],
        decision_ns: now_ns - 100_000_000_000 + id * 1_000_000_000,
        route_checksum: 7,
        episode,
        // FF's own evidence, FR's bogie's; the rear not judged.
        wheelset_sources: [
            JudgementSource::Longitudinal.to_wire(),
            JudgementSource::Bogie.to_wire(),
            JudgementSource::None.to_wire(),
            JudgementSource::None.to_wire(),
        ],
    }
}

pub(crate) fn stored(http: &str) -> Option<u64> {
    http_get_json(http, "/api/stats")?["stored"].as_u64()
}

#[test]
fn every_alert_reaches_the_map_once_across_uplink_and_broker_crashes() {
    let _run = tests::shared();
    let d = tests::TestDir::new("fleet", "crashes");
    every_alert_once(&mut Embedded::started(), &d);
}

/// The uplink killed and started again, then the broker: every alert stored once, the queue
/// acknowledged to empty.
pub(crate) fn every_alert_once(broker: &mut dyn Broker, d: &tests::TestDir) {
    let vehicle = format!("fleet-{}", std::process::id());
    let http = format!("127.0.0.1:{}", free_port());
    let broker_addr = format!("127.0.0.1:{}", broker.port());
    let mut reaper = Reaper::default();
    let (db, queue, uplink_json) = (d.join("map.sqlite"), d.join("queue"), d.join("up.json"));
    let map = start_map(broker, &http, &db, &format!("map-{vehicle}"));
    reaper.add(&map);
    let config = broker.uplink_config(&vehicle);
    let mut uplink_args = vec![
        "run",
        "--vehicle-id",
        &vehicle,
        "--broker",
        &broker_addr,
        "--fleet",
        "test",
        "--queue-dir",
        s(&queue),
        "--route-id",
        "line",
        "--resend-after",
        "1",
        "--status-every",
        "0.2",
        "--summary-json",
        s(&uplink_json),
    ];
    if let Some(c) = &config {
        uplink_args.extend(["--config", s(c)]);
    }
    // The monitor's side: its alerts service, as the monitor opens it.
    let node = create_node("fleet-test").expect("node");
    let outlet: Outlet<AdhesionAlert> =
        Outlet::open(&node, &vehicle, Stream::Alerts, None, Backpressure::Live).expect("outlet");
    let mut uplink = spawn("fleet-uplink", &uplink_args, None);
    reaper.add(&uplink);
    assert!(
        outlet.wait_for_subscribers(&node, 1, LIMIT),
        "the uplink subscribes"
    );
    eventually("the map answers", LIMIT, || stored(&http));

    let mut next = 1u64;
    let start_ns = runtime::monotonic_ns();
    let mut publish = |n: u64| {
        for _ in 0..n {
            let episode = next - (next - 1) % 5;
            outlet.send(alert(next, episode, start_ns)).expect("send");
            next += 1;
        }
    };
    let stored_at_least = |n: u64, outlet: &Outlet<AdhesionAlert>| {
        eventually(&format!("{n} alerts stored"), LIMIT, || {
            // The monitor connects late subscribers (and gives them its history) every 10 ms.
            let _ = outlet.update_connections();
            stored(&http).filter(|&s| s >= n)
        })
    };

    // 1. Ten alerts, the link up.
    publish(10);
    assert_eq!(stored_at_least(10, &outlet), 10);

    // 2. The uplink killed; ten alerts while it is down; started again: the monitor's
    //    history gives it all twenty, of which it queues the ten it had not.
    kill(uplink);
    publish(10);
    uplink = spawn("fleet-uplink", &uplink_args, None);
    reaper.add(&uplink);
    assert_eq!(stored_at_least(20, &outlet), 20);

    // 3. The broker killed (what it held is lost); ten alerts while it is down; started
    //    again on its port: the uplink and the map reconnect, the queue is sent again.
    broker.kill();
    publish(10);
    std::thread::sleep(Duration::from_millis(500));
    broker.start();
    assert_eq!(stored_at_least(30, &outlet), 30);

    // Every alert once, with its own event number.
    let reports =
        http_get_json(&http, "/api/reports?route=line&since=0&limit=1000").expect("reports");
    let rows = reports["reports"].as_array().expect("rows");
    let mut ids: Vec<u64> = rows
        .iter()
        .map(|r| r["message"]["alert_id"].as_u64().expect("alert_id"))
        .collect();
    ids.sort_unstable();
    assert_eq!(ids, (1..=30).collect::<Vec<_>>());
    let mut events: Vec<u64> = rows
        .iter()
        .map(|r| r["event"].as_u64().expect("event"))
        .collect();
    events.sort_unstable();
    assert_eq!(events, (1..=30).collect::<Vec<_>>());
    // Episodes and UTC survive the trip.
    let first = &rows
        .iter()
        .find(|r| r["message"]["alert_id"] == 3)
        .expect("alert 3")["message"];
    assert_eq!(
        (first["episode"].as_u64(), first["state"].as_str()),
        (Some(1), Some("updated"))
    );
    assert!(
        first["utc"].as_str().is_some_and(|u| u.ends_with('Z')),
        "{first}"
    );
    // And each wheelset's judgement, from the wire's arrays.
    assert_eq!(
        first["wheelset_judgements"]["FR"],
        serde_json::json!({"level": "low", "reason": null, "source": "bogie"}),
        "{first}"
    );
    assert_eq!(first["schema"], fleet_protocol::ALERT_SCHEMA, "{first}");
    // The map acknowledged all thirty, and the uplink says (on its status) that its queue
    // drained.
    eventually("the vehicle's queue drained", LIMIT, || {
        let v = http_get_json(&http, "/api/vehicles")?;
        let row = v["vehicles"]
            .as_array()?
            .iter()
            .find(|r| r["vehicle"] == vehicle.as_str())?
            .clone();
        (row["acked"] == 30 && row["status"]["acked"] == 30 && row["status"]["queued"] == 0)
            .then_some(())
    });
    // The segments: episodes 1, 6, 11, … each low at 1000 + 100·episode, cleared at the same
    // span by its clear (wet), so every segment with a report reads good.
    let seg = http_get_json(&http, "/api/segments?route=line").expect("segments");
    let segments = seg["segments"].as_array().expect("segments");
    assert!(!segments.is_empty());
    assert!(segments.iter().all(|s| s["level"] == "good"), "{seg}");

    stop(uplink, "fleet-uplink");
    let up = tests::json(&uplink_json);
    assert_eq!(up["queued"], 0, "{up}");
    assert_eq!(up["acked"], 30, "{up}");
    // The restarted uplink got the monitor's history of all 20 alerts after step 1 and 2,
    // and queued only the 10 new.
    assert_eq!(up["alerts_duplicate"], 10, "{up}");
    stop(map, "adhesion-map");
}

/// The monitor's segment summary `seq` on `start_m`–`start_m + 100`, wet, 40 windows.
fn summary(seq: u64, start_m: f64, now_ns: u64) -> AdhesionSummary {
    AdhesionSummary {
        version: WIRE_VERSION,
        level: AdhesionLevel::Wet.to_wire(),
        seq,
        start_m,
        end_m: start_m + 100.0,
        confidence: 0.9,
        mu: 0.2,
        mu_low: 0.15,
        mu_high: 0.25,
        judged: 40,
        unknown: 0,
        at_level: 40,
        direction: TravelDirection::Increasing.to_wire(),
        t_first: seq as f64,
        t_last: seq as f64 + 1.0,
        decision_ns: now_ns - 50_000_000_000 + seq * 1_000_000_000,
        route_checksum: 7,
    }
}

#[test]
fn summaries_reach_the_map_beside_the_alerts_and_share_the_acknowledgement() {
    let _run = tests::shared();
    let d = tests::TestDir::new("fleet", "summaries");
    let vehicle = format!("fleet-sum-{}", std::process::id());
    let http = format!("127.0.0.1:{}", free_port());
    let broker = Embedded::started();
    let mut reaper = Reaper::default();
    let map = start_map(
        &broker,
        &http,
        &d.join("map.sqlite"),
        &format!("map-{vehicle}"),
    );
    reaper.add(&map);
    let node = create_node("fleet-sum-test").expect("node");
    let alerts: Outlet<AdhesionAlert> =
        Outlet::open(&node, &vehicle, Stream::Alerts, None, Backpressure::Live).expect("outlet");
    let summaries: Outlet<AdhesionSummary> =
        Outlet::open(&node, &vehicle, Stream::Summaries, None, Backpressure::Live).expect("outlet");
    let broker_addr = format!("127.0.0.1:{}", broker.port());
    let uplink = spawn(
        "fleet-uplink",
        &[
            "run",
            "--vehicle-id",
            &vehicle,
            "--broker",
            &broker_addr,
            "--fleet",
            "test",
            "--route-id",
            "line",
            "--status-every",
            "0.2",
        ],
        None,
    );
    reaper.add(&uplink);
    assert!(
        alerts.wait_for_subscribers(&node, 1, LIMIT),
        "the uplink subscribes"
    );
    assert!(summaries.wait_for_subscribers(&node, 1, LIMIT), "to both");
    eventually("the map answers", LIMIT, || stored(&http));
    // Summaries of 0–500 m, wet, and alerts between them: a raise and its clear (wet) on
    // 1000 m.
    let now = runtime::monotonic_ns();
    for k in 0..5u64 {
        summaries
            .send(summary(k + 1, 100.0 * k as f64, now))
            .expect("send");
        if k == 1 {
            alerts.send(alert(1, 1, now)).expect("send");
        }
    }
    let stats = eventually("five summaries and an alert stored", LIMIT, || {
        let v = http_get_json(&http, "/api/stats")?;
        (v["summaries"] == 5 && v["stored"] == 1).then_some(v)
    });
    assert_eq!(stats["summary_duplicates"], 0, "{stats}");
    let listed = http_get_json(&http, "/api/summaries?route=line&since=0").expect("summaries");
    let rows = listed["summaries"].as_array().expect("rows");
    let seqs: Vec<u64> = rows
        .iter()
        .filter_map(|r| r["summary_seq"].as_u64())
        .collect();
    assert_eq!(seqs, [1, 2, 3, 4, 5], "{listed}");
    // Six events between them, numbered 1–6 in the order the uplink took them (the summaries
    // in their own order; the alert among them wherever its stream was drained).
    let mut events: Vec<u64> = rows.iter().filter_map(|r| r["event"].as_u64()).collect();
    assert!(events.is_sorted(), "{listed}");
    let reports = http_get_json(&http, "/api/reports?route=line&since=0").expect("reports");
    events.extend(
        reports["reports"]
            .as_array()
            .expect("rows")
            .iter()
            .filter_map(|r| r["event"].as_u64()),
    );
    events.sort_unstable();
    assert_eq!(events, [1, 2, 3, 4, 5, 6], "{listed} {reports}");
    // The map acknowledges all six; the segments 0–500 m read good from the wet summaries.
    eventually("the vehicle acknowledged to 6", LIMIT, || {
        let v = http_get_json(&http, "/api/vehicles")?;
        v["vehicles"]
            .as_array()?
            .iter()
            .any(|r| r["vehicle"] == vehicle.as_str() && r["acked"] == 6)
            .then_some(())
    });
    let seg = http_get_json(&http, "/api/segments?route=line").expect("segments");
    let good: Vec<f64> = seg["segments"]
        .as_array()
        .expect("segments")
        .iter()
        .filter(|s| s["level"] == "good")
        .filter_map(|s| s["start_m"].as_f64())
        .collect();
    assert_eq!(good, [0.0, 100.0, 200.0, 300.0, 400.0], "{seg}");
    stop(uplink, "fleet-uplink");
    stop(map, "adhesion-map");
}

#[test]
fn the_map_counts_and_drops_bad_payloads_and_stays_up() {
    let _run = tests::shared();
    let d = tests::TestDir::new("fleet", "bad");
    let http = format!("127.0.0.1:{}", free_port());
    let mut reaper = Reaper::default();
    let broker = Embedded::started();
    let port = broker.port();
    let db = d.join("map.sqlite");
    let map = start_map(&broker, &http, &db, "map-bad");
    reaper.add(&map);
    eventually("the map answers", LIMIT, || stored(&http));
    // Give the map its subscription before publishing.
    std::thread::sleep(Duration::from_millis(500));
    let mut o = rumqttc::MqttOptions::new("bad-publisher", "127.0.0.1", port);
    o.set_keep_alive(Duration::from_secs(5));
    let (client, mut connection) = rumqttc::Client::new(o, 16);
    let topic = "creepforce/test/a/alerts";
    let valid_b = {
        let ctx = fleet_protocol::AlertContext {
            vehicle: "b",
            event: 1,
            oldest_queued: 1,
            route: Some("line"),
            utc_ms: 0,
        };
        fleet_protocol::AlertMessage::from_wire(&alert(1, 1, runtime::monotonic_ns()), &ctx)
            .expect("message")
            .to_json()
    };
    for payload in [
        b"not json at all".to_vec(),
        br#"{"schema":"creepforce.fleet.alert/99","event":1}"#.to_vec(),
        br#"{"schema":"creepforce.fleet.alert/1","event":"one"}"#.to_vec(),
        // Vehicle b's alert on vehicle a's topic.
        valid_b,
    ] {
        client
            .publish(topic, rumqttc::QoS::AtLeastOnce, false, payload)
            .expect("publish");
    }
    let mut acked = 0;
    for n in connection.iter() {
        if let Ok(rumqttc::Event::Incoming(rumqttc::Packet::PubAck(_))) = n {
            acked += 1;
            if acked == 4 {
                break;
            }
        }
    }
    let stats = eventually("four payloads counted", LIMIT, || {
        let v = http_get_json(&http, "/api/stats")?;
        let outcomes: u64 = [
            "not_json",
            "unknown_schema",
            "invalid",
            "wrong_vehicle",
            "stored",
        ]
        .iter()
        .filter_map(|k| v[*k].as_u64())
        .sum();
        (outcomes == 4).then_some(v)
    });
    assert_eq!(
        (
            &stats["not_json"],
            &stats["unknown_schema"],
            &stats["invalid"],
            &stats["wrong_vehicle"],
            &stats["stored"]
        ),
        (
            &serde_json::json!(1),
            &serde_json::json!(1),
            &serde_json::json!(1),
            &serde_json::json!(1),
            &serde_json::json!(0)
        ),
        "{stats}"
    );
    // The API refuses a bad parameter with 400 and keeps answering.
    let (status, body) = http_get(&http, "/api/segments?route=line&at=soon").expect("answer");
    assert_eq!(status, 400, "{body}");
    assert!(body.contains(r#""parameter":"at""#), "{body}");
    assert!(stored(&http).is_some());
    stop(map, "adhesion-map");
}
