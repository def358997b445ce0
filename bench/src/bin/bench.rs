//! `bench`: latency and throughput of the pipeline on this machine, side by side with the
//! alternatives, measured in one run. Every subcommand prints a table, or one JSON object with
//! `--json`; `--plot` writes an SVG percentile plot and `--hist-log` HdrHistogram logs.

use std::path::PathBuf;
use std::process::{Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use adhesion_monitor::{Monitor, MonitorSettings};
use anyhow::{Context, Result, anyhow, bail};
use bench::launch::{PipelineOptions, UplinkOptions, run_pipeline};
use bench::transport::{self, TRANSPORTS, histogram};
use clap::{Parser, Subcommand};
use estimator::{
    EstimatorStage, FilterDesign, KalmanFilter, SMOOTHING_LAG_FRAMES, StageSettings, Tuning,
};
use hdrhistogram::Histogram;
use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
use hdrhistogram::serialization::{Deserializer, Serializer, V2DeflateSerializer, V2Serializer};
use run_files::plot::{LinePlot, Series};
use runtime::os;
use serde_json::{Value, json};
use vehicle_model::route_simulation::{RouteRun, RouteSimulation};
use vehicle_model::sensors::Frame;
use vehicle_model::{NoiseSigmas, Route, Scenario, SensorSet, Simulation, VehicleParams};

#[derive(Parser)]
#[command(
    name = "bench",
    version,
    about = "Latency and throughput benchmarks of the pipeline on this machine."
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(clap::Args, Clone)]
struct Output {
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// Write an SVG percentile plot.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Write the histograms as an HdrHistogram interval log.
    #[arg(long)]
    hist_log: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Cmd {
    /// One hop publisher → subscriber in two pinned processes (core 0 → core 1), for iceoryx2
    /// (WaitSet and spin), a Unix socket, and a crossbeam channel between two pinned threads.
    Latency {
        /// Messages per second.
        #[arg(long, default_value_t = 1000.0)]
        rate: f64,
        /// Seconds per transport.
        #[arg(long, default_value_t = 10.0)]
        duration: f64,
        /// Message size (bytes, ≥ 8).
        #[arg(long, default_value_t = 256)]
        payload: usize,
        /// Only the spinning iceoryx2 subscriber (skip the others).
        #[arg(long)]
        spin: bool,
        #[command(flatten)]
        out: Output,
    },
    /// The three real processes at a frame rate: per-stage and end-to-end latency, frames lost,
    /// CPU and peak RSS per process.
    Pipeline {
        /// Frames per second.
        #[arg(long, default_value_t = 1000.0)]
        rate: f64,
        /// Seconds.
        #[arg(long, default_value_t = 60.0)]
        duration: f64,
        /// Estimator busy-polls.
        #[arg(long)]
        spin: bool,
        /// RSS growth is reported from this run time on (s; default 60, or half a shorter run).
        #[arg(long)]
        rss_warmup: Option<f64>,
        #[command(flatten)]
        out: Output,
    },
    /// Highest frame rate the pipeline sustains with zero loss: a file replayed at max pace,
    /// and a live source at stepped rates.
    Throughput {
        /// Frames in the replayed file.
        #[arg(long, default_value_t = 400_000)]
        frames: u64,
        /// Live rates to step through (Hz).
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "1000,2000,5000,10000,20000"
        )]
        live_rates: Vec<f64>,
        /// Seconds per live rate.
        #[arg(long, default_value_t = 10.0)]
        step_duration: f64,
        #[command(flatten)]
        out: Output,
    },
    /// Per-frame cost of the filter step for each sensor set, of the monitor's push (with the
    /// shipped smoother and without), and the simulator's speed.
    Filter {
        /// Seconds of simulated frames per sensor set.
        #[arg(long, default_value_t = 20.0)]
        seconds: f64,
        #[command(flatten)]
        out: Output,
    },
    /// The simulator's speed on a route, in multiples of real time, pinned to one core: with
    /// the frames thrown away, and with the frames written as CSV into a pipe that another
    /// thread (on the other core) drains.
    Simulator {
        /// Route preset (demo, line).
        #[arg(long, default_value = "line")]
        route: String,
        /// Runs per sensor set and mode (the report gives their median, min and max).
        #[arg(long, default_value_t = 3)]
        repeats: usize,
        /// Cut every run after this many simulated seconds (default: the whole route).
        #[arg(long)]
        duration: Option<f64>,
        #[command(flatten)]
        out: Output,
    },
    /// N simulated vehicles (the product's uplink session each, its own MQTT connection,
    /// the `demo` route's recorded alerts time-shifted) through `embedded-broker` into
    /// `adhesion-map`: alert-to-map latency, messages per second, loss; faults on request.
    Fleet {
        /// Simulated vehicles.
        #[arg(long, default_value_t = 10)]
        vehicles: usize,
        /// The preset route whose recorded run the vehicles play: `line` (10 minutes,
        /// 12 km) or `demo` (112 s).
        #[arg(long, default_value = "line")]
        route: String,
        /// Seconds over which the vehicles start and repeat their alert streams.
        #[arg(long, default_value_t = 60.0)]
        duration: f64,
        /// Cut every vehicle's link (a loopback proxy) at a third of the duration, this long (s).
        #[arg(long)]
        cut_link: Option<f64>,
        /// SIGKILL the broker at two thirds of the duration; restart it 1 s later.
        #[arg(long)]
        kill_broker: bool,
        /// The vehicles' re-send interval without acknowledgement (s).
        #[arg(long, default_value_t = 5.0)]
        resend_after: f64,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// The fleet uplink's cost to the pipeline: the same run through the three processes
    /// without and with `fleet-uplink` beside the monitor (core 0), alternately, the fleet's
    /// side (`embedded-broker` and `adhesion-map`, acknowledging) on this machine too;
    /// end-to-end latency of each run and the ratio of the medians of their p50s.
    UplinkCost {
        /// The source of every run (a route, so that there are alerts to send).
        #[arg(long, default_value = "route:demo")]
        source: String,
        /// Seconds of each run [default: the whole route].
        #[arg(long)]
        duration: Option<f64>,
        /// Pairs of runs (without, with).
        #[arg(long, default_value_t = 2)]
        pairs: usize,
        /// The gateway's pace (default real time; `max` for a quick check of the path, whose
        /// latencies are not the live ones).
        #[arg(long)]
        pace: Option<String>,
        #[command(flatten)]
        out: Output,
    },
    /// (internal) The subscriber process of `bench latency`.
    #[command(hide = true)]
    Peer {
        #[arg(long)]
        transport: String,
        #[arg(long)]
        name: String,
        #[arg(long)]
        payload: usize,
        #[arg(long)]
        hist_out: PathBuf,
    },
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bench: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Cmd::Latency {
            rate,
            duration,
            payload,
            spin,
            out,
        } => latency(rate, duration, payload, spin, &out),
        Cmd::Pipeline {
            rate,
            duration,
            spin,
            rss_warmup,
            out,
        } => pipeline(rate, duration, spin, rss_warmup, &out),
        Cmd::Throughput {
            frames,
            live_rates,
            step_duration,
            out,
        } => throughput(frames, &live_rates, step_duration, &out),
        Cmd::Filter { seconds, out } => filter(seconds, &out),
        Cmd::Simulator {
            route,
            repeats,
            duration,
            out,
        } => simulator(&route, repeats, duration, &out),
        Cmd::Fleet {
            vehicles,
            route,
            duration,
            cut_link,
            kill_broker,
            resend_after,
            json,
        } => fleet(
            &bench::fleet::FleetOptions {
                route,
                vehicles,
                duration_s: duration,
                cut_link_s: cut_link,
                kill_broker,
                resend_after_s: resend_after,
                drain_timeout_s: 120.0,
            },
            json,
        ),
        Cmd::UplinkCost {
            source,
            duration,
            pairs,
            pace,
            out,
        } => uplink_cost(&source, duration, pairs, pace, &out),
        Cmd::Peer {
            transport,
            name,
            payload,
            hist_out,
        } => peer(&transport, &name, payload, &hist_out),
    }
}

