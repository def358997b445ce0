//! Every `bench` subcommand runs briefly and produces a well-formed JSON report: numbers
//! present and finite, percentiles ordered. No timing thresholds (shared, noisy machines).

use std::process::Command;
use std::sync::Mutex;
use std::time::Duration;

use serde_json::Value;
use tests::output_within;

static SERIAL: Mutex<()> = Mutex::new(());

fn bench(args: &[&str]) -> Value {
    let exe = env!("CARGO_BIN_EXE_bench");
    // A few seconds each here; the limit only turns a hang into a failure.
    let o = output_within(
        Command::new(exe)
            .env(bench::launch::BINARIES_BUILT_ENV, "1")
            .args(args),
        Duration::from_secs(300),
    );
    assert!(
        o.status.success(),
        "bench {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "bench {args:?}: not JSON ({e}): {}",
            String::from_utf8_lossy(&o.stdout)
        )
    })
}

fn number(v: &Value, key: &str) -> f64 {
    let x = v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("`{key}` missing in {v}"));
    assert!(x.is_finite(), "`{key}` = {x}");
    x
}

fn ordered_percentiles(v: &Value) {
    let p: Vec<f64> = ["p50_us", "p90_us", "p99_us", "p999_us", "max_us"]
        .iter()
        .map(|k| number(v, k))
        .collect();
    assert!(p[0] > 0.0, "{v}");
    assert!(
        p.windows(2).all(|w| w[0] <= w[1]),
        "percentiles not ordered: {v}"
    );
}

#[test]
fn latency_reports_every_transport() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let d = tests::TestDir::new("bench-cli", "latency");
    let plot = d.join("latency.svg");
    let v = bench(&[
        "latency",
        "--rate",
        "1000",
        "--duration",
        "1",
        "--json",
        "--plot",
        plot.to_str().unwrap(),
    ]);
    for t in ["iceoryx2-waitset", "iceoryx2-spin", "uds", "crossbeam"] {
        ordered_percentiles(&v[t]);
        assert!(number(&v[t], "cpu_us_per_msg") > 0.0);
        assert!(v[t]["lost"].as_u64().is_some());
    }
    assert!(std::fs::read_to_string(&plot).unwrap().starts_with("<svg"));
}

#[test]
fn filter_reports_both_sensor_sets_and_the_route_monitor() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let v = bench(&["filter", "--seconds", "2", "--json"]);
    // The two filter steps, and the route rows: the estimator on `line` beside the monitor,
    // without and with the calibration carried in.
    for row in [
        "full-state",
        "inertial",
        "estimator-onboard-line-run",
        "monitor-onboard-line-route",
        "monitor-onboard-line-route-carried",
        "monitor-full-state-onboard-line-route-carried",
    ] {
        let m = number(&v[row], "median_us");
        let p99 = number(&v[row], "p99_us");
        assert!(m > 0.0 && m <= p99, "{row}: {v}");
    }
    assert!(number(&v, "simulator_x_realtime") > 0.0);
}

#[test]
fn simulator_reports_each_sensor_set_with_and_without_a_pipe() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let v = bench(&[
        "simulator",
        "--route",
        "demo",
        "--duration",
        "2",
        "--repeats",
        "2",
        "--json",
    ]);
    assert_eq!(v["route"], "demo");
    for set in ["full-state", "inertial"] {
        for mode in ["nothing_written", "csv_to_pipe"] {
            let e = &v[format!("{set}/{mode}")];
            let (lo, mid, hi) = (
                number(e, "min_x_realtime"),
                number(e, "median_x_realtime"),
                number(e, "max_x_realtime"),
            );
            assert!(0.0 < lo && lo <= mid && mid <= hi, "{e}");
            assert_eq!(e["frames"], 2001, "{e}");
        }
    }
}

#[test]
fn pipeline_reports_stages_loss_cpu_and_memory() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let v = bench(&["pipeline", "--rate", "1000", "--duration", "2", "--json"]);
    for stage in ["frame_hop", "filter", "estimate_hop", "end_to_end"] {
        ordered_percentiles(&v[stage]);
    }
    assert!(v["lost"].as_u64().is_some());
    for p in ["sensor-gateway", "estimator", "adhesion-monitor"] {
        assert!(number(&v["cpu_percent"], p) > 0.0);
        assert!(number(&v["peak_rss_mib"], p) > 1.0);
        // RSS tracked after warm-up (half of this 2 s run).
        let rss = &v["rss_kib"][p];
        assert!(number(rss, "samples") >= 1.0, "{rss}");
        assert!(
            number(rss, "max_after_warmup_kib") >= number(rss, "at_warmup_kib"),
            "{rss}"
        );
    }
}

