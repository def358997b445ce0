//! `pipeline`: the main job. Starts the three processes pinned for 2 cores (gateway and
//! monitor on core 0, estimator on core 1), runs a scenario, prints the alerts as they arrive
//! and the latency and frame-accounting summary at the end, and stops all three cleanly.

use std::path::PathBuf;

use std::process::ExitCode;

use anyhow::Result;
use bench::launch::{PipelineOptions, run_pipeline};
use clap::Parser;

#[derive(Parser)]
#[command(
    name = "pipeline",
    version,
    about = "Run sensor-gateway → estimator → adhesion-monitor over iceoryx2 on a simulated or recorded run."
)]
struct Args {
    /// Scenario of the simulated vehicle: dry, wet, low, very-low, switching or a scenario file.
    #[arg(long, default_value = "switching")]
    scenario: String,
    /// Duration of the simulated run (s).
    #[arg(long, default_value_t = 40.0)]
    duration: f64,
    /// Replay this frames CSV instead of simulating (at `--pace`, default max), or run a route
    /// live: `route:demo`, `route:line` or `route:<file>` (the onboard sensors unless
    /// `--sensors`; `--duration` cuts it).
    #[arg(long)]
    source: Option<String>,
    /// Pace: realtime, max or a speed-up factor.
    #[arg(long)]
    pace: Option<String>,
    /// Sensor set of the simulated vehicle: full-state or inertial.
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

fn run(a: Args) -> Result<()> {
    let opts = PipelineOptions {
        scenario: a.scenario,
        duration: a.duration,
        source: a.source,
        pace: a.pace,
        rate: None,
        sensors: a.sensors,
        spin: a.spin,
        vehicle_id: a.vehicle_id,
        out_dir: a.out_dir,
        rss_warmup_s: None,
        route: a.route,
    };
    let json = a.json;
    let report = run_pipeline(
        &opts,
        Box::new(move |line| {
            if !json {
                println!("ALERT {line}");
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
    if e["unassessable"].as_u64().unwrap_or(0) > 0 {
        println!(
            "adhesion not judged from {} estimates: their sensor set measures no yaw relative to the track (inertial, onboard)",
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
    Ok(())
}
