//! `estimator run`: the filter on frames from shared memory, estimates back into it.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result, anyhow};
use estimator::{EstimatorStage, StageSettings, Tuning};
use pipeline_config::load_params;
use run_files::EstimateWriter;
use runtime::event_loop::{self, Flow};
use runtime::ipc::{Backpressure, Inlet, Outlet, create_node};
use runtime::{monotonic_ns, os};
use shm_types::{EstimateFlags, ForceEstimate, FrameFlags, SensorFrame, Stream};
use vehicle_model::VehicleParams;
use vehicle_model::sensors::Frame;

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
        })
    }
}

#[derive(Default, serde::Serialize)]
struct Counters {
    frames_received: u64,
    frames_estimated: u64,
    frames_missing: u64,
    frames_rejected: u64,
    estimates_published: u64,
    estimates_undelivered: u64,
    source_restarts: u64,
    heartbeats: u64,
    smoothing_lag_frames: usize,
    frames_off_gain: u64,
    lossless: bool,
}

struct Worker {
    stage: EstimatorStage,
    outlet: Outlet<ForceEstimate>,
    record: Option<EstimateWriter<Box<dyn Write>>>,
    counters: Counters,
    epoch: u64,
    source_epoch: Option<u64>,
    end_of_stream: bool,
    last_publish: std::time::Instant,
    last_seq: u64,
}

impl Worker {
    /// Flags every estimate of the current source carries.
    fn flags(&self) -> EstimateFlags {
        match self.outlet.backpressure() {
            Backpressure::Lossless => EstimateFlags::LOSSLESS,
            Backpressure::Live => EstimateFlags::empty(),
        }
    }

    fn send(&mut self, mut e: ForceEstimate) -> Result<()> {
        e.estimator_epoch = self.epoch;
        e.flags |= self.flags().bits();
        e.publish_ns = monotonic_ns();
        let subscribers = self.outlet.subscribers();
        if self.outlet.send(e)? < subscribers {
            self.counters.estimates_undelivered += 1;
        }
        self.last_publish = std::time::Instant::now();
        Ok(())
    }

    /// Publish a heartbeat when nothing was published for `period`.
    fn heartbeat_if_quiet(&mut self, period: std::time::Duration) -> Result<()> {
        if self.last_publish.elapsed() < period {
            return Ok(());
        }
        let mut hb = ForceEstimate::signal(EstimateFlags::HEARTBEAT, self.last_seq, f64::NAN, 0);
        hb.frames_received = self.counters.frames_received;
        self.send(hb)?;
        self.counters.heartbeats += 1;
        Ok(())
    }

    fn on_frame(&mut self, frame: &SensorFrame) -> Result<()> {
        let receive_ns = monotonic_ns();
        if frame.flags().contains(FrameFlags::END_OF_STREAM) {
            self.end_of_stream = true;
            let eos = ForceEstimate::signal(EstimateFlags::END_OF_STREAM, frame.seq, frame.t, 0);
            return self.send(eos);
        }
        self.counters.frames_received += 1;
        if self.source_epoch != Some(frame.source_epoch) {
            if self.source_epoch.is_some() {
                self.counters.source_restarts += 1;
                eprintln!(
                    "estimator: frame source restarted (new epoch); the filter re-initialises on the sequence restart"
                );
            }
            // Backpressure follows the source: a lossless replay is waited for at every hop.
            let lossless = frame.flags().contains(FrameFlags::LOSSLESS);
            self.outlet.set_backpressure(if lossless {
                Backpressure::Lossless
            } else {
                Backpressure::Live
            })?;
            self.counters.lossless = lossless;
        }
        self.source_epoch = Some(frame.source_epoch);
        let Ok((f, set)) = Frame::from_wire(frame) else {
            self.counters.frames_rejected += 1;
            return Ok(());
        };
        let mut e = self
            .stage
            .estimate(&f, set)
            .context("the smoother of this filter")?;
        self.counters.frames_estimated += 1;
        self.counters.frames_missing = e.frames_missing;
        self.last_seq = e.seq;
        if let Some(w) = self.record.as_mut() {
            w.write(&e).context("writing --record")?;
        }
        e.frame_publish_ns = frame.publish_ns;
        e.receive_ns = receive_ns;
        self.send(e)?;
        self.counters.estimates_published += 1;
        Ok(())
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
        stage: EstimatorStage::new(StageSettings {
            params: a.params.clone(),
            tuning: a.tuning.clone(),
            frame_period_s: 1.0 / a.rate,
            smoothing_lag: a.smoothing_lag,
        }),
        outlet,
        record,
        counters: Counters {
            smoothing_lag_frames: a.smoothing_lag,
            ..Counters::default()
        },
        epoch: monotonic_ns(),
        source_epoch: None,
        end_of_stream: false,
        last_publish: std::time::Instant::now(),
        last_seq: 0,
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
        failure.is_none() && !(a.exit_on_eos && worker.end_of_stream)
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
    worker.counters.frames_off_gain = worker.stage.off_gain_frames();
    let c = &worker.counters;
    let cpu_s = os::process_cpu_us() as f64 / 1e6;
    eprintln!(
        "estimator: received {} frames, estimated {}, missing {}, rejected {}; published {} estimates ({} not delivered to every subscriber); smoothing lag {} frames, {} frames off its gain; CPU {:.2} s in {:.1} s",
        c.frames_received,
        c.frames_estimated,
        c.frames_missing,
        c.frames_rejected,
        c.estimates_published,
        c.estimates_undelivered,
        c.smoothing_lag_frames,
        c.frames_off_gain,
        cpu_s,
        started.elapsed().as_secs_f64()
    );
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
