//! The three real processes over iceoryx2: bit-identical to offline, frame accounting, a second
//! monitor, monitor restarts, and no resources left behind. The tests share the machine's
//! iceoryx2 root, so they run one at a time (a lock) with distinct vehicle ids.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use tests::{TestDir, json, s, signal, spawn, wait};

fn tmp(test: &str) -> TestDir {
    TestDir::new("xproc", test)
}

fn bin(name: &str) -> PathBuf {
    tests::bin_dir().join(name)
}

fn run_ok(name: &str, args: &[&str]) -> Vec<u8> {
    let o = Command::new(bin(name)).args(args).output().unwrap();
    assert!(
        o.status.success(),
        "{name} {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o.stdout
}

#[test]
fn replay_through_shared_memory_is_bit_identical_to_offline() {
    let _run = tests::shared();
    replay_matches_offline("bitid", 14, None);
}

/// A replay of 60 001 frames through buffers of 256 frames, 128 estimates and 16 alerts, with
/// a second estimates subscriber that reads 10× slower than the estimator publishes: its
/// buffer overflows hundreds of times over unless every hop waits for the slowest reader
/// (backpressure from the subscribers back to the file). Nothing may be lost, by the monitor
/// or the slow reader, and the result is still the offline one, bit for bit. (Without the
/// estimator's lossless publisher, the slow reader gets a fraction of the estimates and the
/// estimator counts the rest undelivered.)
#[test]
fn a_long_replay_through_small_buffers_loses_nothing() {
    let _run = tests::shared();
    replay_matches_offline("lossless", 60, Some((256, 128, 16)));
}

/// Subscribe to the estimates with `buffer` samples and read them slowly (1 ms pause after
/// every 8), until the end of the stream; returns how many estimates came (heartbeats not
/// counted).
fn slow_reader(vehicle: String, buffer: usize) -> std::thread::JoinHandle<u64> {
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let h = std::thread::spawn(move || {
        let node = runtime::ipc::create_node("slow-reader").expect("node");
        let inlet: runtime::ipc::Inlet<shm_types::ForceEstimate> =
            runtime::ipc::Inlet::open(&node, &vehicle, shm_types::Stream::Estimates, Some(buffer))
                .expect("estimates inlet");
        ready_tx.send(()).expect("ready");
        let (mut n, mut end) = (0u64, false);
        let start = std::time::Instant::now();
        while !end && start.elapsed() < Duration::from_secs(300) {
            let mut taken = 0;
            inlet
                .drain(|e| {
                    let f = e.flags();
                    end |= f.contains(shm_types::EstimateFlags::END_OF_STREAM);
                    if !f.intersects(
                        shm_types::EstimateFlags::HEARTBEAT
                            | shm_types::EstimateFlags::END_OF_STREAM,
                    ) {
                        n += 1;
                    }
                    taken += 1;
                    if taken % 8 == 0 {
                        std::thread::sleep(Duration::from_millis(1));
                    }
                })
                .expect("receive");
            std::thread::sleep(Duration::from_millis(1));
        }
        n
    });
    ready_rx.recv().expect("the slow reader starts");
    h
}

/// Replay `seconds` of the switching run (at max pace) through the three processes, with
/// the subscriber buffers `buffers` (frames, estimates, alerts) or the defaults, and compare
/// with the offline run: estimates byte for byte, alerts in all but the id, every count.
fn replay_matches_offline(name: &str, seconds: u64, buffers: Option<(usize, usize, usize)>) {
    let d = tmp(name);
    let frames = d.join("frames.csv");
    run_ok(
        "sensor-gateway",
        &[
            "simulate",
            "--scenario",
            "switching",
            "--duration",
            &seconds.to_string(),
            "--frames",
            s(&frames),
        ],
    );
    let config = d.join("creepforce.toml");
    let mut with_config: Vec<&str> = Vec::new();
    if let Some((f, e, a)) = buffers {
        std::fs::write(
            &config,
            format!(
                "[buffers]\nframes = {f}\nestimates = {e}\nalerts = {a}\n\
                 [gateway]\ncpu = 0\n[estimator]\ncpu = 0\n[monitor]\ncpu = 0\n"
            ),
        )
        .unwrap();
        with_config = vec!["--config", s(&config)];
    }
    let offline = d.join("offline.csv");
    run_ok(
        "estimator",
        &["offline", "--frames", s(&frames), "--out", s(&offline)],
    );
    let offline_alerts = run_ok("adhesion-monitor", &["offline", "--estimates", s(&offline)]);
    assert!(!offline_alerts.is_empty(), "the run should alert");
    let v = format!("xproc-{name}");
    // With small buffers, a second, slow estimates reader: the estimator waits for two.
    let slow = buffers.map(|(_, e, _)| slow_reader(v.clone(), e));
    let subscribers = if slow.is_some() { "2" } else { "1" };
    fn args<'a>(a: &[&'a str], config: &[&'a str]) -> Vec<&'a str> {
        [a, config].concat()
    }
    let (mon_json, est_json, gw_json) = (d.join("mon.json"), d.join("est.json"), d.join("gw.json"));
    let shm = d.join("shm.csv");
    let mut mon = spawn(
        "adhesion-monitor",
        &args(
            &[
                "run",
                "--vehicle-id",
                &v,
                "--exit-on-eos",
                "--summary-json",
                s(&mon_json),
            ],
            &with_config,
        ),
        Some(&d.join("alerts.jsonl")),
    );
    let mut est = spawn(
        "estimator",
        &args(
            &[
                "run",
                "--vehicle-id",
                &v,
                "--exit-on-eos",
                "--wait-subscribers",
                subscribers,
                "--record",
                s(&shm),
                "--summary-json",
                s(&est_json),
            ],
            &with_config,
        ),
        None,
    );
    let mut gw = spawn(
        "sensor-gateway",
        &args(
            &[
                "run",
                "--vehicle-id",
                &v,
                "--source",
                s(&frames),
                "--pace",
                "max",
                "--wait-subscribers",
                "1",
                "--summary-json",
                s(&gw_json),
            ],
            &with_config,
        ),
        None,
    );
    assert_eq!(wait(&mut gw, "gateway", Duration::from_secs(120)), 0);
    assert_eq!(wait(&mut est, "estimator", Duration::from_secs(60)), 0);
    assert_eq!(wait(&mut mon, "monitor", Duration::from_secs(60)), 0);
    assert!(
        std::fs::read(d.join("shm.csv")).unwrap() == std::fs::read(&offline).unwrap(),
        "estimates differ from offline"
    );
    // Liveness alerts (ESTIMATOR_STALE, SENSOR_STALE) depend on timing; LOW_ADHESION must match
    // in everything but the id: the running monitor numbers every alert it sends in one
    // sequence (liveness alerts included), offline numbers LOW_ADHESION alone.
    let low_adhesion = |bytes: &[u8]| {
        String::from_utf8_lossy(bytes)
            .lines()
            .filter(|l| l.contains("LOW_ADHESION"))
            .map(|l| {
                let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
                v.as_object_mut().unwrap().remove("id");
                v
            })
            .collect::<Vec<_>>()
    };
    let shm_alerts = std::fs::read(d.join("alerts.jsonl")).unwrap();
    let ids: Vec<u64> = String::from_utf8_lossy(&shm_alerts)
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["id"]
                .as_u64()
                .unwrap()
        })
        .collect();
    assert!(
        ids.windows(2).all(|w| w[0] < w[1]),
        "alert ids not increasing: {ids:?}"
    );
    assert!(!low_adhesion(&shm_alerts).is_empty());
    assert_eq!(
        low_adhesion(&shm_alerts),
        low_adhesion(&offline_alerts),
        "alerts differ from offline"
    );
    let n = seconds * 1000 + 1;
    let (gw, est, mon) = (json(&gw_json), json(&est_json), json(&mon_json));
    assert_eq!(
        (gw["published"].as_u64(), gw["undelivered"].as_u64()),
        (Some(n), Some(0)),
        "{gw}"
    );
    assert_eq!(est["frames_received"], n, "{est}");
    assert_eq!(est["frames_missing"], 0, "{est}");
    assert_eq!(est["lossless"], true, "{est}");
    assert_eq!(
        (
            est["estimates_published"].as_u64(),
            est["estimates_undelivered"].as_u64()
        ),
        (Some(n), Some(0)),
        "{est}"
    );
    assert_eq!(mon["estimates_received"], n, "{mon}");
    assert_eq!(mon["estimates_missing"], 0, "{mon}");
    if let Some(h) = slow {
        assert_eq!(
            h.join().expect("slow reader"),
            n,
            "the slow reader lost estimates"
        );
    }
}

