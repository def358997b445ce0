//! The installation's configuration: one TOML file read by `sensor-gateway`, `estimator`,
//! `adhesion-monitor` and `fleet-uplink` (`--config <file>`; their command-line flags override it).
//!
//! [`parse`] reads the text and checks every key. Unlike a serde derive, which stops at the
//! first error, it reports *every* problem, each with its dotted key and line, so that
//! `check-config` can list them all at once. [`check_report`] then checks what the text
//! alone cannot tell: that named files exist and load, that output directories exist, that the
//! cores exist on this machine.
//!
//! The defaults of every key live here, in the [`Default`] impls: they are the defaults of the
//! binaries too. `deploy/creepforce.toml` is the documented example.

//!
//! [`inputs`] loads what the config names: vehicle parameter and scenario files or presets,
//! with errors naming the file and the key (the model crate itself reads no file).

pub mod calibration_state;
pub mod inputs;
mod installation;
mod parse;

pub use inputs::{
    InputError, check_config, check_config_command, load_params, load_route, load_scenario,
    load_schedule,
};
pub use installation::{Loader, Resolvers, online_cpus};
pub use parse::{Problem, Severity, parse};

use std::path::PathBuf;

/// What to do with a bad row of a frames file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BadRowPolicy {
    /// Stop at the first bad row with its file, line and column (exit status 1).
    Stop,
    /// Count the row as rejected, report it, and go on.
    Skip,
}

impl BadRowPolicy {
    /// Parse `stop` or `skip`.
    pub fn from_name(name: &str) -> Result<Self, String> {
        match name {
            "stop" => Ok(BadRowPolicy::Stop),
            "skip" => Ok(BadRowPolicy::Skip),
            other => Err(format!("`{other}` is neither `stop` nor `skip`")),
        }
    }
}

/// The vehicle: which parameters, which sensors, what frame rate.
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleConfig {
    /// Parameter preset name (`ward2011`) or TOML file of the filter model and the simulator.
    pub params: String,
    /// Sensor set: `full-state` or `inertial` (MODEL.md §7).
    pub sensors: String,
    /// Nominal frame rate (Hz).
    pub rate_hz: f64,
    /// The installed route (preset name or route TOML file) whose curvature and cant the
    /// estimator looks up by the vehicle's position; `None`: tangent track.
    pub route: Option<String>,
}

impl Default for VehicleConfig {
    fn default() -> Self {
        VehicleConfig {
            params: "ward2011".into(),
            sensors: "full-state".into(),
            rate_hz: 1000.0,
            route: None,
        }
    }
}

/// Subscriber buffer sizes of the three shared-memory streams (samples). Every process opens
/// the services with these, so all three must read the same values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BufferConfig {
    /// Frames a subscriber of `frames` can hold unread (4096 = 4 s at 1 kHz).
    pub frames: usize,
    /// Estimates a subscriber of `estimates` can hold unread.
    pub estimates: usize,
    /// Alerts a subscriber of `alerts` can hold unread.
    pub alerts: usize,
}

impl Default for BufferConfig {
    fn default() -> Self {
        BufferConfig {
            frames: 4096,
            estimates: 4096,
            alerts: 256,
        }
    }
}

/// `sensor-gateway run`.
#[derive(Clone, Debug, PartialEq)]
pub struct GatewayConfig {
    /// `sim:<scenario preset or file>`, `route:<route preset or file>`, a frames CSV file, or
    /// `-` for stdin.
    pub source: String,
    /// `realtime`, `max`, or a speed-up factor; `None`: realtime for `sim:`, max for files.
    pub pace: Option<String>,
    /// Core to pin to.
    pub cpu: Option<usize>,
    /// Bad-row policy for files and stdin.
    pub on_bad_row: BadRowPolicy,
    /// Frame subscribers to wait for before the first frame.
    pub wait_subscribers: usize,
    /// Seed of a simulated source (`None`: the scenario's).
    pub seed: Option<u64>,
    /// Duration of a simulated source (s; `None`: the scenario's).
    pub duration_s: Option<f64>,
    /// Final counters as JSON.
    pub summary_json: Option<PathBuf>,
}

impl Default for GatewayConfig {
    fn default() -> Self {
        GatewayConfig {
            source: "sim:switching".into(),
            pace: None,
            cpu: None,
            on_bad_row: BadRowPolicy::Stop,
            wait_subscribers: 0,
            seed: None,
            duration_s: None,
            summary_json: None,
        }
    }
}

