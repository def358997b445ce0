//! `adhesion-monitor run`: alerts from the estimates in shared memory, with latency
//! histograms of every stage.

use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant, SystemTime};

use adhesion_monitor::{AlertConfig, AlertState, Monitor, MonitorSettings};
use anyhow::{Context, Result, anyhow, bail};
use pipeline_config::load_params;

use crate::alert_ids::AlertIds;
use hdrhistogram::Histogram;
use hdrhistogram::serialization::V2DeflateSerializer;
use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
use runtime::event_loop::{self, Flow};
use runtime::ipc::{Backpressure, Inlet, Outlet, create_node};
use runtime::{monotonic_ns, os};
use shm_types::{
    AdhesionAlert, AdhesionLevel, AlertKind, EstimateFlags, EstimateHealth, ForceEstimate, Stream,
    WIRE_VERSION,
};
use vehicle_model::VehicleParams;

/// Options of `adhesion-monitor run`. Each flag overrides its key of `--config`; without
/// either, the defaults of `deploy/creepforce.toml` apply.
#[derive(clap::Args, Debug, Clone)]
pub struct RunArgs {
    /// Installation config (TOML); flags override its keys.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Vehicle id: services are `train/<id>/…` [`vehicle_id`; default 1].
    #[arg(long)]
    pub vehicle_id: Option<String>,
    /// Also append the alerts as JSON lines to this file [`monitor.alerts`].
    #[arg(long)]
    pub alerts: Option<PathBuf>,
    /// Keep the alert-id reservation in this file, so that ids never repeat after a restart
    /// [`monitor.alert_ids`; without it ids count from 1 at every start].
    #[arg(long)]
    pub alert_ids: Option<PathBuf>,
    /// Write HdrHistogram interval logs (one tagged histogram per stage per interval)
    /// [`monitor.hist_log`].
    #[arg(long)]
    pub hist_log: Option<PathBuf>,
    /// Seconds between latency summaries (and log intervals) [`monitor.summary_every_s`;
    /// default 10].
    #[arg(long)]
    pub summary_every: Option<f64>,
    /// Estimate rate (Hz), for the classifier window [`vehicle.rate_hz`; default 1000].
    #[arg(long)]
    pub rate: Option<f64>,
    /// Vehicle parameters of the Polach model bank: preset name or TOML file
    /// [`vehicle.params`; default ward2011].
    #[arg(long)]
    pub params: Option<String>,
    /// Pin to this CPU core [`monitor.cpu`].
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Exit when the estimate stream signals its end.
    #[arg(long)]
    pub exit_on_eos: bool,
    /// Write the final counters and latency percentiles as JSON to this file
    /// [`monitor.summary_json`].
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
    /// Raise ESTIMATOR_STALE when no estimate (nor heartbeat) arrives for this long (ms)
    /// [`monitor.estimator_stale_ms`; default 50].
    #[arg(long)]
    pub estimator_stale_ms: Option<u64>,
    /// Raise SENSOR_STALE when estimates show no new frame for this long (ms)
    /// [`monitor.sensor_stale_ms`; default 100].
    #[arg(long)]
    pub sensor_stale_ms: Option<u64>,
}

/// What `run` does: the flags over the config over the defaults.
struct Settings {
    vehicle_id: String,
    alerts: Option<PathBuf>,
    alert_ids: Option<PathBuf>,
    hist_log: Option<PathBuf>,
    summary_every: f64,
    rate: f64,
    params: VehicleParams,
    cpu: Option<usize>,
    exit_on_eos: bool,
    summary_json: Option<PathBuf>,
    estimator_stale_ms: u64,
    sensor_stale_ms: u64,
    monitor: MonitorSettings,
    estimates_buffer: Option<usize>,
    alerts_buffer: Option<usize>,
}