/// The monitor, the estimator (with `estimator_extra`) and the gateway (with
/// `gateway_source`: its source, duration and pace) of vehicle `v`, run to the end of the
/// source; their summaries (gateway, estimator, monitor).
fn run_three(
    d: &Path,
    v: &str,
    gateway_source: &[&str],
    estimator_extra: &[&str],
) -> (serde_json::Value, serde_json::Value, serde_json::Value) {
    run_three_with(d, v, gateway_source, estimator_extra, &[])
}

/// [`run_three`] with more arguments for the monitor.
fn run_three_with(
    d: &Path,
    v: &str,
    gateway_source: &[&str],
    estimator_extra: &[&str],
    monitor_extra: &[&str],
) -> (serde_json::Value, serde_json::Value, serde_json::Value) {
    let summary = |name: &str| d.join(name);
    let (mon_json, est_json, gw_json) =
        (summary("mon.json"), summary("est.json"), summary("gw.json"));
    let mut mon_args = vec![
        "run",
        "--vehicle-id",
        v,
        "--exit-on-eos",
        "--cpu",
        "0",
        "--summary-json",
        s(&mon_json),
    ];
    mon_args.extend_from_slice(monitor_extra);
    let mut mon = spawn("adhesion-monitor", &mon_args, Some(&d.join("alerts.jsonl")));
    let mut est_args = vec![
        "run",
        "--vehicle-id",
        v,
        "--exit-on-eos",
        "--cpu",
        "1",
        "--wait-subscribers",
        "1",
        "--summary-json",
        s(&est_json),
    ];
    est_args.extend_from_slice(estimator_extra);
    let mut est = spawn("estimator", &est_args, None);
    let mut gw_args = vec!["run", "--vehicle-id", v];
    gw_args.extend_from_slice(gateway_source);
    gw_args.extend_from_slice(&[
        "--cpu",
        "0",
        "--wait-subscribers",
        "1",
        "--summary-json",
        s(&gw_json),
    ]);
    let mut gw = spawn("sensor-gateway", &gw_args, None);
    assert_eq!(wait(&mut gw, "gateway", Duration::from_secs(60)), 0);
    assert_eq!(wait(&mut est, "estimator", Duration::from_secs(30)), 0);
    assert_eq!(wait(&mut mon, "monitor", Duration::from_secs(30)), 0);
    (json(&gw_json), json(&est_json), json(&mon_json))
}

