//! The fleet path with the real processes: alerts published on the monitor's iceoryx2
//! service, `fleet-uplink`, an in-memory rumqttd broker (`embedded-broker`) and
//! `adhesion-map`, read back through the map's HTTP API. The uplink and the broker are
//! killed with SIGKILL mid-run and started again; every alert must be stored once.

use std::process::Child;
use std::time::Duration;

use bench::fleet::{http_get, http_get_json};
use runtime::ipc::{Backpressure, Outlet, create_node};
use shm_types::{
    AdhesionAlert, AdhesionLevel, AlertKind, AlertState, Stream, TravelDirection, WIRE_VERSION,
};
use tests::{eventually, s, signal, spawn, wait};

const LIMIT: Duration = Duration::from_secs(60);

fn free_port() -> u16 {
    bench::fleet::free_port().expect("a free port")
}

/// Kills the processes it was given when the test ends, passed or failed (a failed test
/// would otherwise leave a broker, a map and an uplink running).
#[derive(Default)]
struct Reaper(Vec<u32>);

impl Reaper {
    fn add(&mut self, c: &Child) {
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

fn start_broker(port: u16) -> Child {
    let b = spawn("embedded-broker", &["--port", &port.to_string()], None);
    eventually("the broker listens", LIMIT, || {
        std::net::TcpStream::connect(("127.0.0.1", port)).ok()
    });
    b
}

/// The map on the broker at `port`, serving HTTP on `http`, for fleet `test`.
fn start_map(port: u16, http: &str, db: &std::path::Path, client_id: &str) -> Child {
    spawn(
        "adhesion-map",
        &[
            "run",
            "--broker",
            &format!("127.0.0.1:{port}"),
            "--fleet",
            "test",
            "--db",
            s(db),
            "--http",
            http,
            "--client-id",
            client_id,
        ],
        None,
    )
}

fn stop(mut child: Child, name: &str) {
    signal(&child, libc::SIGTERM);
    assert_eq!(wait(&mut child, name, LIMIT), 0, "{name} exits cleanly");
}

fn kill(mut child: Child) {
    signal(&child, libc::SIGKILL);
    let _ = child.wait();
}

/// The monitor's alert `id` of an episode raised at `episode`: raise, updates, clear; decided
/// 1 s apart, the first 100 s before `now_ns` (the monitor's own spacing is 0.2 s or more).
fn alert(id: u64, episode: u64, now_ns: u64) -> AdhesionAlert {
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
    }
}

fn stored(http: &str) -> Option<u64> {
    http_get_json(http, "/api/stats")?["stored"].as_u64()
}

#[test]
fn every_alert_reaches_the_map_once_across_uplink_and_broker_crashes() {
    let _run = tests::shared();
    let d = tests::TestDir::new("fleet", "crashes");
    let vehicle = format!("fleet-{}", std::process::id());
    let port = free_port();
    let http = format!("127.0.0.1:{}", free_port());
    let broker_addr = format!("127.0.0.1:{port}");
    let mut reaper = Reaper::default();
    let mut broker = start_broker(port);
    reaper.add(&broker);
    let (db, queue, uplink_json) = (d.join("map.sqlite"), d.join("queue"), d.join("up.json"));
    let map = start_map(port, &http, &db, &format!("map-{vehicle}"));
    reaper.add(&map);
    let uplink_args = [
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
    kill(broker);
    publish(10);
    std::thread::sleep(Duration::from_millis(500));
    broker = start_broker(port);
    reaper.add(&broker);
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
    kill(broker);
}

#[test]
fn the_map_counts_and_drops_bad_payloads_and_stays_up() {
    let _run = tests::shared();
    let d = tests::TestDir::new("fleet", "bad");
    let port = free_port();
    let http = format!("127.0.0.1:{}", free_port());
    let mut reaper = Reaper::default();
    let broker = start_broker(port);
    reaper.add(&broker);
    let db = d.join("map.sqlite");
    let map = start_map(port, &http, &db, "map-bad");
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
    let mut broker = broker;
    signal(&broker, libc::SIGKILL);
    let _ = broker.wait();
}