impl Settings {
    fn new(a: RunArgs) -> Result<Self> {
        let c = pipeline_config::load_for("adhesion-monitor", a.config.as_deref())
            .map_err(anyhow::Error::msg)?;
        let configured = a.config.is_some();
        let params =
            load_params(&a.params.unwrap_or(c.vehicle.params)).context("vehicle parameters")?;
        let rate = a.rate.unwrap_or(c.vehicle.rate_hz);
        if !(rate.is_finite() && rate > 0.0) {
            bail!("--rate: must be > 0 Hz, got {rate}");
        }
        let t = c.monitor.alert;
        Ok(Settings {
            vehicle_id: a.vehicle_id.unwrap_or(c.vehicle_id),
            alerts: a.alerts.or(c.monitor.alerts),
            alert_ids: a.alert_ids.or(c.monitor.alert_ids),
            hist_log: a.hist_log.or(c.monitor.hist_log),
            summary_every: a.summary_every.unwrap_or(c.monitor.summary_every_s),
            rate,
            params,
            cpu: a.cpu.or(c.monitor.cpu),
            exit_on_eos: a.exit_on_eos,
            summary_json: a.summary_json.or(c.monitor.summary_json),
            estimator_stale_ms: a.estimator_stale_ms.unwrap_or(c.monitor.estimator_stale_ms),
            sensor_stale_ms: a.sensor_stale_ms.unwrap_or(c.monitor.sensor_stale_ms),
            monitor: MonitorSettings {
                alert: AlertConfig {
                    raise_after_s: t.raise_after_s,
                    clear_after_s: t.clear_after_s,
                    update_after_s: t.update_after_s,
                    min_confidence: t.min_confidence,
                    single_wheelset_confidence: t.single_wheelset_confidence,
                    ..MonitorSettings::shipped().alert
                },
                evidence_threshold: t.evidence_threshold,
            },
            estimates_buffer: configured.then_some(c.buffers.estimates),
            alerts_buffer: configured.then_some(c.buffers.alerts),
        })
    }
}

/// The stages measured, with their log tags.
const STAGES: [(&str, &str); 4] = [
    ("gateway publish → estimator receive", "frame_hop"),
    ("filter compute (receive → publish)", "filter"),
    ("estimator publish → monitor receive", "estimate_hop"),
    ("end to end (frame publish → alert decision)", "end_to_end"),
];

fn new_histogram() -> Histogram<u64> {
    let mut h = Histogram::new_with_bounds(1, 60_000_000, 3).expect("valid bounds");
    // Touch every count now: the allocation is zeroed lazily by the kernel, so otherwise each
    // first latency of a new magnitude page-faults in the hot path and RSS creeps up for the
    // whole run.
    h.reset();
    h
}

fn percentiles(h: &Histogram<u64>) -> serde_json::Value {
    serde_json::json!({
        "count": h.len(),
        "p50_us": h.value_at_quantile(0.5),
        "p90_us": h.value_at_quantile(0.9),
        "p99_us": h.value_at_quantile(0.99),
        "p999_us": h.value_at_quantile(0.999),
        "max_us": h.max(),
    })
}

fn print_summary(title: &str, totals: &[Histogram<u64>; 4]) {
    eprintln!("adhesion-monitor: latency {title} (µs)");
    eprintln!(
        "  {:<46} {:>8} {:>7} {:>7} {:>7} {:>8} {:>8}",
        "stage", "count", "p50", "p90", "p99", "p99.9", "max"
    );
    for ((name, _), h) in STAGES.iter().zip(totals) {
        eprintln!(
            "  {name:<46} {:>8} {:>7} {:>7} {:>7} {:>8} {:>8}",
            h.len(),
            h.value_at_quantile(0.5),
            h.value_at_quantile(0.9),
            h.value_at_quantile(0.99),
            h.value_at_quantile(0.999),
            h.max()
        );
    }
}

/// Everything the estimate handler updates.
struct State {
    monitor: Monitor,
    outlet: Outlet<AdhesionAlert>,
    alerts_file: Option<std::fs::File>,
    totals: [Histogram<u64>; 4],
    interval: [Histogram<u64>; 4],
    received: u64,
    missing: u64,
    alerts_raised: u64,
    last_seq: Option<(u64, u64)>,
    end: bool,
    start_ns: u64,
    last_estimate_ns: Option<u64>,
    last_progress_ns: Option<u64>,
    estimator_stale: bool,
    sensor_stale: bool,
    liveness_events: u64,
    heartbeats: u64,
    ids: AlertIds,
}