#[test]
fn real_time_run_loses_nothing_and_accounts_for_every_frame() {
    let _run = tests::alone();
    let d = tmp("acct");
    let v = "xproc-acct";
    let (gw, est, mon) = run_three(&d, v, &["--source", "sim:dry", "--duration", "10"], &[]);
    let published = gw["published"].as_u64().unwrap();
    let received = est["frames_received"].as_u64().unwrap();
    let missing = est["frames_missing"].as_u64().unwrap();
    assert_eq!(published, 10_001);
    // published = received + dropped, and nothing is dropped at 1 kHz.
    assert_eq!(published, received + missing);
    assert_eq!(missing, 0);
    assert_eq!(gw["undelivered"], 0);
    assert_eq!(
        mon["estimates_received"].as_u64().unwrap(),
        est["estimates_published"].as_u64().unwrap()
    );
    assert_eq!(mon["estimates_missing"], 0);
    let lat = &mon["latency"]["end_to_end"];
    assert_eq!(lat["count"].as_u64().unwrap(), received);
    assert!(lat["p50_us"].as_u64().unwrap() <= lat["p99_us"].as_u64().unwrap());
}

#[test]
fn a_route_runs_through_the_pipeline_with_the_onboard_sensors() {
    let _run = tests::alone();
    let d = tmp("route");
    let v = "xproc-route";
    let (gw, est, mon) = run_three(
        &d,
        v,
        &[
            "--source",
            "route:demo",
            "--duration",
            "20",
            "--pace",
            "max",
        ],
        &["--record", s(&d.join("est.csv")), "--route", "demo"],
    );
    // A replayed pace is lossless: every frame of the 20 s arrives and is estimated.
    assert_eq!(gw["published"].as_u64().unwrap(), 20_001);
    assert_eq!(est["frames_received"].as_u64().unwrap(), 20_001);
    assert_eq!(est["frames_missing"], 0);
    // Onboard estimates are not judged (creepage unmeasured), and the monitor says so.
    assert_eq!(mon["estimates_unassessable"].as_u64().unwrap(), 20_001);
    // The frames carry no true speed: the estimates take the radar's, the train starting
    // from the platform and reaching about 14 m/s in 20 s.
    let text = std::fs::read_to_string(d.join("est.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header.iter().position(|c| *c == "speed").unwrap();
    let speeds: Vec<f64> = lines
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect();
    assert_eq!(speeds.len(), 20_001);
    let last = *speeds.last().unwrap();
    assert!(speeds.iter().all(|v| v.is_finite()), "finite speeds");
    assert!(
        speeds[0].abs() < 0.2,
        "at rest at the platform: {} m/s",
        speeds[0]
    );
    assert!(last > 10.0 && last < 20.0, "{last} m/s after 20 s");
    // Every estimate names the installed route and carries the corrected odometry.
    let checksum = vehicle_model::Route::preset("demo").unwrap().checksum();
    let column = |name: &str| -> Vec<String> {
        let i = header.iter().position(|c| *c == name).unwrap();
        text.lines()
            .skip(1)
            .map(|l| l.split(',').nth(i).unwrap().to_string())
            .collect()
    };
    assert!(
        column("route_checksum")
            .iter()
            .all(|c| *c == checksum.to_string())
    );
    assert!(
        column("position_sd")
            .iter()
            .all(|v| v.parse::<f64>().unwrap().is_finite())
    );
}

#[test]
fn the_demo_route_raises_low_adhesion_on_its_leaf_patch_through_shared_memory_as_offline() {
    // The main job's run: all of `demo` with the onboard sensors, live from the gateway's
    // simulation. The trailer axles brake onto the leaf patch from 1300 m: LOW_ADHESION
    // raised there with its span, wheelsets and μ, nowhere else; the alerts through shared
    // memory are those of the recorded estimates replayed offline.
    let _run = tests::alone();
    let d = tmp("route-alerts");
    let (_, est, mon) = run_three_with(
        &d,
        "xproc-route-alerts",
        &["--source", "route:demo", "--pace", "max"],
        &["--record", s(&d.join("est.csv")), "--route", "demo"],
        &["--route", "demo"],
    );
    assert!(est["frames_received"].as_u64().unwrap() > 100_000);
    assert!(mon["judgement_windows"].as_u64().unwrap() > 500);
    assert!(mon["wheelsets_judged"].as_u64().unwrap() > 100);
    assert_eq!(mon["estimates_other_route"], 0);
    let live: Vec<serde_json::Value> = std::fs::read_to_string(d.join("alerts.jsonl"))
        .unwrap()
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).unwrap())
        .filter(|a: &serde_json::Value| a["alert"] == "LOW_ADHESION")
        .collect();
    let raised: Vec<_> = live.iter().filter(|a| a["state"] == "raised").collect();
    assert_eq!(raised.len(), 1, "{live:?}");
    let a = raised[0];
    let (start, end) = (
        a["span_start_m"].as_f64().unwrap(),
        a["span_end_m"].as_f64().unwrap(),
    );
    assert!(start > 1290.0 && end < 1400.0 && start < end, "{a}");
    assert!(matches!(
        a["level"].as_str().unwrap(),
        "low" | "low_or_very_low"
    ));
    assert_eq!(a["category"], "reportable");
    assert!(a["mu"].as_f64().unwrap() <= 0.06, "{a}");
    assert!(!a["wheelsets"].as_array().unwrap().is_empty());
    // The same estimates replayed offline give the same alerts, field for field but the id
    // (the process numbers its liveness alerts in the same sequence).
    let no_id = |mut a: serde_json::Value| {
        a.as_object_mut().unwrap().remove("id");
        a
    };
    let live: Vec<_> = live.into_iter().map(no_id).collect();
    let o = Command::new(bin("adhesion-monitor"))
        .args([
            "offline",
            "--estimates",
            s(&d.join("est.csv")),
            "--route",
            "demo",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let offline: Vec<serde_json::Value> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| no_id(serde_json::from_str(l).unwrap()))
        .collect();
    assert_eq!(live, offline);
}

#[test]
fn a_recorded_route_run_replayed_through_shared_memory_is_bit_identical_to_offline() {
    // 45 s of `demo` with the onboard sensors: out of the station, through the transition
    // and into the 800 m curve, where the route's inputs and the odometry's correction work.
    let _run = tests::alone();
    let d = tmp("route-replay");
    let frames = d.join("frames.csv");
    run_ok(
        "sensor-gateway",
        &[
            "simulate",
            "--route",
            "demo",
            "--sensors",
            "onboard",
            "--seed",
            "3",
            "--duration",
            "45",
            "--frames",
            s(&frames),
        ],
    );
    // A radius calibration carried from an earlier run of the vehicle (here the same frames,
    // offline), then the run offline and through shared memory, each from a copy of it.
    let (carried, offline_state, shm_state) = (
        d.join("carried.toml"),
        d.join("offline-state.toml"),
        d.join("shm-state.toml"),
    );
    let offline = d.join("offline.csv");
    let estimate_offline = |state: &Path| {
        run_ok(
            "estimator",
            &[
                "offline",
                "--frames",
                s(&frames),
                "--out",
                s(&offline),
                "--route",
                "demo",
                "--calibration-state",
                s(state),
            ],
        )
    };
    estimate_offline(&carried);
    std::fs::copy(&carried, &offline_state).unwrap();
    std::fs::copy(&carried, &shm_state).unwrap();
    estimate_offline(&offline_state);
    let shm = d.join("shm.csv");
    let (_, est, _) = run_three(
        &d,
        "xproc-route-replay",
        &["--source", s(&frames), "--pace", "max"],
        &[
            "--record",
            s(&shm),
            "--route",
            "demo",
            "--calibration-state",
            s(&shm_state),
        ],
    );
    assert_eq!(est["frames_received"].as_u64().unwrap(), 45_001);
    let (a, b) = (
        std::fs::read(&offline).unwrap(),
        std::fs::read(&shm).unwrap(),
    );
    assert_eq!(a.len(), b.len());
    assert!(
        a == b,
        "the estimates through shared memory differ from offline"
    );
    let carried = std::fs::read_to_string(&carried).unwrap();
    assert!(carried.contains("wheelset = \"FF\""), "{carried}");
    assert_eq!(
        std::fs::read_to_string(&offline_state).unwrap(),
        std::fs::read_to_string(&shm_state).unwrap(),
        "the calibration written back"
    );
}

#[test]
fn second_monitor_and_monitor_restart_leave_the_estimator_undisturbed() {
    let _run = tests::alone();
    let d = tmp("monitors");
    let v = "xproc-monitors";
    let mut first = spawn(
        "adhesion-monitor",
        &[
            "run",
            "--vehicle-id",
            v,
            "--exit-on-eos",
            "--summary-json",
            s(&d.join("m1.json")),
        ],
        Some(&d.join("m1.out")),
    );
    let mut second = spawn(
        "adhesion-monitor",
        &[
            "run",
            "--vehicle-id",
            v,
            "--summary-json",
            s(&d.join("m2.json")),
        ],
        Some(&d.join("m2.out")),
    );
    let mut est = spawn(
        "estimator",
        &[
            "run",
            "--vehicle-id",
            v,
            "--exit-on-eos",
            "--wait-subscribers",
            "2",
            "--summary-json",
            s(&d.join("est.json")),
        ],
        None,
    );
    let mut gw = spawn(
        "sensor-gateway",
        &[
            "run",
            "--vehicle-id",
            v,
            "--source",
            "sim:dry",
            "--duration",
            "6",
            "--wait-subscribers",
            "1",
            "--summary-json",
            s(&d.join("gw.json")),
        ],
        None,
    );
    std::thread::sleep(Duration::from_secs(2));
    // Kill the second monitor, then start it again: the estimator carries on.
    signal(&second, libc::SIGKILL);
    let _ = second.wait();
    std::thread::sleep(Duration::from_millis(500));
    let mut again = spawn(
        "adhesion-monitor",
        &[
            "run",
            "--vehicle-id",
            v,
            "--exit-on-eos",
            "--summary-json",
            s(&d.join("m3.json")),
        ],
        Some(&d.join("m3.out")),
    );
    assert_eq!(wait(&mut gw, "gateway", Duration::from_secs(60)), 0);
    assert_eq!(wait(&mut est, "estimator", Duration::from_secs(30)), 0);
    assert_eq!(
        wait(&mut first, "first monitor", Duration::from_secs(30)),
        0
    );
    assert_eq!(
        wait(&mut again, "restarted monitor", Duration::from_secs(30)),
        0
    );
    let est = json(&d.join("est.json"));
    assert_eq!(est["frames_received"], 6001);
    assert_eq!(est["frames_missing"], 0);
    assert_eq!(json(&d.join("m1.json"))["estimates_received"], 6001);
    let resumed = json(&d.join("m3.json"))["estimates_received"]
        .as_u64()
        .unwrap();
    assert!(
        resumed > 1000 && resumed < 6001,
        "restarted monitor resumed with {resumed} estimates"
    );
}

#[test]
fn clean_stop_leaves_no_iceoryx2_resources() {
    let _run = tests::alone();
    let d = tmp("clean");
    let v = "xproc-clean";
    let mut mon = spawn(
        "adhesion-monitor",
        &["run", "--vehicle-id", v],
        Some(&d.join("m.out")),
    );
    let mut est = spawn(
        "estimator",
        &["run", "--vehicle-id", v, "--wait-subscribers", "1"],
        None,
    );
    let mut gw = spawn(
        "sensor-gateway",
        &[
            "run",
            "--vehicle-id",
            v,
            "--source",
            "sim:wet",
            "--duration",
            "30",
            "--wait-subscribers",
            "1",
        ],
        None,
    );
    std::thread::sleep(Duration::from_secs(2));
    // SIGINT and SIGTERM: each process stops cleanly and reports.
    signal(&gw, libc::SIGINT);
    signal(&est, libc::SIGTERM);
    signal(&mon, libc::SIGINT);
    assert_eq!(wait(&mut gw, "gateway", Duration::from_secs(10)), 0);
    assert_eq!(wait(&mut est, "estimator", Duration::from_secs(10)), 0);
    assert_eq!(wait(&mut mon, "monitor", Duration::from_secs(10)), 0);
    // iceoryx2 keeps one persistent 16-byte node counter (`*.global_mgmt`, created without
    // ownership by design); nothing else of ours may remain.
    let shm: Vec<String> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("iox2_") && !n.ends_with(".global_mgmt"))
        .collect();
    assert!(shm.is_empty(), "left in /dev/shm: {shm:?}");
    for sub in ["nodes", "services"] {
        let p = Path::new("/tmp/iceoryx2").join(sub);
        if p.exists() {
            let left: Vec<_> = std::fs::read_dir(&p)
                .unwrap()
                .map(|e| e.unwrap().path())
                .collect();
            assert!(left.is_empty(), "left in {}: {left:?}", p.display());
        }
    }
}
