//! The installation config, through the real binaries: `check-config` reports every problem
//! with its key and line; `--config` drives all three processes, flags override it; alert ids
//! continue over a SIGKILL and restart of the monitor.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use tests::{TestDir, bin_dir, json, s, signal, spawn, wait};

fn tmp(test: &str) -> TestDir {
    TestDir::new("config", test)
}

fn check_config(binary: &str, config: &Path) -> (i32, String) {
    let o = Command::new(bin_dir().join(binary))
        .args(["check-config", "--config", s(config)])
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
    )
}

#[test]
fn check_config_loads_the_installed_route_and_warns_when_the_gateway_runs_another() {
    let _run = tests::shared();
    let d = tmp("route");
    let bad = d.join("bad.toml");
    std::fs::write(&bad, "[vehicle]\nroute = \"no-such-route.toml\"\n").unwrap();
    let (code, out) = check_config("estimator", &bad);
    assert_eq!(code, 1, "{out}");
    assert!(
        out.contains(&format!("{}:2: error: key `vehicle.route`", s(&bad))),
        "{out}"
    );
    let other = d.join("other.toml");
    std::fs::write(
        &other,
        "[vehicle]\nroute = \"line\"\n[gateway]\nsource = \"route:demo\"\n\
         [estimator]\ncpu = 0\n[monitor]\ncpu = 0\n",
    )
    .unwrap();
    let (code, out) = check_config("estimator", &other);
    assert_eq!(code, 0, "{out}");
    assert!(
        out.contains("warning: key `gateway.source`") && out.contains("vehicle.route is `line`"),
        "{out}"
    );
}

#[test]
fn check_config_lists_every_problem_with_key_and_line() {
    let _run = tests::shared();
    let d = tmp("check");
    let bad = d.join("bad.toml");
    std::fs::write(
        &bad,
        "vehicle_id = \"1\"\n\
         [vehicle]\n\
         params = \"no-such-params.toml\"\n\
         rate_hz = 0\n\
         [gateway]\n\
         source = \"sim:no-such-scenario\"\n\
         [estimator]\n\
         tuning = \"missing-tuning.toml\"\n\
         cpu = 4000\n\
         heartbeat_ms = 80\n\
         [monitor]\n\
         alerts = \"/no/such/dir/alerts.jsonl\"\n\
         estimator_stale_ms = 50\n\
         colour = \"red\"\n",
    )
    .unwrap();
    for binary in ["sensor-gateway", "estimator", "adhesion-monitor"] {
        let (code, out) = check_config(binary, &bad);
        assert_eq!(code, 1, "{binary}: {out}");
        let name = s(&bad);
        for want in [
            format!("{name}:3: error: key `vehicle.params`"),
            format!("{name}:4: error: key `vehicle.rate_hz`"),
            format!("{name}:6: error: key `gateway.source`"),
            format!("{name}:8: error: key `estimator.tuning`"),
            format!("{name}:9: error: key `estimator.cpu`"),
            format!("{name}:10: error: key `estimator.heartbeat_ms`"),
            format!("{name}:12: error: key `monitor.alerts`"),
            format!("{name}:14: error: key `monitor.colour`"),
        ] {
            assert!(out.contains(&want), "{binary}: no `{want}` in\n{out}");
        }
        assert!(out.contains("8 error(s)"), "{binary}: {out}");
    }

    let good = d.join("good.toml");
    std::fs::write(
        &good,
        format!(
            "[estimator]\ncpu = 0\n[monitor]\ncpu = 0\nalerts = \"{}\"\n",
            s(&d.join("a.jsonl"))
        ),
    )
    .unwrap();
    let (code, out) = check_config("estimator", &good);
    assert_eq!(code, 0, "{out}");
    // Sharing the estimator's core is allowed, with a warning.
    assert!(
        out.contains("warning: key `estimator.cpu`")
            && out.contains("0 error(s), 1 warning(s): ok"),
        "{out}"
    );

    // A process refuses a config with an error and names the problem.
    let o = tests::output_within(
        Command::new(bin_dir().join("adhesion-monitor")).args(["run", "--config", s(&bad)]),
        Duration::from_secs(60),
    );
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("key `vehicle.rate_hz`"), "{err}");
}

/// LOW_ADHESION ids in an alerts file, in order.
fn alert_ids(alerts: &Path) -> Vec<(String, u64)> {
    std::fs::read_to_string(alerts)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .map(|v| {
            (
                v["alert"].as_str().unwrap_or("").to_string(),
                v["id"].as_u64().unwrap_or(0),
            )
        })
        .collect()
}

#[test]
fn config_drives_the_pipeline_and_alert_ids_survive_a_monitor_restart() {
    let _run = tests::alone();
    let d = tmp("run");
    let alerts = d.join("alerts.jsonl");
    let config = d.join("creepforce.toml");
    std::fs::write(
        &config,
        format!(
            "vehicle_id = \"cfg-run\"\n\
             [gateway]\nsource = \"sim:very-low\"\nduration_s = 100\nwait_subscribers = 1\nsummary_json = \"{}\"\n\
             [estimator]\nsummary_json = \"{}\"\n\
             [monitor]\nalerts = \"{}\"\nalert_ids = \"{}\"\n",
            s(&d.join("gw.json")),
            s(&d.join("est.json")),
            s(&alerts),
            s(&d.join("alert-ids")),
        ),
    )
    .unwrap();
    let cfg = s(&config);
    let mut mon = spawn("adhesion-monitor", &["run", "--config", cfg], None);
    let mut est = spawn(
        "estimator",
        &["run", "--config", cfg, "--exit-on-eos"],
        None,
    );
    // The gateway waits for the estimator (the config's `wait_subscribers`), so no frame
    // is published before anyone listens however slowly the estimator starts.
    // The flag overrides the config's 100 s.
    let mut gw = spawn(
        "sensor-gateway",
        &["run", "--config", cfg, "--duration", "12"],
        None,
    );

    // Wait for the first LOW_ADHESION, then kill the monitor and start it again.
    let start = Instant::now();
    while !alert_ids(&alerts).iter().any(|(k, _)| k == "LOW_ADHESION") {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "no LOW_ADHESION within 10 s"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    signal(&mon, libc::SIGKILL);
    let _ = mon.wait();
    let first_life = alert_ids(&alerts);
    let mut mon2 = spawn(
        "adhesion-monitor",
        &["run", "--config", cfg, "--exit-on-eos"],
        None,
    );

    assert_eq!(wait(&mut gw, "gateway", Duration::from_secs(40)), 0);
    assert_eq!(wait(&mut est, "estimator", Duration::from_secs(20)), 0);
    assert_eq!(wait(&mut mon2, "monitor", Duration::from_secs(20)), 0);
    assert_eq!(
        json(&d.join("gw.json"))["published"],
        12001,
        "--duration overrides the config"
    );
    assert_eq!(json(&d.join("est.json"))["frames_estimated"], 12001);

    let all = alert_ids(&alerts);
    let second_life = &all[first_life.len()..];
    assert!(
        second_life.iter().any(|(k, _)| k == "LOW_ADHESION"),
        "the restarted monitor alerts again: {all:?}"
    );
    let ids: Vec<u64> = all.iter().map(|(_, id)| *id).collect();
    assert!(
        ids.windows(2).all(|w| w[0] < w[1]),
        "ids repeat or go back: {all:?}"
    );
    // The restart continues after the reserved block.
    assert!(second_life[0].1 > 1000, "{all:?}");
}
