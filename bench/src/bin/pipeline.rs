//! `pipeline`: the main job. Starts the three processes pinned for 2 cores (gateway and
//! monitor on core 0, estimator on core 1), runs the `demo` route with the onboard sensors (or
//! a scenario of the paper, or a recorded run), prints the alerts as they arrive with their
//! position and μ, and the latency and frame-accounting summary at the end, and stops all
//! three cleanly.

use std::path::PathBuf;

use std::process::ExitCode;

use anyhow::Result;
use bench::launch::{PipelineOptions, UplinkOptions, run_pipeline};
use clap::Parser;

#[derive(Parser)]
#[command(
    name = "pipeline",
    version,
    about = "Run sensor-gateway → estimator → adhesion-monitor over iceoryx2 on a simulated or recorded run."
)]
struct Args {
    /// Run a scenario of the paper on tangent track instead of the route: dry, wet, low,
    /// very-low, switching (40 s of the paper's Fig 5 run) or a scenario file.
    #[arg(long, conflicts_with = "source")]
    scenario: Option<String>,
    /// Duration of the simulated run (s) [default: the whole route; 40 s for a scenario].
    #[arg(long)]
    duration: Option<f64>,
    /// The source: a route run live, `route:demo` (the default), `route:line` or
    /// `route:<file>` (the onboard sensors unless `--sensors`; `--duration` cuts it), or a
    /// frames CSV to replay (at `--pace`, default max).
    #[arg(long)]
    source: Option<String>,
    /// Pace: realtime, max or a speed-up factor.
    #[arg(long)]
    pace: Option<String>,
    /// Sensor set of the simulated vehicle: onboard, full-state-onboard (routes); full-state
    /// or inertial (scenarios).
    #[arg(long)]
    sensors: Option<String>,
    /// Estimator busy-polls instead of sleeping on its WaitSet.
    #[arg(long)]
    spin: bool,
    /// Vehicle id of the services (default: unique per run, so a deployed pipeline is untouched).
    #[arg(long)]
    vehicle_id: Option<String>,
    /// Directory for the reports, alerts and latency logs (default: a temporary directory).
    #[arg(long)]
    out_dir: Option<PathBuf>,
    /// Print the final report as one JSON object instead of tables.
    #[arg(long)]
    json: bool,
    /// The route installed in the estimator, for a recorded route run replayed from a file
    /// (default: the route of a `route:` source).
    #[arg(long)]
    route: Option<String>,
    /// Share the alerts with the fleet: run `fleet-uplink` beside the monitor (core 0),
    /// publishing to the MQTT broker at HOST:PORT (docs/fleet.md).
    #[arg(long, value_name = "HOST:PORT")]
    uplink: Option<String>,
    /// The fleet in the uplink's topics (`creepforce/<fleet>/<vehicle>/…`).
    #[arg(long, default_value = "fleet")]
    fleet: String,
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pipeline: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// One alert as the driver's display would show it: kind, state, level and category,
/// position and span, wheelsets (and which of them its bogie judged), μ and its band. A line
/// that is not an alert is printed as it came.
fn alert_line(line: &str) -> String {
    let Ok(a) = serde_json::from_str::<serde_json::Value>(line) else {
        return format!("ALERT {line}");
    };
    let num = |k: &str| a[k].as_f64();
    let text = |k: &str| a[k].as_str().unwrap_or("");
    let mut out = format!(
        "ALERT #{} {} {} t {:.1} s",
        a["id"],
        text("alert"),
        text("state"),
        num("t_s").unwrap_or(f64::NAN)
    );
    if text("alert") != "LOW_ADHESION" {
        return out;
    }
    out += &format!(" level {}", text("level"));
    if let Some(c) = a["category"].as_str() {
        out += &format!(" ({c})");
    }
    if let Some(p) = num("position_m") {
        out += &format!(" at {p:.0} m");
    }
    if let (Some(s), Some(e)) = (num("span_start_m"), num("span_end_m")) {
        out += &format!(" span {s:.0}–{e:.0} m");
    }
    let wheelsets: Vec<&str> = a["wheelsets"]
        .as_array()
        .map(|w| w.iter().filter_map(|x| x.as_str()).collect())
        .unwrap_or_default();
    if !wheelsets.is_empty() {
        out += &format!(" wheelsets {}", wheelsets.join(" "));
        let by_bogie: Vec<&str> = wheelsets
            .iter()
            .copied()
            .filter(|w| a["wheelset_sources"][*w].as_str() == Some("bogie"))
            .collect();
        match by_bogie.len() {
            0 => {}
            1 => out += &format!(" ({} from its bogie)", by_bogie[0]),
            _ => out += &format!(" ({} from their bogies)", by_bogie.join(" ")),
        }
    }
    if let Some(mu) = num("mu") {
        out += &format!(" μ {mu:.3}");
        if let (Some(lo), Some(hi)) = (num("mu_low"), num("mu_high")) {
            out += &format!(" [{lo:.3}, {hi:.3}]");
        }
    }
    out
}

fn run(a: Args) -> Result<()> {
    // The route by default; a scenario runs 40 s unless told.
    let (scenario, source, duration) = match (a.scenario, a.source) {
        (Some(sc), _) => (sc, None, Some(a.duration.unwrap_or(40.0))),
        (None, source) => (
            String::new(),
            Some(source.unwrap_or_else(|| "route:demo".into())),
            a.duration,
        ),
    };
    let opts = PipelineOptions {
        scenario,
        duration,
        source,
        pace: a.pace,
        rate: None,
        sensors: a.sensors,
        spin: a.spin,
        vehicle_id: a.vehicle_id,
        out_dir: a.out_dir,
        rss_warmup_s: None,
        route: a.route,
        uplink: a.uplink.map(|broker| UplinkOptions {
            broker,
            fleet: a.fleet,
            route_id: None,
        }),
    };
    let json = a.json;
    let report = run_pipeline(
        &opts,
        Box::new(move |line| {
            if !json {
                println!("{}", alert_line(&line));
            }
        }),
    )?;
    if json {
        println!("{report}");
        return Ok(());
    }
    let v = |x: &serde_json::Value| x.as_u64().unwrap_or(0);
    let f = &report["frames"];
    let e = &report["estimates"];
    println!(
        "pipeline: reports and process logs in {}",
        report["out_dir"].as_str().unwrap_or("")
    );
    println!(
        "\nframe accounting: published {}, received {}, dropped {}, estimated {}, rejected {}, missing in sequence {}",
        v(&f["published"]),
        v(&f["received"]),
        v(&f["dropped"]),
        v(&f["estimated"]),
        v(&f["rejected"]),
        v(&f["missing_in_sequence"])
    );
    println!(
        "estimates: published {}, received by the monitor {}, missing {}; LOW_ADHESION alerts raised: {}",
        v(&e["published"]),
        v(&e["received"]),
        v(&e["missing"]),
        v(&report["alerts_raised"])
    );
    match v(&e["smoothing_lag_frames"]) {
        0 => println!("smoothing: off (the filter's own estimates are classified)"),
        lag => println!(
            "smoothing over {lag} frames (in the estimator): {} estimates classified smoothed, {} not smoothed and not classified (the start, gaps, resets, a gain not yet steady); {} frames off the smoother's steady gain",
            v(&e["smoothed"]),
            v(&e["not_smoothed"]),
            v(&e["frames_off_gain"])
        ),
    }
    let liveness = report["liveness_events"].as_u64().unwrap_or(0);
    if liveness > 0 {
        println!(
            "liveness: {liveness} ESTIMATOR_STALE/SENSOR_STALE events (raised or cleared). Without SCHED_FIFO \
             on a shared VM, a process can be descheduled for longer than the 50 ms threshold"
        );
    }
    let j = &report["judgement"];
    let windows = v(&j["windows"]);
    if windows > 0 {
        println!(
            "judgement on the route: {windows} windows of 0.2 s, {} of {} wheelset-windows judged (the rest unknown: coasting, in curves, slow, not calibrated), {} flagged ({} estimates of another route), {} where the lateral and longitudinal evidence disagreed",
            v(&j["wheelsets_judged"]),
            4 * windows,
            v(&j["wheelsets_flagged"]),
            v(&j["estimates_other_route"]),
            v(&j["evidence_conflicts"])
        );
        if e["unassessable"].as_u64().unwrap_or(0) > 0 {
            println!(
                "the sensor set measures no yaw relative to the track (onboard): the lateral creepage is unobserved, and each wheelset is judged from its longitudinal force and creepage while it brakes or drives"
            );
        }
    } else if e["unassessable"].as_u64().unwrap_or(0) > 0 {
        println!(
            "adhesion not judged from {} estimates: their sensor set measures no yaw relative to the track (inertial, onboard), and no route is installed",
            v(&e["unassessable"])
        );
    }
    println!("\nlatency (µs)           count      p50      p90      p99    p99.9      max");
    for (tag, name) in [
        ("frame_hop", "gateway → estimator"),
        ("filter", "filter compute"),
        ("estimate_hop", "estimator → monitor"),
        ("end_to_end", "end to end"),
    ] {
        let l = &report["latency_us"][tag];
        println!(
            "{name:<20} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}",
            v(&l["count"]),
            v(&l["p50_us"]),
            v(&l["p90_us"]),
            v(&l["p99_us"]),
            v(&l["p999_us"]),
            v(&l["max_us"])
        );
    }
    let c = &report["cpu_s"];
    let r = &report["peak_rss_kib"];
    println!(
        "\nCPU: gateway {:.2} s, estimator {:.2} s, monitor {:.2} s; peak RSS {} / {} / {} KiB",
        c["sensor-gateway"].as_f64().unwrap_or(0.0),
        c["estimator"].as_f64().unwrap_or(0.0),
        c["adhesion-monitor"].as_f64().unwrap_or(0.0),
        v(&r["sensor-gateway"]),
        v(&r["estimator"]),
        v(&r["adhesion-monitor"])
    );
    let u = &report["uplink"];
    if !u.is_null() {
        println!(
            "fleet uplink: {} alert event(s) and {} segment summar(ies) received, {} message(s) sent, acknowledged by the map up to event {}, {} queued on disk; CPU {:.2} s",
            v(&u["alerts_received"]),
            v(&u["summaries_received"]),
            v(&u["messages_sent"]),
            v(&u["acked"]),
            v(&u["queued"]),
            u["cpu_s"].as_f64().unwrap_or(0.0)
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::alert_line;

    #[test]
    fn an_alert_line_names_the_wheelsets_their_bogie_judged() {
        let line = r#"{"alert":"LOW_ADHESION","state":"raised","id":1,"level":"low","category":"reportable","t_s":72.6,"position_m":1317.2,"span_start_m":1319.0,"span_end_m":1326.0,"wheelsets":["FF","FR"],"mu":0.06,"mu_low":0.06,"mu_high":0.06,"wheelset_sources":{"FF":"longitudinal","FR":"bogie","RF":"none","RR":"none"}}"#;
        assert_eq!(
            alert_line(line),
            "ALERT #1 LOW_ADHESION raised t 72.6 s level low (reportable) at 1317 m span \
             1319–1326 m wheelsets FF FR (FR from its bogie) μ 0.060 [0.060, 0.060]"
        );
        let own = line.replace(r#""FR":"bogie""#, r#""FR":"longitudinal""#);
        assert!(!alert_line(&own).contains("bogie"));
        let both = line.replace(r#""FF":"longitudinal""#, r#""FF":"bogie""#);
        assert!(alert_line(&both).contains("wheelsets FF FR (FF FR from their bogies) μ"));
    }
}
