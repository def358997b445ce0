//! `estimator run`: the filter on frames from shared memory, estimates back into it.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result, anyhow};
use estimator::service::{EstimatorService, FrameOutput};
use estimator::{StageSettings, Tuning};
use pipeline_config::load_params;
use run_files::EstimateWriter;
use runtime::event_loop::{self, Flow};
use runtime::ipc::{Backpressure, Inlet, Outlet, create_node};
use runtime::{monotonic_ns, os};
use shm_types::{EstimateFlags, ForceEstimate, SensorFrame, Stream};
use vehicle_model::VehicleParams;

/// Options of `estimator run`. Each flag overrides its key of `--config`; without either, the
/// defaults of `deploy/creepforce.toml` apply.
#[derive(clap::Args, Debug, Clone)]
pub struct RunArgs {
    /// Installation config (TOML); flags override its keys.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Pin to this CPU core (the pipeline gives the estimator core 1 of 2) [`estimator.cpu`].
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Busy-poll for frames instead of sleeping on a WaitSet (lower latency, one core at 100 %)
    /// [`estimator.spin`].
    #[arg(long)]
    pub spin: bool,
    /// Run SCHED_FIFO at this priority and lock memory (warns and continues when not permitted)
    /// [`estimator.realtime_priority`].
    #[arg(long)]
    pub realtime: Option<i32>,
    /// Vehicle id: services are `train/<id>/…` [`vehicle_id`; default 1].
    #[arg(long)]
    pub vehicle_id: Option<String>,
    /// Nominal frame rate (Hz) for the discretisation [`vehicle.rate_hz`; default 1000].
    #[arg(long)]
    pub rate: Option<f64>,
    /// Write every estimate in the `estimator offline` CSV format [`estimator.record`].
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Wait for this many estimate subscribers before taking frames (30 s patience).
    #[arg(long, default_value_t = 0)]
    pub wait_subscribers: usize,
    /// Exit when the frame source signals its end (replays, tests); otherwise keep running.
    #[arg(long)]
    pub exit_on_eos: bool,
    /// Write the final counters as JSON to this file [`estimator.summary_json`].
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
    /// Publish a heartbeat estimate when no frame has come for this long (ms), so the monitor
    /// can tell a silent sensor from a dead estimator [`estimator.heartbeat_ms`; default 10].
    #[arg(long)]
    pub heartbeat_ms: Option<u64>,
    /// Filter tuning: `auto` (by the frames' sensor set), `paper`, `default`, `inertial` or a
    /// tuning TOML file [`estimator.tuning`; default auto].
    #[arg(long)]
    pub tuning: Option<String>,
    /// Vehicle parameters of the filter model: preset name or TOML file [`vehicle.params`;
    /// default ward2011].
    #[arg(long)]
    pub params: Option<String>,
    /// Publish beside each estimate the fixed-lag smoothed estimate of the frame this many
    /// frames earlier (0: none; none for inertial frames) [`estimator.smoothing_lag_frames`;
    /// default 15].
    #[arg(long, value_parser = clap::value_parser!(u16).range(0..=200))]
    pub smoothing_lag: Option<u16>,
    /// The installed route (preset or route TOML file): its curvature and cant under the
    /// vehicle's position are known inputs of the filter [`vehicle.route`; default none,
    /// tangent track].
    #[arg(long)]
    pub route: Option<String>,
    /// The axles' radius calibration carried from the vehicle's earlier runs: read at start
    /// when the file exists, written back at a clean stop (end of stream, SIGINT or SIGTERM)
    /// [`estimator.calibration_state`; default none].
    #[arg(long)]
    pub calibration_state: Option<PathBuf>,
}

/// What `run` does: the flags over the config over the defaults.
struct Settings {
    cpu: Option<usize>,
    spin: bool,
    realtime: Option<i32>,
    vehicle_id: String,
    rate: f64,
    record: Option<PathBuf>,
    wait_subscribers: usize,
    exit_on_eos: bool,
    summary_json: Option<PathBuf>,
    heartbeat_ms: u64,
    frames_buffer: Option<usize>,
    estimates_buffer: Option<usize>,
    params: VehicleParams,
    /// `None`: by the frames' sensor set.
    tuning: Option<Tuning>,
    smoothing_lag: usize,
    route: Option<vehicle_model::Route>,
    calibration_state: Option<PathBuf>,
}