/// `estimator run`.
#[derive(Clone, Debug, PartialEq)]
pub struct EstimatorConfig {
    /// `auto`, `paper`, `default`, `inertial`, or a tuning TOML file.
    pub tuning: String,
    /// Core to pin to (the estimator's own core).
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority (1–99), with memory locked; `None`: normal scheduling.
    pub realtime_priority: Option<i32>,
    /// Busy-poll instead of sleeping on a WaitSet.
    pub spin: bool,
    /// Heartbeat after this long without frames (ms).
    pub heartbeat_ms: u64,
    /// Frames of fixed-lag smoothing published beside each estimate (0: none; always none
    /// for the inertial sensor set).
    pub smoothing_lag_frames: usize,
    /// Record every estimate as CSV.
    pub record: Option<PathBuf>,
    /// Final counters as JSON.
    pub summary_json: Option<PathBuf>,
    /// The axles' radius calibration, read at start and written at the end of a run
    /// ([`calibration_state`]).
    pub calibration_state: Option<PathBuf>,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        EstimatorConfig {
            tuning: "auto".into(),
            cpu: None,
            realtime_priority: None,
            spin: false,
            heartbeat_ms: 10,
            smoothing_lag_frames: 15,
            record: None,
            summary_json: None,
            calibration_state: None,
        }
    }
}

/// Alert thresholds of the `LOW_ADHESION` logic (see `adhesion_monitor::AlertConfig`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AlertThresholds {
    /// Low or very low this long before raising (s).
    pub raise_after_s: f64,
    /// Dry or wet this long before clearing (s).
    pub clear_after_s: f64,
    /// A new level (low ↔ very low) holds this long before an active alert is updated (s).
    pub update_after_s: f64,
    /// Probability of low adhesion counted as low (and 1 − it as not low).
    pub min_confidence: f64,
    /// One wheelset alone counts as low at this probability.
    pub single_wheelset_confidence: f64,
    /// Accumulated low-adhesion evidence (tempered log-likelihood) that raises at once;
    /// `None`: the monitor's default for its smoothing lag (7 smoothed, 8 not).
    pub evidence_threshold: Option<f64>,
}

impl Default for AlertThresholds {
    fn default() -> Self {
        AlertThresholds {
            raise_after_s: 0.2,
            clear_after_s: 1.5,
            update_after_s: 0.1,
            min_confidence: 0.8,
            single_wheelset_confidence: 0.99,
            evidence_threshold: None,
        }
    }
}

/// `adhesion-monitor run`.
#[derive(Clone, Debug, PartialEq)]
pub struct MonitorConfig {
    /// Core to pin to.
    pub cpu: Option<usize>,
    /// Append alerts as JSON lines here.
    pub alerts: Option<PathBuf>,
    /// HdrHistogram interval log.
    pub hist_log: Option<PathBuf>,
    /// Where the monitor keeps its alert-id reservation, so ids never repeat after a restart.
    pub alert_ids: Option<PathBuf>,
    /// Seconds between latency summaries.
    pub summary_every_s: f64,
    /// `ESTIMATOR_STALE` after this long without an estimate or heartbeat (ms).
    pub estimator_stale_ms: u64,
    /// `SENSOR_STALE` after this long without an estimate of a new frame (ms).
    pub sensor_stale_ms: u64,
    /// `LOW_ADHESION` thresholds.
    pub alert: AlertThresholds,
    /// Final counters and latency percentiles as JSON.
    pub summary_json: Option<PathBuf>,
    /// The motored axles' creepage offsets against the creep law, read at start and written at
    /// the end of a run ([`calibration_state`]).
    pub calibration_state: Option<PathBuf>,
}

impl Default for MonitorConfig {
    fn default() -> Self {
        MonitorConfig {
            cpu: None,
            alerts: None,
            hist_log: None,
            alert_ids: None,
            summary_every_s: 10.0,
            estimator_stale_ms: 50,
            sensor_stale_ms: 100,
            alert: AlertThresholds::default(),
            summary_json: None,
            calibration_state: None,
        }
    }
}

/// The client certificate of the uplink's TLS link to the broker (rustls; PEM files).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UplinkTls {
    /// The CA that signed the broker's certificate.
    pub ca: PathBuf,
    /// This vehicle's certificate (its common name is the vehicle id; the broker's ACL
    /// lets it publish only under its own topics).
    pub cert: PathBuf,
    /// This vehicle's private key.
    pub key: PathBuf,
}

/// `fleet-uplink run`: the monitor's alerts to the fleet's MQTT broker.
#[derive(Clone, Debug, PartialEq)]
pub struct UplinkConfig {
    /// Core to pin to (normal priority, beside the gateway and monitor).
    pub cpu: Option<usize>,
    /// The broker's host name or address.
    pub broker_host: String,
    /// The broker's port (1883 plain, 8883 TLS).
    pub broker_port: u16,
    /// The fleet: topics are `creepforce/<fleet>/<vehicle_id>/{alerts,summary,status,ack}`.
    pub fleet: String,
    /// The route's name in the fleet's messages (the map draws each route apart); default
    /// the `vehicle.route` key.
    pub route_id: Option<String>,
    /// Directory of the on-disk queue (kept until the map acknowledges).
    pub queue_dir: Option<PathBuf>,
    /// Events the queue holds at most; beyond, summaries go first, then the oldest alerts
    /// (counted, reported on `status`).
    pub queue_max_events: usize,
    /// Seconds between `status` messages.
    pub status_every_s: f64,
    /// MQTT keep-alive (s): a dead link is noticed within 1.5 × this.
    pub keep_alive_s: u64,
    /// Queued events are sent again after this long without an acknowledgement (s): a
    /// broker that lost them while the link stayed up, or a map that was away.
    pub resend_after_s: f64,
    /// TLS with a client certificate; `None`: plain TCP (loopback tests).
    pub tls: Option<UplinkTls>,
    /// Final counters as JSON.
    pub summary_json: Option<PathBuf>,
}