impl State {
    /// Emit a liveness alert (ESTIMATOR_STALE or SENSOR_STALE, raised or cleared).
    fn liveness(&mut self, kind: AlertKind, raised: bool, now: u64) -> Result<()> {
        self.liveness_events += 1;
        let id = self.ids.take()?;
        let seq = self.last_seq.map_or(0, |(_, s)| s);
        let since = if kind == AlertKind::EstimatorStale {
            self.last_estimate_ns
        } else {
            self.last_progress_ns
        };
        let state = if raised {
            AlertState::Raised
        } else {
            AlertState::Cleared
        };
        let line = serde_json::json!({
            "alert": kind.name(),
            "state": state.name(),
            "id": id,
            "t_s": (now - self.start_ns) as f64 / 1e9,
            "last_seq": seq,
            "silence_ms": since.map_or(f64::NAN, |t| now.saturating_sub(t) as f64 / 1e6),
        })
        .to_string();
        let mut out = std::io::stdout().lock();
        writeln!(out, "{line}")?;
        out.flush()?;
        if let Some(f) = self.alerts_file.as_mut() {
            writeln!(f, "{line}")?;
        }
        self.outlet.send(AdhesionAlert {
            version: WIRE_VERSION,
            kind: kind.to_wire(),
            state: state.to_wire(),
            level: AdhesionLevel::Unknown.to_wire(),
            id,
            seq,
            t: (now - self.start_ns) as f64 / 1e9,
            position: f64::NAN,
            span_start_m: f64::NAN,
            span_end_m: f64::NAN,
            position_sd_m: f64::NAN,
            confidence: 1.0,
            mu: f64::NAN,
            mu_low: f64::NAN,
            mu_high: f64::NAN,
            wheelsets: 0,
            reserved: 0,
            decision_ns: now,
            route_checksum: 0,
        })?;
        Ok(())
    }

    /// Raise the liveness alerts whose silence has lasted too long.
    fn check_liveness(&mut self, estimator_stale_ms: u64, sensor_stale_ms: u64) -> Result<()> {
        let now = monotonic_ns();
        let est_limit = estimator_stale_ms * 1_000_000;
        let quiet = match self.last_estimate_ns {
            Some(t) => now.saturating_sub(t) > est_limit,
            // Before any estimate: allow the estimator 2 s to start.
            None => now.saturating_sub(self.start_ns) > est_limit.max(2_000_000_000),
        };
        if quiet && !self.estimator_stale {
            self.estimator_stale = true;
            self.liveness(AlertKind::EstimatorStale, true, now)?;
        }
        if !self.estimator_stale
            && !self.sensor_stale
            && let Some(t) = self.last_progress_ns.or(self.last_estimate_ns)
            && now.saturating_sub(t) > sensor_stale_ms * 1_000_000
        {
            self.sensor_stale = true;
            self.liveness(AlertKind::SensorStale, true, now)?;
        }
        Ok(())
    }

