//! `adhesion-monitor run`: alerts from the estimates in shared memory, with latency
//! histograms of every stage.

use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant, SystemTime};

use adhesion_monitor::latency::{STAGES, StageLatency};
use adhesion_monitor::service::{LivenessEvents, LivenessSettings, MonitorService};
use adhesion_monitor::{AlertConfig, Monitor, MonitorSettings};
use anyhow::{Context, Result, anyhow, bail};
use pipeline_config::load_params;

use crate::RouteArgs;
use crate::alert_ids::AlertIds;
use adhesion_monitor::alerts::Episodes;
use adhesion_monitor::segment_summary::SegmentSummary;
use hdrhistogram::serialization::V2DeflateSerializer;
use hdrhistogram::serialization::interval_log::{IntervalLogWriter, IntervalLogWriterBuilder, Tag};
use runtime::event_loop::{self, Flow};
use runtime::ipc::{Backpressure, Inlet, Outlet, create_node};
use runtime::{monotonic_ns, os};
use shm_types::{AdhesionAlert, AdhesionSummary, ForceEstimate, Stream};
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
    /// The installed route (preset or route TOML file): judge each wheelset on it from its
    /// longitudinal and lateral evidence, and raise the alerts from those judgements
    /// [`vehicle.route`; default none: the paper's tangent-track judgement].
    #[arg(long)]
    pub route: Option<String>,
    /// The creep law of the adhesion levels on the route [default: the route's own].
    #[arg(long, requires = "route")]
    pub creep_law: Option<String>,
    /// On a route: the motored axles' creepage offsets against the creep law, carried from
    /// the vehicle's earlier runs: read at start when the file exists, written back at a clean
    /// stop (end of stream, SIGINT or SIGTERM) [`monitor.calibration_state`;
    /// default none].
    #[arg(long)]
    pub calibration_state: Option<PathBuf>,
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
    route: Option<RouteArgs>,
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
        let route = RouteArgs::load(
            a.route.or(c.vehicle.route).as_deref(),
            a.creep_law.as_deref(),
            a.calibration_state.or(c.monitor.calibration_state),
        )
        .context("the installed route (--route, vehicle.route)")?;
        Ok(Settings {
            vehicle_id: a.vehicle_id.unwrap_or(c.vehicle_id),
            alerts: a.alerts.or(c.monitor.alerts),
            alert_ids: a.alert_ids.or(c.monitor.alert_ids),
            hist_log: a.hist_log.or(c.monitor.hist_log),
            summary_every: a.summary_every.unwrap_or(c.monitor.summary_every_s),
            rate,
            params,
            route,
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

/// The service and the ports and files it is wired to.
struct Shell {
    service: MonitorService,
    latency: StageLatency,
    outlet: Outlet<AdhesionAlert>,
    summaries: Outlet<AdhesionSummary>,
    /// Summaries published.
    summary_seq: u64,
    alerts_file: Option<std::fs::File>,
    ids: AlertIds,
    episodes: Episodes,
}

impl Shell {
    /// Print, append and publish one alert line.
    fn emit(&mut self, line: &str, wire: AdhesionAlert) -> Result<()> {
        let mut out = std::io::stdout().lock();
        writeln!(out, "{line}")?;
        out.flush()?;
        if let Some(f) = self.alerts_file.as_mut() {
            writeln!(f, "{line}").context("appending to --alerts")?;
        }
        self.outlet.send(wire)?;
        Ok(())
    }

    /// Number and publish segment summaries (for the fleet uplink).
    fn publish_summaries<'a>(
        &mut self,
        summaries: impl IntoIterator<Item = &'a SegmentSummary>,
    ) -> Result<()> {
        let route = self.service.monitor().route_checksum();
        for s in summaries {
            self.summary_seq += 1;
            self.summaries
                .send(s.to_wire(self.summary_seq, monotonic_ns(), route))?;
        }
        Ok(())
    }

    /// Number and emit liveness events. One id sequence over every alert this installation
    /// sends, kept over restarts.
    fn emit_liveness(&mut self, events: &LivenessEvents) -> Result<()> {
        for ev in events.iter().flatten() {
            let id = self.ids.take()?;
            let episode = self.episodes.of(ev.kind, ev.state, id);
            self.emit(&ev.to_json(id, episode), ev.to_wire(id, episode))?;
        }
        Ok(())
    }

    fn on_estimate(&mut self, e: &ForceEstimate) -> Result<()> {
        let now = monotonic_ns();
        let step = self.service.on_estimate(e, now);
        // Backpressure follows the estimates: a lossless replay is waited for here too.
        let backpressure = if step.lossless {
            Backpressure::Lossless
        } else {
            Backpressure::Live
        };
        self.outlet.set_backpressure(backpressure);
        self.summaries.set_backpressure(backpressure);
        self.emit_liveness(&step.cleared)?;
        self.publish_summaries(step.summary.iter().chain(&step.final_summaries))?;
        if step.first_unassessable {
            if self.service.monitor().route().is_some() {
                eprintln!(
                    "adhesion-monitor: the estimates' sensor set measures no yaw relative to the track (onboard): the lateral creepage is unobserved, and each wheelset is judged from its longitudinal force and creepage while it brakes or drives"
                );
            } else {
                eprintln!(
                    "adhesion-monitor: warning: the estimates' sensor set measures no yaw relative to the track (inertial, onboard) and no route is installed; adhesion cannot be judged and no LOW_ADHESION alert will be raised from them (install the route: --route, vehicle.route)"
                );
            }
        }
        if !step.of_frame {
            return Ok(());
        }
        let decided = monotonic_ns();
        self.latency.record(e, now, decided);
        if let Some(mut ev) = step.alert {
            ev.id = self.ids.take()?;
            ev.episode = self.episodes.of(ev.kind, ev.state, ev.id);
            let line = serde_json::to_string(&ev)?;
            let route = self.service.monitor().route_checksum();
            self.emit(&line, ev.to_wire(decided, route))?;
        }
        Ok(())
    }

    /// The liveness check, every 10 ms; with it, a subscriber that came since (the fleet
    /// uplink, restarted) is connected and given the alerts' history.
    fn check_liveness(&mut self) -> Result<()> {
        let raised = self.service.check_liveness(monotonic_ns());
        self.emit_liveness(&raised)?;
        self.outlet.update_connections()?;
        self.summaries.update_connections()?;
        Ok(())
    }
}

/// Write the interval's histograms to the log, tagged by stage.
fn log_interval<W: Write>(
    log: &mut IntervalLogWriter<'_, '_, W, V2DeflateSerializer>,
    latency: &StageLatency,
    start: Duration,
    end: Duration,
) -> Result<()> {
    for (stage, h) in STAGES.iter().zip(latency.interval()) {
        if !h.is_empty() {
            log.write_histogram(h, start, end - start, Tag::new(stage.tag))
                .map_err(|e| anyhow!("--hist-log: {e:?}"))?;
        }
    }
    Ok(())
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
    let summaries: Outlet<AdhesionSummary> = Outlet::open(
        &node,
        &a.vehicle_id,
        Stream::Summaries,
        None,
        Backpressure::Live,
    )?;
    let monitor = match &a.route {
        Some(r) => {
            let m = Monitor::on_route(&a.params, a.rate, a.monitor, r.route.clone(), r.law);
            match &r.calibration_state {
                Some(path) => crate::calibration_file::load(path)?.into_monitor(m),
                None => m,
            }
        }
        None => Monitor::new(&a.params, a.rate, a.monitor),
    };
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
    let mut st = Shell {
        service: MonitorService::new(
            monitor,
            LivenessSettings {
                estimator_stale_ns: a.estimator_stale_ms * 1_000_000,
                sensor_stale_ns: a.sensor_stale_ms * 1_000_000,
            },
            monotonic_ns(),
        ),
        latency: StageLatency::default(),
        outlet,
        summaries,
        summary_seq: 0,
        alerts_file,
        ids,
        episodes: Episodes::default(),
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
                && let Err(e) = st.check_liveness()
            {
                failure = Some(e);
            }
            if wake.tick(0) {
                let now = started.elapsed();
                if failure.is_none()
                    && let Some(w) = log.as_mut()
                    && let Err(e) = log_interval(w, &st.latency, interval_start, now)
                {
                    failure = Some(e);
                }
                st.latency.reset_interval();
                interval_start = now;
                eprintln!(
                    "{}",
                    st.latency
                        .table(&format!("after {:.0} s", now.as_secs_f64()))
                );
            }
            if failure.is_some() || (a.exit_on_eos && st.service.end_of_stream()) {
                Flow::Stop
            } else {
                Flow::Continue
            }
        },
    )?;
    if let Some(e) = failure {
        return Err(e);
    }
    // Stopped before the end of stream: the segments still under the vehicle.
    let rest = st.service.finish_summaries();
    st.publish_summaries(&rest)?;
    let now = started.elapsed();
    if let Some(w) = log.as_mut() {
        log_interval(w, &st.latency, interval_start, now)?;
    }
    drop(log);
    eprintln!("{}", st.latency.table("at exit"));
    let c = st.service.counts();
    let cpu_s = os::process_cpu_us() as f64 / 1e6;
    eprintln!(
        "adhesion-monitor: received {} estimates, {} missing, {} LOW_ADHESION alerts raised; CPU {cpu_s:.2} s",
        c.estimates_received, c.estimates_missing, c.alerts_raised
    );
    let monitor = st.service.monitor();
    let counts = monitor.counts();
    let lag = monitor.smoothing_lag();
    if lag > 0 {
        eprintln!(
            "adhesion-monitor: estimates smoothed over {lag} frames by the estimator: {} classified smoothed, {} not (the start, gaps, resets, a gain not yet steady)",
            counts.smoothed, counts.not_smoothed
        );
    }
    if monitor.route().is_some() {
        eprintln!(
            "adhesion-monitor: {} judgement windows: {} wheelset-windows judged, {} unknown as flagged ({} estimates of another route); {} where the lateral and longitudinal evidence disagreed",
            counts.windows,
            counts.wheelsets_judged,
            counts.wheelsets_flagged,
            counts.other_route,
            counts.conflicts
        );
        eprintln!(
            "adhesion-monitor: radius offsets learnt against the creep law while braking: {}",
            adhesion_monitor::law_calibration::describe(&monitor.law_offsets())
        );
    }
    if let Some(path) = a
        .route
        .as_ref()
        .and_then(|r| r.calibration_state.as_deref())
    {
        crate::calibration_file::save(path, monitor)?;
    }
    if let Some(path) = &a.summary_json {
        let mut v = serde_json::to_value(c)?;
        v["process"] = "adhesion-monitor".into();
        v["estimates_unassessable"] = counts.unassessable.into();
        v["smoothing_lag_frames"] = lag.into();
        v["estimates_smoothed"] = counts.smoothed.into();
        v["estimates_not_smoothed"] = counts.not_smoothed.into();
        v["estimates_other_lag"] = counts.other_lag.into();
        v["estimates_other_route"] = counts.other_route.into();
        v["judgement_windows"] = counts.windows.into();
        v["summaries_published"] = st.summary_seq.into();
        v["wheelsets_judged"] = counts.wheelsets_judged.into();
        v["wheelsets_flagged"] = counts.wheelsets_flagged.into();
        v["evidence_conflicts"] = counts.conflicts.into();
        v["latency"] = st.latency.to_json();
        v["cpu_s"] = cpu_s.into();
        v["peak_rss_kib"] = os::peak_rss_kib().into();
        v["run_s"] = ((monotonic_ns() - st.service.start_ns()) as f64 / 1e9).into();
        std::fs::write(path, v.to_string())
            .with_context(|| format!("{}: cannot write", path.display()))?;
    }
    Ok(())
}