fn fleet(o: &bench::fleet::FleetOptions, json_out: bool) -> Result<()> {
    let scratch = bench::fleet::scratch_dir()?;
    let r = bench::fleet::run_fleet(o, &bench::fleet::sibling_dir()?, scratch.path())?;
    if json_out {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!(
            "fleet: {} vehicles, {} alert events sent, {} in the map ({} re-sends de-duplicated), {} dropped by full queues; {}",
            r.vehicles,
            r.alerts_sent,
            r.alerts_received_unique,
            r.alerts_duplicates,
            r.alerts_dropped,
            if r.drained {
                "every queue drained"
            } else {
                "NOT every queue drained"
            }
        );
        println!(
            "segment summaries: {} sent, {} in the map ({} re-sends de-duplicated), {} dropped by full queues",
            r.summaries_sent, r.summaries_received, r.summaries_duplicates, r.summaries_dropped
        );
        println!(
            "alert → map: p50 {:.0} ms, p99 {:.0} ms, max {:.0} ms; {:.1} messages/s over {:.1} s",
            r.p50_ms, r.p99_ms, r.max_ms, r.msgs_per_s, r.elapsed_s
        );
        let minutes: Vec<String> = r
            .p99_ms_by_minute
            .iter()
            .map(|x| format!("{x:.0}"))
            .collect();
        println!(
            "alert → map p99 by minute of the run (ms): {}",
            minutes.join(" ")
        );
        for f in &r.faults {
            println!("fault: {f}");
        }
    }
    Ok(())
}

/// The monitor's work per estimate over `records`, each push timed (ns).
fn time_monitor(m: &mut Monitor, records: &[shm_types::ForceEstimate]) -> Histogram<u64> {
    let mut h = histogram();
    for r in records {
        let t = Instant::now();
        std::hint::black_box(m.push_estimate(r));
        h.saturating_record(t.elapsed().as_nanos() as u64);
    }
    h
}

/// Median, p99 and largest of per-step times recorded in ns, as µs.
fn step_times(h: &Histogram<u64>) -> Value {
    json!({
        "median_us": us(h.value_at_quantile(0.5)),
        "mean_us": h.mean() / 1000.0,
        "p99_us": us(h.value_at_quantile(0.99)),
        "max_us": us(h.max()),
    })
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1000.0
}

fn percentiles_us(h: &Histogram<u64>) -> Value {
    json!({
        "p50_us": us(h.value_at_quantile(0.5)),
        "p90_us": us(h.value_at_quantile(0.9)),
        "p99_us": us(h.value_at_quantile(0.99)),
        "p999_us": us(h.value_at_quantile(0.999)),
        "max_us": us(h.max()),
    })
}