impl Settings {
    fn new(a: RunArgs) -> Result<Self> {
        let c = pipeline_config::load_for("estimator", a.config.as_deref())
            .map_err(anyhow::Error::msg)?;
        let configured = a.config.is_some();
        let params_spec = a.params.unwrap_or(c.vehicle.params);
        let params = load_params(&params_spec).context("vehicle parameters")?;
        let tuning_spec = a.tuning.unwrap_or(c.estimator.tuning);
        let tuning = if tuning_spec == "auto" {
            None
        } else {
            Some(Tuning::load(&tuning_spec).map_err(|e| anyhow!("--tuning: {e}"))?)
        };
        let route = match a.route.or(c.vehicle.route) {
            Some(spec) => Some(
                pipeline_config::load_route(&spec)
                    .map_err(anyhow::Error::msg)
                    .context("the installed route (--route, vehicle.route)")?,
            ),
            None => None,
        };
        let rate = a.rate.unwrap_or(c.vehicle.rate_hz);
        if !(rate.is_finite() && rate > 0.0) {
            return Err(anyhow!("--rate: must be > 0 Hz, got {rate}"));
        }
        Ok(Settings {
            cpu: a.cpu.or(c.estimator.cpu),
            spin: a.spin || c.estimator.spin,
            realtime: a.realtime.or(c.estimator.realtime_priority),
            vehicle_id: a.vehicle_id.unwrap_or(c.vehicle_id),
            rate,
            record: a.record.or(c.estimator.record),
            wait_subscribers: a.wait_subscribers,
            exit_on_eos: a.exit_on_eos,
            summary_json: a.summary_json.or(c.estimator.summary_json),
            heartbeat_ms: a.heartbeat_ms.unwrap_or(c.estimator.heartbeat_ms),
            frames_buffer: configured.then_some(c.buffers.frames),
            estimates_buffer: configured.then_some(c.buffers.estimates),
            params,
            tuning,
            smoothing_lag: a
                .smoothing_lag
                .map_or(c.estimator.smoothing_lag_frames, usize::from),
            route,
            calibration_state: a.calibration_state.or(c.estimator.calibration_state),
        })
    }
}

/// The service and the ports and files it is wired to.
struct Worker {
    service: EstimatorService,
    outlet: Outlet<ForceEstimate>,
    record: Option<EstimateWriter<Box<dyn Write>>>,
    epoch: u64,
    last_publish: std::time::Instant,
}

impl Worker {
    /// Stamp and publish; `true` when every subscriber took it.
    fn send(&mut self, mut e: ForceEstimate) -> Result<bool> {
        e.estimator_epoch = self.epoch;
        if self.outlet.backpressure() == Backpressure::Lossless {
            e.flags |= EstimateFlags::LOSSLESS.bits();
        }
        e.publish_ns = monotonic_ns();
        let subscribers = self.outlet.subscribers();
        let delivered = self.outlet.send(e)? >= subscribers;
        self.last_publish = std::time::Instant::now();
        Ok(delivered)
    }

    /// Publish a heartbeat when nothing was published for `period`.
    fn heartbeat_if_quiet(&mut self, period: std::time::Duration) -> Result<()> {
        if self.last_publish.elapsed() < period {
            return Ok(());
        }
        let hb = self.service.heartbeat();
        if !self.send(hb)? {
            self.service.count_undelivered_signal();
        }
        Ok(())
    }

    fn on_frame(&mut self, frame: &SensorFrame) -> Result<()> {
        let receive_ns = monotonic_ns();
        let step = self
            .service
            .on_frame(frame)
            .context("the smoother of this filter")?;
        if let Some(source) = step.source {
            if source.restart {
                eprintln!(
                    "estimator: frame source restarted (new epoch); the filter re-initialises on the sequence restart"
                );
            }
            // Backpressure follows the source: a lossless replay is waited for at every hop.
            self.outlet.set_backpressure(if source.lossless {
                Backpressure::Lossless
            } else {
                Backpressure::Live
            });
        }
        match step.output {
            FrameOutput::Rejected => Ok(()),
            FrameOutput::EndOfStream(eos) => {
                if !self.send(eos)? {
                    self.service.count_undelivered_signal();
                }
                Ok(())
            }
            FrameOutput::Estimate(mut e) => {
                if let Some(w) = self.record.as_mut() {
                    w.write(&e).context("writing --record")?;
                }
                e.frame_publish_ns = frame.publish_ns;
                e.receive_ns = receive_ns;
                let delivered = self.send(e)?;
                self.service.count_published(delivered);
                Ok(())
            }
        }
    }
}