impl Default for UplinkConfig {
    fn default() -> Self {
        UplinkConfig {
            cpu: None,
            broker_host: "127.0.0.1".into(),
            broker_port: 1883,
            fleet: "fleet".into(),
            route_id: None,
            queue_dir: None,
            queue_max_events: 10_000,
            status_every_s: 10.0,
            keep_alive_s: 5,
            resend_after_s: 30.0,
            tls: None,
            summary_json: None,
        }
    }
}

/// The whole installation.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    /// Vehicle id: the services are `train/<vehicle_id>/frames|estimates|alerts`.
    pub vehicle_id: String,
    /// `[vehicle]`.
    pub vehicle: VehicleConfig,
    /// `[buffers]`.
    pub buffers: BufferConfig,
    /// `[gateway]`.
    pub gateway: GatewayConfig,
    /// `[estimator]`.
    pub estimator: EstimatorConfig,
    /// `[monitor]`.
    pub monitor: MonitorConfig,
    /// `[uplink]`.
    pub uplink: UplinkConfig,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            vehicle_id: "1".into(),
            vehicle: VehicleConfig::default(),
            buffers: BufferConfig::default(),
            gateway: GatewayConfig::default(),
            estimator: EstimatorConfig::default(),
            monitor: MonitorConfig::default(),
            uplink: UplinkConfig::default(),
        }
    }
}

impl Config {
    /// Every file the processes write, with its key.
    pub fn outputs(&self) -> [(&'static str, &Option<PathBuf>); 10] {
        [
            ("gateway.summary_json", &self.gateway.summary_json),
            ("estimator.record", &self.estimator.record),
            ("estimator.summary_json", &self.estimator.summary_json),
            (
                "estimator.calibration_state",
                &self.estimator.calibration_state,
            ),
            ("monitor.alerts", &self.monitor.alerts),
            ("monitor.hist_log", &self.monitor.hist_log),
            ("monitor.alert_ids", &self.monitor.alert_ids),
            ("monitor.summary_json", &self.monitor.summary_json),
            ("monitor.calibration_state", &self.monitor.calibration_state),
            ("uplink.summary_json", &self.uplink.summary_json),
        ]
    }
}

/// Read and parse a config file; `Err` lists every problem (errors and warnings), each line
/// starting with the file name. Warnings alone do not fail: they are returned with the config.
pub fn load(path: &std::path::Path) -> Result<(Config, Vec<Problem>), String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let (config, problems) = parse(&text);
    if problems.iter().any(|p| p.severity == Severity::Error) {
        return Err(render(path, &problems));
    }
    Ok((config, problems))
}

/// Every problem on its own line, prefixed with the file.
pub fn render(path: &std::path::Path, problems: &[Problem]) -> String {
    problems
        .iter()
        .map(|p| format!("{}:{p}", path.display()))
        .collect::<Vec<_>>()
        .join("\n")
}

/// What `run` of `process` starts with: the config of `path`, or the defaults when there is
/// none. Its warnings (`file:line: warning: key …`) go to stderr, prefixed with `process`;
/// an error lists every problem.
pub fn load_for(process: &str, path: Option<&std::path::Path>) -> Result<Config, String> {
    let Some(path) = path else {
        return Ok(Config::default());
    };
    let (config, problems) = load(path)?;
    for p in &problems {
        eprintln!("{process}: {}:{p}", path.display());
    }
    Ok(config)
}

/// `check-config`: parse `path` and check it against this machine. Returns the report (every
/// problem, then a count) and whether the config has no error.
pub fn check_report(path: &std::path::Path, resolve: &Resolvers<'_>) -> (String, bool) {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) => return (format!("{}: cannot read: {e}", path.display()), false),
    };
    let (config, mut reader) = parse::parse_with_reader(&text);
    let syntax_ok = !reader.problems.iter().any(|p| p.key.is_empty());
    if syntax_ok {
        installation::check_installation(&config, &mut reader, resolve);
    }
    let mut problems = reader.problems;
    problems.sort_by_key(|p| p.line.unwrap_or(0));
    let errors = problems
        .iter()
        .filter(|p| p.severity == Severity::Error)
        .count();
    let warnings = problems.len() - errors;
    let mut report = render(path, &problems);
    if !report.is_empty() {
        report.push('\n');
    }
    report.push_str(&format!(
        "{}: {errors} error(s), {warnings} warning(s){}",
        path.display(),
        if errors == 0 { ": ok" } else { "" }
    ));
    (report, errors == 0)
}