/// Percentile plot: x = −log10(1 − q) ("nines"), y = log10 latency (µs).
fn plot(path: &std::path::Path, title: &str, hists: &[(String, &Histogram<u64>)]) -> Result<()> {
    let series = hists
        .iter()
        .map(|(name, h)| Series {
            label: name.clone(),
            points: (0..=40)
                .map(|k| {
                    let nines = k as f64 * 0.1;
                    let q = 1.0 - 10f64.powf(-nines);
                    (nines, us(h.value_at_quantile(q)).max(0.001).log10())
                })
                .collect(),
            light: false,
        })
        .collect();
    LinePlot {
        title: title.into(),
        x_label: "percentile, nines (1 = 90 %, 2 = 99 %, 3 = 99.9 %)".into(),
        y_label: "log10 latency (µs)".into(),
        series,
    }
    .write_svg(path)
    .map_err(|e| anyhow!(e))
}

fn hist_log(path: &std::path::Path, hists: &[(String, &Histogram<u64>)]) -> Result<()> {
    let mut f = std::fs::File::create(path)
        .with_context(|| format!("{}: cannot create", path.display()))?;
    let mut ser = V2DeflateSerializer::new();
    let now = std::time::SystemTime::now();
    let mut w = IntervalLogWriterBuilder::new()
        .with_base_time(now)
        .with_start_time(now)
        .begin_log_with(&mut f, &mut ser)?;
    for (name, h) in hists {
        w.write_histogram(h, Duration::ZERO, Duration::from_secs(1), Tag::new(name))
            .map_err(|e| anyhow!("{e:?}"))?;
    }
    Ok(())
}

fn finish(
    out: &Output,
    title: &str,
    report: &Value,
    hists: &[(String, &Histogram<u64>)],
    table: impl FnOnce(),
) -> Result<()> {
    if let Some(p) = &out.plot {
        plot(p, title, hists)?;
    }
    if let Some(p) = &out.hist_log {
        hist_log(p, hists)?;
    }
    if out.json {
        println!("{report}");
    } else {
        table();
    }
    Ok(())
}

fn latency(rate: f64, duration: f64, payload: usize, spin_only: bool, out: &Output) -> Result<()> {
    if payload < 8 {
        bail!("--payload: at least 8 bytes (the time stamp)");
    }
    if !(rate > 0.0 && duration > 0.0) {
        bail!("--rate and --duration must be > 0");
    }
    let exe = std::env::current_exe()?;
    // Scratch for the peers' histograms and the Unix socket, removed at the end.
    let scratch = tempfile::Builder::new()
        .prefix("bench-latency-")
        .tempdir()
        .context("a scratch directory")?;
    let dir = scratch.path();
    let mut report = serde_json::Map::new();
    let mut hists: Vec<(String, Histogram<u64>)> = Vec::new();
    let transports: Vec<&str> = if spin_only {
        vec!["iceoryx2-spin"]
    } else {
        TRANSPORTS.to_vec()
    };
    for t in transports {
        let cpu0 = os::process_cpu_us();
        let (sent, received, peer_cpu_us, hist) = if t == "crossbeam" {
            let (s, r, h) = transport::crossbeam_hop(payload, rate, duration)?;
            (s, r, 0, h)
        } else {
            let _ = os::pin_to_cpu(0);
            let name = format!("bench/{}/{t}", std::process::id());
            let hist_out = dir.join(format!("{t}.hist"));
            let sock = dir.join("uds.sock");
            let listener = if t == "uds" {
                let _ = std::fs::remove_file(&sock);
                Some(std::os::unix::net::UnixListener::bind(&sock)?)
            } else {
                None
            };
            let peer_name = if t == "uds" {
                sock.to_string_lossy().into_owned()
            } else {
                name.clone()
            };
            let child = Command::new(&exe)
                .args([
                    "peer",
                    "--transport",
                    t,
                    "--name",
                    &peer_name,
                    "--payload",
                    &payload.to_string(),
                    "--hist-out",
                ])
                .arg(&hist_out)
                .stdout(Stdio::piped())
                .spawn()
                .context("starting the peer")?;
            let sent = match listener {
                Some(l) => transport::uds_publish(l, payload, rate, duration)?,
                None => transport::iceoryx2_publish(
                    &name,
                    payload,
                    rate,
                    duration,
                    t == "iceoryx2-waitset",
                )?,
            };
            let o = child.wait_with_output()?;
            if !o.status.success() {
                bail!("{t} peer failed");
            }
            let v: Value = serde_json::from_slice(&o.stdout).context("peer report")?;
            let mut f = std::fs::File::open(&hist_out)?;
            let h: Histogram<u64> = Deserializer::new()
                .deserialize(&mut f)
                .map_err(|e| anyhow!("{e:?}"))?;
            (
                sent,
                v["received"].as_u64().unwrap_or(0),
                v["cpu_us"].as_u64().unwrap_or(0),
                h,
            )
        };
        let cpu_us = os::process_cpu_us() - cpu0 + peer_cpu_us;
        let mut r = percentiles_us(&hist);
        r["cpu_us_per_msg"] = json!(cpu_us as f64 / sent.max(1) as f64);
        r["lost"] = json!(sent - received.min(sent));
        r["sent"] = json!(sent);
        report.insert(t.to_string(), r);
        hists.push((t.to_string(), hist));
    }
    let report = Value::Object(report);
    let refs: Vec<(String, &Histogram<u64>)> = hists.iter().map(|(n, h)| (n.clone(), h)).collect();
    finish(
        out,
        &format!("One hop, {payload} B at {rate} Hz, core 0 → core 1"),
        &report,
        &refs,
        || {
            println!(
                "one hop, {payload} B at {rate} Hz for {duration} s per transport, core 0 → core 1 (µs)"
            );
            println!(
                "{:<18} {:>8} {:>8} {:>8} {:>9} {:>9} {:>10} {:>6}",
                "transport", "p50", "p90", "p99", "p99.9", "max", "CPU/msg", "lost"
            );
            for (name, _) in &refs {
                let r = &report[name];
                let f = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
                println!(
                    "{name:<18} {:>8.1} {:>8.1} {:>8.1} {:>9.1} {:>9.1} {:>10.2} {:>6}",
                    f("p50_us"),
                    f("p90_us"),
                    f("p99_us"),
                    f("p999_us"),
                    f("max_us"),
                    f("cpu_us_per_msg"),
                    r["lost"]
                );
            }
        },
    )
}