    fn on_estimate(&mut self, e: &ForceEstimate) -> Result<()> {
        let now = monotonic_ns();
        let flags = e.flags();
        // Backpressure follows the estimates: a lossless replay is waited for here too.
        self.outlet
            .set_backpressure(if flags.contains(EstimateFlags::LOSSLESS) {
                Backpressure::Lossless
            } else {
                Backpressure::Live
            })?;
        if flags.contains(EstimateFlags::END_OF_STREAM) {
            self.end = true;
            return Ok(());
        }
        // Liveness is judged by the publishers' own time stamps, so a monitor that was itself
        // descheduled does not blame a live estimator or sensor.
        self.last_estimate_ns = Some(self.last_estimate_ns.unwrap_or(0).max(e.publish_ns));
        if self.estimator_stale {
            self.estimator_stale = false;
            self.liveness(AlertKind::EstimatorStale, false, now)?;
        }
        if flags.contains(EstimateFlags::HEARTBEAT) {
            self.heartbeats += 1;
            return Ok(());
        }
        // Sensor progress: the estimator published an estimate of a new frame (not a heartbeat).
        // Not the frame's own publish time, which a backpressured replay queues for long.
        self.last_progress_ns = Some(self.last_progress_ns.unwrap_or(0).max(e.publish_ns));
        if self.sensor_stale {
            self.sensor_stale = false;
            self.liveness(AlertKind::SensorStale, false, now)?;
        }
        self.received += 1;
        if e.health().contains(EstimateHealth::CREEPAGE_UNMEASURED)
            && self.monitor.counts().unassessable == 0
        {
            eprintln!(
                "adhesion-monitor: warning: the estimates' sensor set measures no yaw relative to the track (inertial); adhesion cannot be judged and no LOW_ADHESION alert will be raised from them"
            );
        }
        if let Some((epoch, seq)) = self.last_seq
            && epoch == e.estimator_epoch
            && e.seq > seq + 1
        {
            self.missing += e.seq - seq - 1;
        }
        self.last_seq = Some((e.estimator_epoch, e.seq));
        let (_, alert) = self.monitor.push_estimate(e);
        let decided = monotonic_ns();
        let us = |a: u64, b: u64| b.saturating_sub(a).div_ceil(1000).max(1);
        let samples = [
            us(e.frame_publish_ns, e.receive_ns),
            us(e.receive_ns, e.publish_ns),
            us(e.publish_ns, now),
            us(e.frame_publish_ns, decided),
        ];
        for ((t, i), v) in self
            .totals
            .iter_mut()
            .zip(self.interval.iter_mut())
            .zip(samples)
        {
            t.saturating_record(v);
            i.saturating_record(v);
        }
        if let Some(mut ev) = alert {
            // One id sequence over every alert this installation sends, kept over restarts.
            ev.id = self.ids.take()?;
            if ev.state == AlertState::Raised {
                self.alerts_raised += 1;
            }
            let line = serde_json::to_string(&ev)?;
            let mut out = std::io::stdout().lock();
            writeln!(out, "{line}")?;
            out.flush()?;
            if let Some(f) = self.alerts_file.as_mut() {
                writeln!(f, "{line}")?;
            }
            self.outlet.send(ev.to_wire(decided))?;
        }
        Ok(())
    }
}