#[test]
fn throughput_reports_replay_and_live_rates() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let v = bench(&[
        "throughput",
        "--frames",
        "20000",
        "--live-rates",
        "1000",
        "--step-duration",
        "1",
        "--json",
    ]);
    assert!(number(&v, "replay_frames_per_s") > 0.0);
    assert_eq!(v["replay_frames"], 20000);
    assert_eq!(
        v["replay_lost"], 0,
        "a replay applies backpressure: nothing may be lost"
    );
    let live = v["live"].as_array().unwrap();
    assert_eq!(live.len(), 1);
    assert!(live[0]["lost"].as_u64().is_some() && live[0]["published"].as_u64().unwrap() > 900);
    assert!(number(&v, "live_max_zero_loss_hz") >= 0.0);
}

#[test]
fn fleet_reports_every_alert_in_the_map_and_its_latency() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let v = bench(&[
        "fleet",
        "--vehicles",
        "3",
        "--route",
        "demo",
        "--duration",
        "6",
        "--json",
    ]);
    for key in [
        "alerts_sent",
        "alerts_received_unique",
        "summaries_sent",
        "summaries_received",
        "summaries_dropped",
        "p50_ms",
        "p99_ms",
        "msgs_per_s",
    ] {
        assert!(v.get(key).is_some(), "`{key}` missing in {v}");
    }
    let sent = number(&v, "alerts_sent");
    assert!(sent > 0.0, "{v}");
    assert_eq!(number(&v, "alerts_received_unique"), sent, "{v}");
    let summaries = number(&v, "summaries_sent");
    assert!(summaries > 0.0, "{v}");
    assert_eq!(number(&v, "summaries_received"), summaries, "{v}");
    assert_eq!(number(&v, "summaries_dropped"), 0.0, "{v}");
    assert_eq!(v["drained"], true, "{v}");
    assert!(number(&v, "p50_ms") <= number(&v, "p99_ms"), "{v}");
}

/// The first fleet target, in the long suite: 50 vehicles on `line`, every link cut for 60 s,
/// then the broker killed with SIGKILL and restarted: every alert event in the map once,
/// none dropped, every queue acknowledged to empty.
#[test]
#[ignore = "long suite: 50 vehicles for 200 s"]
fn fifty_vehicles_lose_no_alert_through_a_link_cut_and_a_broker_kill() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let v = bench(&[
        "fleet",
        "--vehicles",
        "50",
        "--duration",
        "200",
        "--cut-link",
        "60",
        "--kill-broker",
        "--json",
    ]);
    // On `line` each vehicle raises its stream's first alert 1 s after it starts.
    let sent = number(&v, "alerts_sent");
    assert!(sent >= 40.0, "{v}");
    assert!(number(&v, "summaries_sent") > 100.0, "{v}");
    assert_eq!(number(&v, "alerts_received_unique"), sent, "{v}");
    assert_eq!(number(&v, "alerts_dropped"), 0.0, "{v}");
    assert_eq!(
        number(&v, "summaries_received"),
        number(&v, "summaries_sent"),
        "{v}"
    );
    assert_eq!(v["drained"], true, "{v}");
    let faults = v["faults"].as_array().map_or(0, Vec::len);
    assert_eq!(faults, 2, "both faults injected: {v}");
    eprintln!("{v}");
}

#[test]
fn uplink_cost_runs_the_pipeline_without_and_with_the_uplink() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    // The demo route up to past its first alert (72.6 s), as fast as it goes.
    let v = bench(&[
        "uplink-cost",
        "--duration",
        "80",
        "--pairs",
        "1",
        "--pace",
        "max",
        "--json",
    ]);
    let runs = v["runs"].as_array().expect("runs");
    assert_eq!(runs.len(), 2, "{v}");
    let (without, with) = (&runs[0], &runs[1]);
    assert_eq!(
        (&without["uplink"], &with["uplink"]),
        (&Value::Bool(false), &Value::Bool(true))
    );
    for r in runs {
        assert_eq!(r["lost"], 0, "{v}");
    }
    // The alerts the monitor raised all went through the uplink into the map.
    let raised = number(with, "alerts_raised");
    assert!(raised >= 1.0, "{v}");
    let received = number(with, "uplink_alerts_received");
    assert!(received >= raised, "{v}");
    assert_eq!(number(&v, "map_stored"), received, "{v}");
    // And the segment summaries of the 80 s the monitor made on the route; the map
    // acknowledged every event of both kinds.
    let summaries = number(with, "uplink_summaries_received");
    assert!(summaries >= 5.0, "{v}");
    assert_eq!(number(&v, "map_summaries"), summaries, "{v}");
    assert_eq!(number(with, "uplink_acked"), received + summaries, "{v}");
    assert!(without["uplink_alerts_received"].is_null(), "{v}");
    assert!(number(&v, "p50_ratio") > 0.0, "{v}");
}