fn peer(t: &str, name: &str, payload: usize, hist_out: &std::path::Path) -> Result<()> {
    let _ = os::pin_to_cpu(1);
    let mut hist = histogram();
    let received = match t {
        "iceoryx2-waitset" => transport::iceoryx2_receive(name, false, &mut hist)?,
        "iceoryx2-spin" => transport::iceoryx2_receive(name, true, &mut hist)?,
        "uds" => transport::uds_receive(name, payload, &mut hist)?,
        other => bail!("unknown transport {other}"),
    };
    let mut buf = Vec::new();
    V2Serializer::new()
        .serialize(&hist, &mut buf)
        .map_err(|e| anyhow!("{e:?}"))?;
    std::fs::write(hist_out, buf)?;
    println!(
        "{}",
        json!({ "received": received, "cpu_us": os::process_cpu_us() })
    );
    Ok(())
}

fn uplink_cost(
    source: &str,
    duration: Option<f64>,
    pairs: usize,
    pace: Option<String>,
    out: &Output,
) -> Result<()> {
    if pairs == 0 {
        bail!("--pairs: at least 1");
    }
    let scratch = bench::fleet::scratch_dir()?;
    let side =
        bench::fleet::FleetSide::start(&bench::fleet::sibling_dir()?, scratch.path(), "bench")?;
    let mut runs = Vec::new();
    for pair in 0..pairs {
        for with in [false, true] {
            let name = format!(
                "uplink-cost-{}-{pair}-{}",
                std::process::id(),
                u8::from(with)
            );
            let opts = PipelineOptions {
                duration,
                source: Some(source.to_owned()),
                vehicle_id: Some(name.clone()),
                pace: pace.clone(),
                out_dir: Some(scratch.path().join(&name)),
                uplink: with.then(|| UplinkOptions {
                    broker: side.broker_addr.clone(),
                    fleet: "bench".into(),
                    route_id: None,
                }),
                ..PipelineOptions::default()
            };
            let r = run_pipeline(&opts, Box::new(|_| {}))?;
            let e2e = &r["latency_us"]["end_to_end"];
            let lost = r["frames"]["dropped"].as_u64().unwrap_or(0)
                + r["estimates"]["missing"].as_u64().unwrap_or(0);
            runs.push(json!({
                "uplink": with,
                "vehicle": name,
                "p50_us": e2e["p50_us"],
                "p99_us": e2e["p99_us"],
                "p999_us": e2e["p999_us"],
                "lost": lost,
                "alerts_raised": r["alerts_raised"],
                "uplink_alerts_received": r["uplink"]["alerts_received"],
                "uplink_summaries_received": r["uplink"]["summaries_received"],
                "uplink_messages_sent": r["uplink"]["messages_sent"],
                "uplink_acked": r["uplink"]["acked"],
                "uplink_cpu_s": r["cpu_s"]["fleet-uplink"],
            }));
        }
    }
    let median_of = |with: bool, key: &str| {
        let mut v: Vec<f64> = runs
            .iter()
            .filter(|r| r["uplink"] == with)
            .filter_map(|r| r[key].as_f64())
            .collect();
        v.sort_by(f64::total_cmp);
        match v.len() {
            0 => f64::NAN,
            n if n % 2 == 1 => v[n / 2],
            n => (v[n / 2 - 1] + v[n / 2]) / 2.0,
        }
    };
    let (without, with) = (median_of(false, "p50_us"), median_of(true, "p50_us"));
    // The map stores what the uplinks sent (up to 10 s after the last run).
    let sent = |key: &str| -> u64 { runs.iter().filter_map(|r| r[key].as_u64()).sum() };
    let (alerts, summaries) = (
        sent("uplink_alerts_received"),
        sent("uplink_summaries_received"),
    );
    let stats = || bench::fleet::http_get_json(&side.http, "/api/stats");
    let waited = std::time::Instant::now();
    while stats().is_some_and(|v| {
        v["stored"].as_u64() < Some(alerts) || v["summaries"].as_u64() < Some(summaries)
    }) && waited.elapsed().as_secs() < 10
    {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let stored = stats().and_then(|v| v["stored"].as_u64());
    let report = json!({
        "source": source,
        "pairs": pairs,
        "runs": runs,
        "p50_us_without": without,
        "p50_us_with": with,
        "p50_ratio": with / without,
        "p99_us_without": median_of(false, "p99_us"),
        "p99_us_with": median_of(true, "p99_us"),
        "map_stored": stored,
        "map_summaries": stats().and_then(|v| v["summaries"].as_u64()),
    });
    finish(out, "uplink cost", &report, &[], || {
        println!("the pipeline on {source}, {pairs} pair(s) of runs without and with fleet-uplink");
        println!(
            "  run  uplink  e2e p50 µs  p99 µs  p99.9 µs  lost  alerts  uplink: alerts summaries sent acked  CPU s"
        );
        let cell = |v: &Value| match v {
            Value::Null => "-".to_owned(),
            Value::Number(n) if n.is_f64() => format!("{:.2}", n.as_f64().unwrap_or(0.0)),
            v => v.to_string(),
        };
        for (i, r) in runs.iter().enumerate() {
            println!(
                "  {i:>3}  {:<6}  {:>10}  {:>6}  {:>8}  {:>4}  {:>6}  {:>14} {:>9} {:>4} {:>5}  {}",
                if r["uplink"] == true { "with" } else { "none" },
                cell(&r["p50_us"]),
                cell(&r["p99_us"]),
                cell(&r["p999_us"]),
                cell(&r["lost"]),
                cell(&r["alerts_raised"]),
                cell(&r["uplink_alerts_received"]),
                cell(&r["uplink_summaries_received"]),
                cell(&r["uplink_messages_sent"]),
                cell(&r["uplink_acked"]),
                cell(&r["uplink_cpu_s"])
            );
        }
        println!(
            "  end-to-end p50, medians: {without:.0} µs without, {with:.0} µs with: ratio {:.3}; the map stored {} alert event(s)",
            with / without,
            stored.map_or("?".into(), |n| n.to_string())
        );
    })
}

fn pipeline_report(
    rate: f64,
    duration: f64,
    spin: bool,
    source: Option<String>,
    rss_warmup_s: Option<f64>,
) -> Result<Value> {
    let opts = PipelineOptions {
        scenario: "dry".into(),
        duration: Some(duration),
        source,
        pace: None,
        rate: Some(rate),
        sensors: None,
        spin,
        vehicle_id: None,
        out_dir: None,
        rss_warmup_s,
        route: None,
        uplink: None,
    };
    run_pipeline(&opts, Box::new(|_| {}))
}

fn pipeline(
    rate: f64,
    duration: f64,
    spin: bool,
    rss_warmup: Option<f64>,
    out: &Output,
) -> Result<()> {
    let r = pipeline_report(rate, duration, spin, None, rss_warmup)?;
    let mut report = serde_json::Map::new();
    for tag in ["frame_hop", "filter", "estimate_hop", "end_to_end"] {
        let l = &r["latency_us"][tag];
        let g = |k: &str| l[k].as_f64().unwrap_or(f64::NAN);
        report.insert(tag.into(), json!({"p50_us": g("p50_us"), "p90_us": g("p90_us"), "p99_us": g("p99_us"), "p999_us": g("p999_us"), "max_us": g("max_us")}));
    }
    let lost = r["frames"]["dropped"].as_u64().unwrap_or(0)
        + r["estimates"]["missing"].as_u64().unwrap_or(0);
    report.insert("lost".into(), json!(lost));
    let mut cpu = serde_json::Map::new();
    let mut rss = serde_json::Map::new();
    for p in ["sensor-gateway", "estimator", "adhesion-monitor"] {
        cpu.insert(
            p.into(),
            json!(r["cpu_s"][p].as_f64().unwrap_or(0.0) / duration * 100.0),
        );
        rss.insert(
            p.into(),
            json!(r["peak_rss_kib"][p].as_f64().unwrap_or(0.0) / 1024.0),
        );
    }
    report.insert("cpu_percent".into(), Value::Object(cpu));
    report.insert("peak_rss_mib".into(), Value::Object(rss));
    report.insert("rss_kib".into(), r["rss_kib"].clone());
    report.insert("out_dir".into(), r["out_dir"].clone());
    let report = Value::Object(report);
    finish(out, "pipeline stages", &report, &[], || {
        println!(
            "pipeline, {rate} Hz for {duration} s{} (µs)",
            if spin { ", estimator spinning" } else { "" }
        );
        for tag in ["frame_hop", "filter", "estimate_hop", "end_to_end"] {
            let l = &report[tag];
            println!(
                "  {tag:<13} p50 {:>8} p90 {:>8} p99 {:>8} p99.9 {:>8} max {:>8}",
                l["p50_us"], l["p90_us"], l["p99_us"], l["p999_us"], l["max_us"]
            );
        }
        println!(
            "  lost {}; CPU % {}; peak RSS MiB {}",
            report["lost"], report["cpu_percent"], report["peak_rss_mib"]
        );
        for p in ["sensor-gateway", "estimator", "adhesion-monitor"] {
            let r = &report["rss_kib"][p];
            println!(
                "  RSS {p:<16} {} KiB at {} s, max {} KiB after, growth {} KiB",
                r["at_warmup_kib"], r["warmup_s"], r["max_after_warmup_kib"], r["growth_kib"]
            );
        }
    })
}

fn throughput(frames: u64, live_rates: &[f64], step_duration: f64, out: &Output) -> Result<()> {
    // Replay: a frames file at max pace (backpressure, so nothing can be lost).
    let scratch = tempfile::Builder::new()
        .prefix("bench-throughput-")
        .tempdir()
        .context("a scratch directory")?;
    let file = scratch.path().join("frames.csv");
    let params = VehicleParams::ward2011();
    let mut scenario = Scenario::preset("dry")?;
    let duration = frames as f64 / scenario.rate;
    scenario.duration = duration;
    let mut w = run_files::FrameWriter::new(
        std::io::BufWriter::new(std::fs::File::create(&file)?),
        scenario.sensors.set,
    )?;
    for s in Simulation::new(&params, &scenario, duration - 1.0 / scenario.rate)? {
        w.write(&s.frame())?;
    }
    w.finish()?;
    let r = pipeline_report(
        1000.0,
        0.0,
        false,
        Some(file.to_string_lossy().into_owned()),
        None,
    )?;
    let received = r["frames"]["received"].as_u64().unwrap_or(0);
    let replay_lost = r["frames"]["dropped"].as_u64().unwrap_or(0)
        + r["estimates"]["missing"].as_u64().unwrap_or(0);
    let wall = r["wall_s"].as_f64().unwrap_or(f64::NAN);
    let replay_fps = received as f64 / wall;
    drop(scratch);
    // Live: the simulator in real time at each rate; zero loss = nothing dropped or missing.
    let mut live = Vec::new();
    let mut best = 0.0f64;
    for &rate in live_rates {
        let r = pipeline_report(rate, step_duration, false, None, None)?;
        let lost = r["frames"]["dropped"].as_u64().unwrap_or(0)
            + r["frames"]["missing_in_sequence"].as_u64().unwrap_or(0)
            + r["estimates"]["missing"].as_u64().unwrap_or(0);
        let published = r["frames"]["published"].as_u64().unwrap_or(0);
        if lost == 0 && published > 0 {
            best = best.max(rate);
        }
        live.push(
            json!({"rate_hz": rate, "published": published, "lost": lost, "zero_loss": lost == 0}),
        );
    }
    let report = json!({
        "replay_frames_per_s": replay_fps,
        "replay_frames": received,
        "replay_lost": replay_lost,
        "replay_wall_s": wall,
        "live": live,
        "live_max_zero_loss_hz": best,
    });
    finish(out, "throughput", &report, &[], || {
        println!(
            "replay at max pace: {received} frames in {wall:.2} s = {replay_fps:.0} frames/s, lost {replay_lost} (includes process start-up)"
        );
        for l in report["live"].as_array().into_iter().flatten() {
            println!(
                "live {:>7} Hz for {step_duration} s: published {}, lost {}",
                l["rate_hz"], l["published"], l["lost"]
            );
        }
        println!("highest live rate with zero loss: {best} Hz");
    })
}

fn filter(seconds: f64, out: &Output) -> Result<()> {
    let params = VehicleParams::ward2011();
    // Each row's per-step times (ns), and the filter steps' offline frame rates; the report
    // is made from them at the end.
    let mut hists: Vec<(String, Histogram<u64>)> = Vec::new();
    let mut offline_fps = Vec::new();
    let mut sim_x = Vec::new();
    // The onboard set needs a route, and its filter is the inertial one (the same 14
    // lateral channels); `bench simulator` times its simulation.
    for set in [SensorSet::FullState, SensorSet::Inertial] {
        let mut scenario = Scenario::switching();
        scenario.sensors.set = set;
        let t0 = Instant::now();
        let frames: Vec<Frame> = Simulation::new(&params, &scenario, seconds)?
            .map(|s| s.frame())
            .collect();
        sim_x.push(seconds / t0.elapsed().as_secs_f64());
        let design = FilterDesign::new(
            &params,
            &Tuning::for_sensors(set),
            set,
            &NoiseSigmas::default(),
            1e-3,
        );
        let mut f = KalmanFilter::new(&design);
        let mut h = histogram();
        let start = Instant::now();
        for fr in &frames {
            let t = Instant::now();
            std::hint::black_box(f.step(fr));
            h.saturating_record(t.elapsed().as_nanos() as u64);
        }
        offline_fps.push((
            set.name(),
            frames.len() as f64 / start.elapsed().as_secs_f64(),
        ));
        hists.push((set.name().to_string(), h));
        // The same steps with what the pipeline does between frames: the core sleeping a
        // millisecond (as on the WaitSet), or the caches overwritten (a 16 MiB sweep) with the
        // core kept busy. Which of the two makes the pipeline's compute slower than this
        // tight loop (docs/performance.md).
        let mut sweep = vec![0u64; 2 << 20];
        for mode in [
            "sleep-1ms",
            "sleep-1ms-warm",
            "sleep-1ms-spin-200us",
            "sleep-1ms-spin-200us-warm",
            "sleep-1ms-dummy-step",
            "cache-sweep",
        ] {
            let mut f = KalmanFilter::new(&design);
            let mut dummy = KalmanFilter::new(&design);
            let mut h = histogram();
            for (k, fr) in frames.iter().enumerate().take(5000) {
                if mode.starts_with("sleep-1ms") {
                    std::thread::sleep(std::time::Duration::from_millis(1));
                    if mode.contains("spin") {
                        let t = Instant::now();
                        while t.elapsed() < std::time::Duration::from_micros(200) {
                            std::hint::spin_loop();
                        }
                    }
                    if mode.ends_with("warm") {
                        std::hint::black_box(f.warm());
                    }
                    if mode.ends_with("dummy-step") {
                        std::hint::black_box(dummy.step(fr));
                    }
                } else {
                    for v in sweep.iter_mut() {
                        *v = v.wrapping_add(k as u64);
                    }
                    std::hint::black_box(&sweep);
                }
                let t = Instant::now();
                std::hint::black_box(f.step(fr));
                h.saturating_record(t.elapsed().as_nanos() as u64);
            }
            let name = format!("{}-{mode}", set.name());
            hists.push((name, h));
        }
        if set == SensorSet::FullState {
            // The estimator's whole work per frame (filter, smoother, wire record), and the
            // monitor's per record, with the shipped smoother and without.
            for lag in [SMOOTHING_LAG_FRAMES, 0] {
                let mut stage = EstimatorStage::new(StageSettings {
                    smoothing_lag: lag,
                    ..StageSettings::shipped()
                });
                let mut h = histogram();
                let mut records = Vec::with_capacity(frames.len());
                for fr in &frames {
                    let t = Instant::now();
                    let r = std::hint::black_box(stage.estimate(fr, set)?);
                    h.saturating_record(t.elapsed().as_nanos() as u64);
                    records.push(r);
                }
                let name = format!("estimator-lag-{lag}");
                hists.push((name, h));
                let mut m = Monitor::new(&params, 1e3, MonitorSettings::shipped());
                let h = time_monitor(&mut m, &records);
                let name = format!("monitor-lag-{lag}");
                hists.push((name, h));
            }
        }
    }
    // The onboard set on the `demo` route: the first 60 s run out of the station, through the
    // transition and into the curve. The estimator's work per frame with the route installed
    // (its curving inputs, bump stops, the odometry's correction) and without.
    let run = RouteRun {
        sensors: SensorSet::Onboard,
        duration: Some(60.0),
        ..RouteRun::standard(Route::preset("demo")?)
    };
    let frames: Vec<Frame> = RouteSimulation::new(&params, &run)?
        .map(|s| s.frame())
        .collect();
    for route in [Some(Route::preset("demo")?), None] {
        let name = if route.is_some() {
            "onboard-route"
        } else {
            "onboard-no-route"
        };
        let mut stage = EstimatorStage::new(StageSettings {
            route,
            ..StageSettings::shipped()
        });
        let mut h = histogram();
        for fr in &frames {
            let t = Instant::now();
            std::hint::black_box(stage.estimate(fr, SensorSet::Onboard)?);
            h.saturating_record(t.elapsed().as_nanos() as u64);
        }
        let name = format!("estimator-{name}");
        hists.push((name, h));
    }
    // The main job: all of `demo` with the onboard set (the braking onto the leaf patch
    // included), the estimator's work per frame and the route monitor's per record (the
    // longitudinal evidence, the curvature under the vehicle, the fusion, the alerts) side by
    // side. And the first 300 s of `line`, where the motored axles brake at a held level and
    // the monitor learns their radius against the creep law (`law_calibration`). The same
    // 300 s of `line` with the full-state set and the longitudinal channels: there the curve
    // samples are scored against the curves the observed curving creepages shift.
    for (preset, duration, sensors) in [
        ("demo", None, SensorSet::Onboard),
        ("line", Some(300.0), SensorSet::Onboard),
        ("line", Some(300.0), SensorSet::FullStateOnboard),
    ] {
        let route = Route::preset(preset)?;
        let run = RouteRun {
            sensors,
            duration,
            ..RouteRun::standard(route.clone())
        };
        let mut stage = EstimatorStage::new(StageSettings {
            route: Some(route.clone()),
            ..StageSettings::shipped()
        });
        let mut h = histogram();
        let mut records = Vec::new();
        for s in RouteSimulation::new(&params, &run)? {
            let fr = s.frame();
            let t = Instant::now();
            let r = std::hint::black_box(stage.estimate(&fr, sensors)?);
            h.saturating_record(t.elapsed().as_nanos() as u64);
            records.push(r);
        }
        let set = sensors.name();
        let name = format!("estimator-{set}-{preset}-run");
        hists.push((name, h));
        let law = route.creep_law();
        let monitor =
            || Monitor::on_route(&params, 1e3, MonitorSettings::shipped(), route.clone(), law);
        let mut m = monitor();
        let h = time_monitor(&mut m, &records);
        let name = format!("monitor-{set}-{preset}-route");
        hists.push((name, h));
        // On `line`, the same records again with the offsets this pass learnt carried in,
        // as on a vehicle whose calibration state is kept from run to run: the motored axles
        // are judged from the first window, and the wheels and bogie-partner checks of the
        // carried offsets run on every record.
        if preset == "line" {
            let mut m = monitor().with_carried_offsets(&m.law_offsets(), &m.law_wheels());
            let h = time_monitor(&mut m, &records);
            let name = format!("monitor-{set}-{preset}-route-carried");
            hists.push((name, h));
        }
    }
    // The onboard set's longitudinal part alone, on the same frames: the radius calibration
    // and the longitudinal estimation (four axle filters, the speed filter, the gain fit),
    // which the stage runs inside `estimator-onboard-*`.
    {
        use estimator::calibration::{CalibrationSettings, RadiusCalibration};
        use estimator::longitudinal::{LongitudinalEstimator, LongitudinalSettings};
        let mut calibration = RadiusCalibration::new(CalibrationSettings::default());
        let mut longitudinal = LongitudinalEstimator::new(&params, LongitudinalSettings::default());
        let mut h = histogram();
        for fr in &frames {
            let t = Instant::now();
            calibration.update(fr);
            let ratios = vehicle_model::Wheelset::ALL.map(|w| calibration.ratio(w));
            std::hint::black_box(longitudinal.update(fr, &ratios, Some(0.0)));
            h.saturating_record(t.elapsed().as_nanos() as u64);
        }
        let name = "estimator-onboard-longitudinal".to_string();
        hists.push((name, h));
    }
    let mut report: serde_json::Map<String, Value> = hists
        .iter()
        .map(|(name, h)| (name.clone(), step_times(h)))
        .collect();
    for (name, fps) in offline_fps {
        report[name]["offline_frames_per_s"] = json!(fps);
    }
    sim_x.sort_by(f64::total_cmp);
    report.insert("simulator_x_realtime".into(), json!(sim_x[sim_x.len() / 2]));
    let report = Value::Object(report);
    let refs: Vec<(String, &Histogram<u64>)> = hists.iter().map(|(n, h)| (n.clone(), h)).collect();
    finish(out, "filter step", &report, &refs, || {
        for (name, _) in &refs {
            let r = &report[name];
            let what = if name.starts_with("monitor") {
                "monitor push"
            } else if name.starts_with("estimator") {
                "estimator frame"
            } else {
                "filter step"
            };
            print!(
                "{what} {name:>36}: median {:.2} µs, mean {:.2} µs, p99 {:.2} µs, max {:.1} µs",
                r["median_us"].as_f64().unwrap_or(0.0),
                r["mean_us"].as_f64().unwrap_or(0.0),
                r["p99_us"].as_f64().unwrap_or(0.0),
                r["max_us"].as_f64().unwrap_or(0.0),
            );
            match r["offline_frames_per_s"].as_f64() {
                Some(fps) => println!(", offline {fps:.0} frames/s"),
                None => println!(),
            }
        }
        println!(
            "simulator: {:.0}× real time (switching, 1 kHz frames, RK4 0.25 ms)",
            report["simulator_x_realtime"].as_f64().unwrap_or(0.0)
        );
    })
}

/// Simulated seconds per wall second of one route run, its frames thrown away or written as
/// CSV into a pipe drained by another thread.
fn simulator_run(params: &VehicleParams, run: &RouteRun, to_pipe: bool) -> Result<(f64, u64)> {
    let sim = RouteSimulation::new(params, run)?;
    let start = Instant::now();
    let mut n = 0u64;
    let mut last_t = 0.0;
    if to_pipe {
        let (reader, writer) = std::io::pipe()?;
        let drain = std::thread::spawn(move || {
            if let Err(e) = os::pin_to_cpu(1) {
                eprintln!("bench: not pinned ({e})");
            }
            let mut reader = reader;
            std::io::copy(&mut reader, &mut std::io::sink())
        });
        let mut w = run_files::FrameWriter::new(std::io::BufWriter::new(writer), run.sensors)?;
        for s in sim {
            w.write(&s.frame())?;
            last_t = s.t;
            n += 1;
        }
        // Closing the writer ends the reader's copy.
        drop(w.finish()?);
        drain
            .join()
            .map_err(|_| anyhow!("the pipe's reader panicked"))??;
    } else {
        for s in sim {
            std::hint::black_box(s.frame());
            last_t = s.t;
            n += 1;
        }
    }
    Ok((last_t / start.elapsed().as_secs_f64(), n))
}

fn simulator(route: &str, repeats: usize, duration: Option<f64>, out: &Output) -> Result<()> {
    if repeats == 0 {
        bail!("--repeats: at least 1");
    }
    if let Err(e) = os::pin_to_cpu(0) {
        eprintln!("bench: not pinned ({e}); the speeds are of an unpinned thread");
    }
    let params = VehicleParams::ward2011();
    let route = Route::preset(route).context("--route")?;
    let mut report = serde_json::Map::new();
    report.insert("route".into(), json!(route.id()));
    let mut rows = Vec::new();
    for set in SensorSet::ALL {
        let run = RouteRun {
            sensors: set,
            duration,
            ..RouteRun::standard(route.clone())
        };
        for (mode, to_pipe) in [("nothing_written", false), ("csv_to_pipe", true)] {
            let mut speeds = Vec::with_capacity(repeats);
            let mut frames = 0;
            for _ in 0..repeats {
                let (x, n) = simulator_run(&params, &run, to_pipe)?;
                speeds.push(x);
                frames = n;
            }
            speeds.sort_by(f64::total_cmp);
            let median = speeds[speeds.len() / 2];
            let entry = json!({
                "frames": frames,
                "median_x_realtime": median,
                "min_x_realtime": speeds[0],
                "max_x_realtime": speeds[speeds.len() - 1],
                "runs": repeats,
            });
            rows.push((set.name(), mode, entry.clone()));
            report.insert(format!("{}/{mode}", set.name()), entry);
        }
    }
    let report = Value::Object(report);
    finish(out, "simulator", &report, &[], || {
        println!(
            "simulator on route `{}` (1 kHz frames, RK4 0.25 ms, 0.5 ms above 10 m/s, {repeats} runs each), × real time:",
            route.id()
        );
        for (set, mode, e) in &rows {
            println!(
                "  {set:>10} {mode:<16} median {:6.1}  min {:6.1}  max {:6.1}  ({} frames)",
                e["median_x_realtime"].as_f64().unwrap_or(0.0),
                e["min_x_realtime"].as_f64().unwrap_or(0.0),
                e["max_x_realtime"].as_f64().unwrap_or(0.0),
                e["frames"],
            );
        }
    })
}
