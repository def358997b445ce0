//! Crash recovery: SIGKILL a process and restart it; the monitor raises and clears the
//! liveness alerts and the others carry on. Runs one at a time (shared iceoryx2 root).

use std::path::Path;
use std::time::Duration;

use tests::{TestDir, s, signal, spawn, wait};

fn tmp(test: &str) -> TestDir {
    TestDir::new("live", test)
}

/// States of one kind of alert in the monitor's output, in order.
fn events(out: &Path, kind: &str) -> Vec<String> {
    timed_events(out, kind)
        .into_iter()
        .map(|(s, _)| s)
        .collect()
}

/// (state, monitor time s) of one kind of alert, in order.
fn timed_events(out: &Path, kind: &str) -> Vec<(String, f64)> {
    std::fs::read_to_string(out)
        .unwrap()
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|v| v["alert"] == kind)
        .map(|v| {
            (
                v["state"].as_str().unwrap_or("").to_string(),
                v["t_s"].as_f64().unwrap_or(0.0),
            )
        })
        .collect()
}

#[test]
fn killing_and_restarting_the_estimator_raises_and_clears_estimator_stale() {
    let _run = tests::alone();
    let d = tmp("est");
    let v = "live-est";
    let mut mon = spawn(
        "adhesion-monitor",
        &["run", "--vehicle-id", v],
        Some(&d.join("m.out")),
    );
    let mut est = spawn("estimator", &["run", "--vehicle-id", v], None);
    std::thread::sleep(Duration::from_millis(500));
    let mut gw = spawn(
        "sensor-gateway",
        &[
            "run",
            "--vehicle-id",
            v,
            "--source",
            "sim:dry",
            "--duration",
            "7",
            "--summary-json",
            s(&d.join("gw.json")),
        ],
        None,
    );
    std::thread::sleep(Duration::from_millis(2500));
    signal(&est, libc::SIGKILL);
    let _ = est.wait();
    std::thread::sleep(Duration::from_millis(1000));
    let mut est2 = spawn("estimator", &["run", "--vehicle-id", v], None);
    assert_eq!(
        wait(&mut gw, "gw", Duration::from_secs(30)),
        0,
        "the gateway runs on while the estimator is down"
    );
    let gw: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("gw.json")).unwrap()).unwrap();
    assert_eq!(
        gw["published"], 7001,
        "the gateway's published count never stalled"
    );
    std::thread::sleep(Duration::from_millis(300));
    signal(&est2, libc::SIGINT);
    assert_eq!(wait(&mut est2, "est2", Duration::from_secs(10)), 0);
    signal(&mon, libc::SIGINT);
    assert_eq!(wait(&mut mon, "mon", Duration::from_secs(10)), 0);
    let ev = events(&d.join("m.out"), "ESTIMATOR_STALE");
    assert!(
        ev.len() >= 2 && ev[0] == "raised" && ev[1] == "cleared",
        "ESTIMATOR_STALE events: {ev:?}"
    );
}

#[test]
fn killing_and_restarting_the_gateway_raises_and_clears_sensor_stale() {
    let _run = tests::alone();
    let d = tmp("gw");
    let v = "live-gw";
    let mut mon = spawn(
        "adhesion-monitor",
        &[
            "run",
            "--vehicle-id",
            v,
            "--summary-json",
            s(&d.join("mon.json")),
        ],
        Some(&d.join("m.out")),
    );
    let mut est = spawn(
        "estimator",
        &[
            "run",
            "--vehicle-id",
            v,
            "--summary-json",
            s(&d.join("est.json")),
        ],
        None,
    );
    std::thread::sleep(Duration::from_millis(500));
    let gw = spawn(
        "sensor-gateway",
        &[
            "run",
            "--vehicle-id",
            v,
            "--source",
            "sim:dry",
            "--duration",
            "30",
        ],
        None,
    );
    std::thread::sleep(Duration::from_millis(2500));
    signal(&gw, libc::SIGKILL);
    let mut gw = gw;
    let _ = gw.wait();
    std::thread::sleep(Duration::from_millis(1000));
    let mut gw2 = spawn(
        "sensor-gateway",
        &[
            "run",
            "--vehicle-id",
            v,
            "--source",
            "sim:dry",
            "--duration",
            "2",
        ],
        None,
    );
    assert_eq!(wait(&mut gw2, "gw2", Duration::from_secs(30)), 0);
    std::thread::sleep(Duration::from_millis(300));
    // The monitor stops first: stopping the estimator first would (rightly) raise an
    // ESTIMATOR_STALE that nothing clears.
    signal(&mon, libc::SIGINT);
    assert_eq!(wait(&mut mon, "mon", Duration::from_secs(10)), 0);
    signal(&est, libc::SIGINT);
    assert_eq!(
        wait(&mut est, "est", Duration::from_secs(10)),
        0,
        "the estimator carried on"
    );
    let ev = events(&d.join("m.out"), "SENSOR_STALE");
    assert!(
        ev.len() >= 2 && ev[0] == "raised" && ev[1] == "cleared",
        "SENSOR_STALE events: {ev:?}"
    );
    // Heartbeats keep the estimator alive while the sensor is down. This VM can deschedule a
    // process for tens of milliseconds, so a brief ESTIMATOR_STALE (the default threshold is
    // 50 ms) may come and go; none may last 0.5 s. A stall just before the monitor stops can
    // leave a last raise without its clear: it then must have been raised less than 0.5 s
    // before the monitor's exit (`run_s`, on the same clock as the alerts' `t_s`).
    let mon_summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("mon.json")).unwrap()).unwrap();
    let exit_s = mon_summary["run_s"].as_f64().expect("run_s in the summary");
    let est_events = timed_events(&d.join("m.out"), "ESTIMATOR_STALE");
    for pair in est_events.chunks(2) {
        let (raised, until) = match pair {
            [r, c] if c.0 == "cleared" => (r, c.1),
            [r] => (r, exit_s),
            _ => (&pair[0], f64::INFINITY),
        };
        assert!(
            raised.0 == "raised" && until - raised.1 < 0.5,
            "ESTIMATOR_STALE lasted (monitor exit at {exit_s} s): {est_events:?}"
        );
    }
    let est: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("est.json")).unwrap()).unwrap();
    assert!(est["source_restarts"].as_u64().unwrap() >= 1, "{est}");
    assert!(est["frames_received"].as_u64().unwrap() > 3000, "{est}");
}
