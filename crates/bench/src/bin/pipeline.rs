//! `pipeline`: the main job. Starts the three processes pinned for 2 cores (gateway and
//! monitor on core 0, estimator on core 1), runs a scenario, prints the alerts as they arrive
//! and the latency and frame-accounting summary at the end, and stops all three cleanly.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Result, bail};
use bench::launch::{Proc, catch_termination, locate_binaries, read_summary, stop_requested};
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
    /// Replay this frames CSV instead of simulating (at `--pace`, default max).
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
    catch_termination();
    let dir = locate_binaries()?;
    let vehicle = a
        .vehicle_id
        .clone()
        .unwrap_or_else(|| format!("pipeline-{}", std::process::id()));
    let out = a
        .out_dir
        .clone()
        .unwrap_or_else(|| std::env::temp_dir().join(format!("pipeline-{}", std::process::id())));
    std::fs::create_dir_all(&out)?;
    let p = |f: &str| out.join(f).to_string_lossy().into_owned();
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let json = a.json;
    if !json {
        println!(
            "pipeline: vehicle `{vehicle}`, reports in {}",
            out.display()
        );
    }
    let mut monitor = Proc::spawn(
        &dir,
        "adhesion-monitor",
        &s(&[
            "run",
            "--vehicle-id",
            &vehicle,
            "--cpu",
            "0",
            "--exit-on-eos",
            "--alerts",
            &p("alerts.jsonl"),
            "--hist-log",
            &p("latency.hlog"),
            "--summary-json",
            &p("monitor.json"),
        ]),
        Some(Box::new(move |line| {
            if !json {
                println!("ALERT {line}");
            }
        })),
    )?;
    let mut est_args = s(&[
        "run",
        "--vehicle-id",
        &vehicle,
        "--cpu",
        "1",
        "--exit-on-eos",
        "--wait-subscribers",
        "1",
        "--summary-json",
        &p("estimator.json"),
    ]);
    if a.spin {
        est_args.push("--spin".into());
    }
    let mut estimator = Proc::spawn(&dir, "estimator", &est_args, None)?;
    let source = match &a.source {
        Some(f) => f.clone(),
        None => format!("sim:{}", a.scenario),
    };
    let mut gw_args = s(&[
        "run",
        "--vehicle-id",
        &vehicle,
        "--source",
        &source,
        "--cpu",
        "0",
        "--wait-subscribers",
        "1",
        "--summary-json",
        &p("gateway.json"),
    ]);
    if a.source.is_none() {
        gw_args.extend(s(&["--duration", &a.duration.to_string()]));
    }
    if let (Some(set), None) = (&a.sensors, &a.source) {
        gw_args.extend(s(&["--sensors", set]));
    }
    if let Some(pace) = &a.pace {
        gw_args.extend(s(&["--pace", pace]));
    }
    let mut gateway = Proc::spawn(&dir, "sensor-gateway", &gw_args, None)?;
    // Run until the gateway's source ends, or until we are asked to stop.
    let gw_code = loop {
        if stop_requested() {
            gateway.signal(libc::SIGINT);
        }
        if let Some(code) = gateway.try_exit() {
            break code;
        }
        for p in [&mut estimator, &mut monitor] {
            // A clean exit here is the end of stream overtaking the gateway's own exit.
            if let Some(code) = p.try_exit().filter(|c| *c != Some(0)) {
                gateway.signal(libc::SIGINT);
                let _ = gateway.stop(Duration::from_secs(5));
                bail!(
                    "{} exited early ({code:?}) while the gateway was running",
                    p.name
                );
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    // The end-of-stream frame lets the estimator and then the monitor finish on their own.
    let est_code = estimator.stop(Duration::from_secs(10));
    let mon_code = monitor.stop(Duration::from_secs(10));
    for (name, code) in [
        ("sensor-gateway", gw_code),
        ("estimator", est_code),
        ("adhesion-monitor", mon_code),
    ] {
        if code != Some(0) {
            bail!("{name} did not exit cleanly ({code:?}); see its messages above");
        }
    }
    let gw = read_summary(&out.join("gateway.json"))?;
    let est = read_summary(&out.join("estimator.json"))?;
    let mon = read_summary(&out.join("monitor.json"))?;
    let published = gw["published"].as_u64().unwrap_or(0);
    let received = est["frames_received"].as_u64().unwrap_or(0);
    let dropped = published.saturating_sub(received);
    let report = serde_json::json!({
        "frames": {
            "published": published,
            "received": received,
            "dropped": dropped,
            "estimated": est["frames_estimated"],
            "rejected": est["frames_rejected"],
            "missing_in_sequence": est["frames_missing"],
        },
        "estimates": { "published": est["estimates_published"], "received": mon["estimates_received"], "missing": mon["estimates_missing"] },
        "alerts_raised": mon["alerts_raised"],
        "latency_us": mon["latency"],
        "cpu_s": { "sensor-gateway": gw["cpu_s"], "estimator": est["cpu_s"], "adhesion-monitor": mon["cpu_s"] },
        "peak_rss_kib": { "sensor-gateway": gw["peak_rss_kib"], "estimator": est["peak_rss_kib"], "adhesion-monitor": mon["peak_rss_kib"] },
        "out_dir": out.display().to_string(),
    });
    if a.json {
        println!("{report}");
        return Ok(());
    }
    println!(
        "\nframe accounting: published {published}, received {received}, dropped {dropped}, estimated {}, rejected {}, missing in sequence {}",
        est["frames_estimated"], est["frames_rejected"], est["frames_missing"]
    );
    println!(
        "estimates: published {}, received by the monitor {}, missing {}; LOW_ADHESION alerts raised: {}",
        est["estimates_published"],
        mon["estimates_received"],
        mon["estimates_missing"],
        mon["alerts_raised"]
    );
    println!("\nlatency (µs)           count      p50      p90      p99    p99.9      max");
    for (tag, name) in [
        ("frame_hop", "gateway → estimator"),
        ("filter", "filter compute"),
        ("estimate_hop", "estimator → monitor"),
        ("end_to_end", "end to end"),
    ] {
        let l = &mon["latency"][tag];
        let v = |k: &str| l[k].as_u64().unwrap_or(0);
        println!(
            "{name:<20} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}",
            v("count"),
            v("p50_us"),
            v("p90_us"),
            v("p99_us"),
            v("p999_us"),
            v("max_us")
        );
    }
    println!(
        "\nCPU: gateway {:.2} s, estimator {:.2} s, monitor {:.2} s; peak RSS {} / {} / {} KiB",
        gw["cpu_s"].as_f64().unwrap_or(0.0),
        est["cpu_s"].as_f64().unwrap_or(0.0),
        mon["cpu_s"].as_f64().unwrap_or(0.0),
        gw["peak_rss_kib"],
        est["peak_rss_kib"],
        mon["peak_rss_kib"]
    );
    Ok(())
}