pub fn run(a: RunArgs) -> Result<()> {
    let a = Settings::new(a)?;
    let ids = AlertIds::open(a.alert_ids.as_deref())?;
    os::apply_process_settings("adhesion-monitor", a.cpu, None);
    let node = create_node("adhesion-monitor")?;
    let inlet: Inlet<ForceEstimate> =
        Inlet::open(&node, &a.vehicle_id, Stream::Estimates, a.estimates_buffer)?;
    let outlet: Outlet<AdhesionAlert> = Outlet::open(
        &node,
        &a.vehicle_id,
        Stream::Alerts,
        a.alerts_buffer,
        Backpressure::Live,
    )?;
    let monitor = Monitor::new(&a.params, a.rate, a.monitor);
    let alerts_file = match &a.alerts {
        Some(p) => Some(
            std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(p)
                .with_context(|| format!("{}: cannot open", p.display()))?,
        ),
        None => None,
    };
    let mut log_file = match &a.hist_log {
        Some(p) => Some(
            std::fs::File::create(p).with_context(|| format!("{}: cannot create", p.display()))?,
        ),
        None => None,
    };
    let mut serializer = V2DeflateSerializer::new();
    let start_wall = SystemTime::now();
    let mut log = match log_file.as_mut() {
        Some(f) => Some(
            IntervalLogWriterBuilder::new()
                .with_start_time(start_wall)
                .with_base_time(start_wall)
                .begin_log_with(f, &mut serializer)
                .context("--hist-log header")?,
        ),
        None => None,
    };
    let mut st = State {
        monitor,
        outlet,
        alerts_file,
        totals: std::array::from_fn(|_| new_histogram()),
        interval: std::array::from_fn(|_| new_histogram()),
        received: 0,
        missing: 0,
        alerts_raised: 0,
        last_seq: None,
        end: false,
        start_ns: monotonic_ns(),
        last_estimate_ns: None,
        last_progress_ns: None,
        estimator_stale: false,
        sensor_stale: false,
        liveness_events: 0,
        heartbeats: 0,
        ids,
    };
    let started = Instant::now();
    let mut interval_start = Duration::ZERO;
    let mut failure: Option<anyhow::Error> = None;
    let every = Duration::from_secs_f64(a.summary_every.max(0.1));

    // Ticks: 0 the latency summary, 1 the liveness check.
    event_loop::run(
        inlet.listener(),
        &[every, Duration::from_millis(10)],
        |wake| {
            // Drain before a liveness check too, so the check sees every estimate that came.
            if (wake.data || wake.tick(1))
                && let Err(e) = inlet.drain(|est| {
                    if failure.is_none()
                        && let Err(e) = st.on_estimate(est)
                    {
                        failure = Some(e);
                    }
                })
            {
                failure = Some(e.into());
            }
            if wake.tick(1)
                && failure.is_none()
                && let Err(e) = st.check_liveness(a.estimator_stale_ms, a.sensor_stale_ms)
            {
                failure = Some(e);
            }
            if wake.tick(0) {
                let now = started.elapsed();
                if let Some(w) = log.as_mut() {
                    for ((_, tag), h) in STAGES.iter().zip(&st.interval) {
                        if !h.is_empty() {
                            let _ = w.write_histogram(
                                h,
                                interval_start,
                                now - interval_start,
                                Tag::new(tag),
                            );
                        }
                    }
                }
                for h in st.interval.iter_mut() {
                    h.reset();
                }
                interval_start = now;
                print_summary(&format!("after {:.0} s", now.as_secs_f64()), &st.totals);
            }
            if failure.is_some() || (a.exit_on_eos && st.end) {
                Flow::Stop
            } else {
                Flow::Continue
            }
        },
    )?;
    if let Some(e) = failure {
        return Err(e);
    }
    let now = started.elapsed();
    if let Some(w) = log.as_mut() {
        for ((_, tag), h) in STAGES.iter().zip(&st.interval) {
            if !h.is_empty() {
                w.write_histogram(h, interval_start, now - interval_start, Tag::new(tag))
                    .map_err(|e| anyhow!("--hist-log: {e:?}"))?;
            }
        }
    }
    drop(log);
    print_summary("at exit", &st.totals);
    let (received, missing, alerts_raised, totals) =
        (st.received, st.missing, st.alerts_raised, &st.totals);
    let cpu_s = os::process_cpu_us() as f64 / 1e6;
    eprintln!(
        "adhesion-monitor: received {received} estimates, {missing} missing, {alerts_raised} LOW_ADHESION alerts raised; CPU {cpu_s:.2} s"
    );
    let counts = st.monitor.counts();
    let lag = st.monitor.smoothing_lag();
    if lag > 0 {
        eprintln!(
            "adhesion-monitor: estimates smoothed over {lag} frames by the estimator: {} classified smoothed, {} not (the start, gaps, resets, a gain not yet steady)",
            counts.smoothed, counts.not_smoothed
        );
    }
    if let Some(path) = &a.summary_json {
        let mut stages = serde_json::Map::new();
        for ((_, tag), h) in STAGES.iter().zip(totals) {
            stages.insert(tag.to_string(), percentiles(h));
        }
        let v = serde_json::json!({
            "process": "adhesion-monitor",
            "estimates_received": received,
            "estimates_missing": missing,
            "alerts_raised": alerts_raised,
            "liveness_events": st.liveness_events,
            "heartbeats": st.heartbeats,
            "estimates_unassessable": counts.unassessable,
            "smoothing_lag_frames": lag,
            "estimates_smoothed": counts.smoothed,
            "estimates_not_smoothed": counts.not_smoothed,
            "estimates_other_lag": counts.other_lag,
            "latency": stages,
            "cpu_s": cpu_s,
            "peak_rss_kib": os::peak_rss_kib(),
            "run_s": (monotonic_ns() - st.start_ns) as f64 / 1e9,
        });
        std::fs::write(path, v.to_string())
            .with_context(|| format!("{}: cannot write", path.display()))?;
    }
    Ok(())
}