pub fn run(a: RunArgs) -> Result<()> {
    let a = Settings::new(a)?;
    os::apply_process_settings("estimator", a.cpu, a.realtime);
    let node = create_node("estimator")?;
    let outlet: Outlet<ForceEstimate> = Outlet::open(
        &node,
        &a.vehicle_id,
        Stream::Estimates,
        a.estimates_buffer,
        Backpressure::Live,
    )?;
    if a.wait_subscribers > 0
        && !outlet.wait_for_subscribers(
            &node,
            a.wait_subscribers,
            std::time::Duration::from_secs(30),
        )
    {
        return Err(anyhow!("no estimate subscriber within 30 s"));
    }
    let inlet: Inlet<SensorFrame> =
        Inlet::open(&node, &a.vehicle_id, Stream::Frames, a.frames_buffer)?;
    let record = match &a.record {
        Some(path) => {
            let path = path.to_string_lossy();
            let w = run_files::create_output(&path)
                .with_context(|| format!("{path}: cannot create"))?;
            Some(EstimateWriter::new(w).with_context(|| format!("{path}: cannot write"))?)
        }
        None => None,
    };
    let mut worker = Worker {
        service: EstimatorService::new(StageSettings {
            params: a.params.clone(),
            tuning: a.tuning.clone(),
            frame_period_s: 1.0 / a.rate,
            smoothing_lag: a.smoothing_lag,
            route: a.route.clone(),
        })
        .with_carried_radii(&match &a.calibration_state {
            Some(path) => crate::calibration_file::load(path)?,
            None => [None; vehicle_model::N_WHEELSETS],
        }),
        outlet,
        record,
        epoch: monotonic_ns(),
        last_publish: std::time::Instant::now(),
    };
    let heartbeat = std::time::Duration::from_millis(a.heartbeat_ms.max(1));
    let started = std::time::Instant::now();
    let mut failure: Option<anyhow::Error> = None;
    let drain = |worker: &mut Worker, failure: &mut Option<anyhow::Error>| -> bool {
        if let Err(e) = inlet.drain(|f| {
            if failure.is_none()
                && let Err(e) = worker.on_frame(f)
            {
                *failure = Some(e);
            }
        }) {
            *failure = Some(e.into());
        }
        failure.is_none() && !(a.exit_on_eos && worker.service.end_of_stream())
    };
    if a.spin {
        while !event_loop::termination_requested() && drain(&mut worker, &mut failure) {
            if let Err(e) = worker.heartbeat_if_quiet(heartbeat) {
                failure = Some(e);
                break;
            }
            std::hint::spin_loop();
        }
    } else {
        event_loop::run(inlet.listener(), &[heartbeat], |wake| {
            // Drain on the heartbeat tick too: a wake-up missed for any reason then costs
            // one heartbeat period, never the run.
            if wake.any() && !drain(&mut worker, &mut failure) {
                return Flow::Stop;
            }
            if wake.tick(0)
                && let Err(e) = worker.heartbeat_if_quiet(heartbeat)
            {
                failure = Some(e);
                return Flow::Stop;
            }
            Flow::Continue
        })?;
    }
    if let Some(e) = failure {
        return Err(e);
    }
    if let Some(w) = worker.record.take() {
        w.finish().context("writing --record")?;
    }
    if let Some(path) = &a.calibration_state {
        crate::calibration_file::save(path, worker.service.stage())?;
    }
    let c = worker.service.counters();
    let cpu_s = os::process_cpu_us() as f64 / 1e6;
    eprintln!("{}", c.summary_line(cpu_s, started.elapsed().as_secs_f64()));
    if let Some(path) = &a.summary_json {
        let mut v = serde_json::to_value(c)?;
        v["process"] = "estimator".into();
        v["cpu_s"] = cpu_s.into();
        v["peak_rss_kib"] = os::peak_rss_kib().into();
        std::fs::write(path, v.to_string())
            .with_context(|| format!("{}: cannot write", path.display()))?;
    }
    Ok(())
}
