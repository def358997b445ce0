//! `sensor-gateway run`: publish frames into shared memory.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use pipeline_config::BadRowPolicy;
use runtime::event_loop::termination_requested;
use runtime::ipc::{Backpressure, Outlet, create_node};
use runtime::{monotonic_ns, os};
use sensor_gateway::source::{
    Delivery, FrameSource, GatewayCounters, Next, Pace, Pacer, SimulationOverrides, end_of_stream,
};
use shm_types::{SensorFrame, Stream};
use vehicle_model::sensors::Frame;

/// Options of `sensor-gateway run`. Each flag overrides its key of `--config`; without either,
/// the defaults of `deploy/creepforce.toml` apply.
#[derive(clap::Args, Debug, Clone)]
pub struct RunArgs {
    /// Installation config (TOML); flags override its keys.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Frame source: `sim:<scenario preset or file>`, `route:<route preset or file>` (the
    /// onboard sensors unless `--sensors`), a frames CSV file, or `-` for stdin [config
    /// `gateway.source`; default sim:switching].
    #[arg(long)]
    pub source: Option<String>,
    /// Pace: `realtime`, `max` (as fast as the estimator takes them), or a speed-up factor.
    /// Default: realtime for `sim:`, max for files, as-it-arrives for stdin [`gateway.pace`].
    #[arg(long)]
    pub pace: Option<String>,
    /// Duration of a simulated source (s); default the scenario's [`gateway.duration_s`].
    #[arg(long)]
    pub duration: Option<f64>,
    /// Seed of a simulated source [`gateway.seed`].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Frame rate of a simulated source (Hz); default the scenario's (1000)
    /// [`vehicle.rate_hz`].
    #[arg(long)]
    pub rate: Option<f64>,
    /// Sensor set of a simulated source: full-state or inertial (default: the scenario's)
    /// [`vehicle.sensors`].
    #[arg(long)]
    pub sensors: Option<String>,
    /// Vehicle id: services are `train/<id>/…` [`vehicle_id`; default 1].
    #[arg(long)]
    pub vehicle_id: Option<String>,
    /// Pin the process to this CPU core [`gateway.cpu`].
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Wait for this many frame subscribers before the first frame (s of patience: 30)
    /// [`gateway.wait_subscribers`; default 0].
    #[arg(long)]
    pub wait_subscribers: Option<usize>,
    /// Policy for bad rows of a file: `stop` (default) or `skip` (count and go on)
    /// [`gateway.on_bad_row`].
    #[arg(long)]
    pub on_bad_row: Option<String>,
    /// Write the final counters as JSON to this file [`gateway.summary_json`].
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
}

/// What `run` does: the flags over the config over the defaults.
struct Settings {
    source: String,
    pace: Option<String>,
    duration: Option<f64>,
    seed: Option<u64>,
    rate: Option<f64>,
    sensors: Option<String>,
    vehicle_id: String,
    cpu: Option<usize>,
    wait_subscribers: usize,
    skip_bad: bool,
    summary_json: Option<PathBuf>,
    buffer: Option<usize>,
}

impl Settings {
    fn new(a: RunArgs) -> Result<Self> {
        let c = pipeline_config::load_for("sensor-gateway", a.config.as_deref())
            .map_err(anyhow::Error::msg)?;
        // The vehicle keys apply to a simulated source only when a config names them;
        // otherwise the scenario's own rate and sensor set hold.
        let configured = a.config.is_some();
        let skip_bad = match a.on_bad_row.as_deref() {
            None => c.gateway.on_bad_row == BadRowPolicy::Skip,
            Some(name) => {
                BadRowPolicy::from_name(name).map_err(|e| anyhow!("--on-bad-row: {e}"))?
                    == BadRowPolicy::Skip
            }
        };
        Ok(Settings {
            source: a.source.unwrap_or(c.gateway.source),
            pace: a.pace.or(c.gateway.pace),
            duration: a.duration.or(c.gateway.duration_s),
            seed: a.seed.or(c.gateway.seed),
            rate: a.rate.or(configured.then_some(c.vehicle.rate_hz)),
            sensors: a.sensors.or(configured.then_some(c.vehicle.sensors)),
            vehicle_id: a.vehicle_id.unwrap_or(c.vehicle_id),
            cpu: a.cpu.or(c.gateway.cpu),
            wait_subscribers: a.wait_subscribers.unwrap_or(c.gateway.wait_subscribers),
            skip_bad,
            summary_json: a.summary_json.or(c.gateway.summary_json),
            buffer: configured.then_some(c.buffers.frames),
        })
    }
}

pub fn run(a: RunArgs) -> Result<()> {
    let a = Settings::new(a)?;
    let overrides = SimulationOverrides {
        seed: a.seed,
        rate: a.rate,
        sensors: a.sensors.clone(),
        duration: a.duration,
    };
    let mut source = FrameSource::open(&a.source, &overrides)?;
    let pace = Pace::parse(a.pace.as_deref(), source.default_pace())?;
    let delivery = source.delivery(pace);
    let flags = delivery.flags();
    let backpressure = match delivery {
        Delivery::Live => Backpressure::Live,
        Delivery::Lossless => Backpressure::Lossless,
    };
    os::apply_process_settings("sensor-gateway", a.cpu, None);
    let node = create_node("sensor-gateway")?;
    let outlet: Outlet<SensorFrame> =
        Outlet::open(&node, &a.vehicle_id, Stream::Frames, a.buffer, backpressure)?;
    if a.wait_subscribers > 0
        && !outlet.wait_for_subscribers(&node, a.wait_subscribers, Duration::from_secs(30))
    {
        bail!(
            "no {} subscriber(s) on {} within 30 s",
            a.wait_subscribers,
            outlet.name()
        );
    }
    let sensors = source.sensors();
    let epoch = monotonic_ns();
    let mut counters = GatewayCounters::default();
    let start = Instant::now();
    let mut pacer = Pacer::new(pace);
    let mut last = Frame::new(0, 0.0, f64::NAN, f64::NAN, &[]).to_wire(sensors, epoch, flags);
    loop {
        if termination_requested() {
            counters.stopped_by_signal = true;
            break;
        }
        let frame = match source.next_frame(a.skip_bad)? {
            Next::End => break,
            Next::Skipped(e) => {
                counters.rejected_rows += 1;
                eprintln!("sensor-gateway: skipped: {e}");
                continue;
            }
            Next::Frame(f) => f,
        };
        if let Some(wait) = pacer.wait(frame.t, start.elapsed()) {
            std::thread::sleep(wait);
        }
        let mut wire = frame.to_wire(sensors, epoch, flags);
        wire.publish_ns = monotonic_ns();
        let subscribers = outlet.subscribers();
        let delivered = outlet.send(wire)?;
        counters.published += 1;
        if delivered < subscribers {
            counters.undelivered += 1;
        }
        last = wire;
    }
    if !counters.stopped_by_signal {
        let mut eos = end_of_stream(&last, delivery);
        eos.publish_ns = monotonic_ns();
        outlet.send(eos)?;
    }
    let cpu_s = os::process_cpu_us() as f64 / 1e6;
    eprintln!(
        "{}",
        counters.summary_line(start.elapsed().as_secs_f64(), cpu_s)
    );
    if let Some(path) = &a.summary_json {
        let mut v = serde_json::to_value(counters)?;
        v["process"] = "sensor-gateway".into();
        v["cpu_s"] = cpu_s.into();
        v["peak_rss_kib"] = os::peak_rss_kib().into();
        std::fs::write(path, v.to_string())
            .with_context(|| format!("{}: cannot write", path.display()))?;
    }
    Ok(())
}
