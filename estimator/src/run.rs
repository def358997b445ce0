//! `estimator run`: the filter on frames from shared memory, estimates back into it.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result, anyhow};
use estimator::estimate::{estimate_columns, push_csv_row};
use estimator::{FilterDesign, KalmanFilter, Tuning};
use iceoryx2::prelude::*;
use iceoryx2_bb_posix::signal::SignalHandler;
use sensor_gateway::inputs::load_params;
use shm_types::ipc::{Inlet, Outlet, create_node};
use shm_types::{
    ESTIMATE_END_OF_STREAM, ESTIMATE_HEARTBEAT, FRAME_END_OF_STREAM, ForceEstimate, SensorFrame,
    Stream, WIRE_VERSION, monotonic_ns, os,
};
use vehicle_model::{NoiseSigmas, SensorSet, VehicleParams};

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
}

struct Worker {
    params: VehicleParams,
    tuning: Option<Tuning>,
    dt: f64,
    filter: Option<(SensorSet, KalmanFilter)>,
    outlet: Outlet<ForceEstimate>,
    record: Option<(Box<dyn Write>, String)>,
    counters: Counters,
    epoch: u64,
    source_epoch: Option<u64>,
    end_of_stream: bool,
    last_publish: std::time::Instant,
    last_seq: u64,
}

impl Worker {
    /// Publish a heartbeat when nothing was published for `period`.
    fn heartbeat_if_quiet(&mut self, period: std::time::Duration) -> Result<()> {
        if self.last_publish.elapsed() < period {
            return Ok(());
        }
        let mut hb = ForceEstimate {
            flags: ESTIMATE_HEARTBEAT,
            ..zero_estimate(self.epoch)
        };
        hb.seq = self.last_seq;
        hb.frames_received = self.counters.frames_received;
        hb.publish_ns = monotonic_ns();
        self.outlet.send(hb)?;
        self.counters.heartbeats += 1;
        self.last_publish = std::time::Instant::now();
        Ok(())
    }

    fn on_frame(&mut self, frame: &SensorFrame) -> Result<()> {
        let receive_ns = monotonic_ns();
        if frame.flags & FRAME_END_OF_STREAM != 0 {
            self.end_of_stream = true;
            let mut eos = ForceEstimate {
                flags: ESTIMATE_END_OF_STREAM,
                ..zero_estimate(self.epoch)
            };
            eos.seq = frame.seq;
            eos.t = frame.t;
            eos.publish_ns = monotonic_ns();
            self.outlet.send(eos)?;
            return Ok(());
        }
        self.counters.frames_received += 1;
        if self.source_epoch.is_some_and(|e| e != frame.source_epoch) {
            self.counters.source_restarts += 1;
            eprintln!(
                "estimator: frame source restarted (new epoch); the filter re-initialises on the sequence restart"
            );
        }
        self.source_epoch = Some(frame.source_epoch);
        let (f, set) = frame.to_frame();
        let Some(set) = set.filter(|_| frame.version == WIRE_VERSION) else {
            self.counters.frames_rejected += 1;
            return Ok(());
        };
        if self.filter.as_ref().is_none_or(|(s, _)| *s != set) {
            let tuning = self
                .tuning
                .clone()
                .unwrap_or_else(|| Tuning::for_sensors(set));
            let design =
                FilterDesign::new(&self.params, &tuning, set, &NoiseSigmas::default(), self.dt);
            self.filter = Some((set, KalmanFilter::new(&design)));
        }
        let (_, filter) = self.filter.as_mut().expect("built above");
        let e = filter.step(&f);
        self.counters.frames_estimated += 1;
        self.counters.frames_missing = e.counters.gap_frames;
        let mut wire = estimator::wire::to_wire(&e, frame.publish_ns, receive_ns, self.epoch);
        wire.publish_ns = monotonic_ns();
        self.last_publish = std::time::Instant::now();
        self.last_seq = e.seq;
        let subscribers = self.outlet.subscribers();
        if self.outlet.send(wire)? < subscribers {
            self.counters.estimates_undelivered += 1;
        }
        self.counters.estimates_published += 1;
        if let Some((w, line)) = self.record.as_mut() {
            line.clear();
            push_csv_row(line, &e);
            w.write_all(line.as_bytes()).context("writing --record")?;
        }
        Ok(())
    }
}

fn zero_estimate(epoch: u64) -> ForceEstimate {
    ForceEstimate {
        version: WIRE_VERSION,
        health: 0,
        seq: 0,
        t: 0.0,
        frame_publish_ns: 0,
        receive_ns: 0,
        publish_ns: 0,
        speed: f64::NAN,
        position: f64::NAN,
        force: [0.0; 4],
        moment: [0.0; 4],
        force_sd: [0.0; 4],
        moment_sd: [0.0; 4],
        creepage: [0.0; 4],
        states: [0.0; 28],
        frames_received: 0,
        frames_missing: 0,
        channels_rejected: 0,
        resets: 0,
        flags: 0,
        reserved: 0,
        estimator_epoch: epoch,
    }
}

pub fn run(a: RunArgs) -> Result<()> {
    let a = Settings::new(a)?;
    let (params, tuning) = (a.params.clone(), a.tuning.clone());
    if let Some(cpu) = a.cpu
        && let Err(e) = os::pin_to_cpu(cpu)
    {
        eprintln!("estimator: warning: {e}");
    }
    if let Some(prio) = a.realtime {
        for r in [os::set_realtime(prio), os::lock_memory()] {
            if let Err(e) = r {
                eprintln!("estimator: warning: {e} (continuing without)");
            }
        }
    }
    let node = create_node("estimator")?;
    let outlet: Outlet<ForceEstimate> = Outlet::open(
        &node,
        &a.vehicle_id,
        Stream::Estimates,
        a.estimates_buffer,
        false,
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
            let mut w = run_files::create_output(&path)
                .with_context(|| format!("{path}: cannot create"))?;
            writeln!(w, "{}", estimate_columns().join(","))?;
            Some((w, String::with_capacity(4096)))
        }
        None => None,
    };
    let mut worker = Worker {
        params,
        tuning,
        dt: 1.0 / a.rate,
        filter: None,
        outlet,
        record,
        counters: Counters::default(),
        epoch: monotonic_ns(),
        source_epoch: None,
        end_of_stream: false,
        last_publish: std::time::Instant::now(),
        last_seq: 0,
    };
    let heartbeat = std::time::Duration::from_millis(a.heartbeat_ms.max(1));
    let mut beat_failure: Option<anyhow::Error> = None;
    let started = std::time::Instant::now();
    let mut failure: Option<anyhow::Error> = None;
    let mut drain = |worker: &mut Worker| -> bool {
        if let Err(e) = inlet.drain(|f| {
            if failure.is_none()
                && let Err(e) = worker.on_frame(f)
            {
                failure = Some(e);
            }
        }) {
            failure = Some(e.into());
        }
        failure.is_none() && !(a.exit_on_eos && worker.end_of_stream)
    };
    if a.spin {
        while !SignalHandler::termination_requested() && drain(&mut worker) {
            worker.heartbeat_if_quiet(heartbeat)?;
            std::hint::spin_loop();
        }
    } else {
        let waitset = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| anyhow!("WaitSet: {e:?}"))?;
        let guard = waitset
            .attach_notification(inlet.listener())
            .map_err(|e| anyhow!("WaitSet attach: {e:?}"))?;
        let tick = waitset
            .attach_interval(heartbeat)
            .map_err(|e| anyhow!("WaitSet interval: {e:?}"))?;
        waitset
            .wait_and_process(|id| {
                // Drain on the heartbeat tick too: a wake-up missed for any reason then costs
                // one heartbeat period, never the run.
                if (id.has_event_from(&guard) || id.has_event_from(&tick)) && !drain(&mut worker) {
                    return CallbackProgression::Stop;
                }
                if id.has_event_from(&tick)
                    && let Err(e) = worker.heartbeat_if_quiet(heartbeat)
                {
                    beat_failure = Some(e);
                    return CallbackProgression::Stop;
                }
                CallbackProgression::Continue
            })
            .map_err(|e| anyhow!("WaitSet: {e:?}"))?;
    }
    if let Some(e) = failure {
        return Err(e);
    }
    if let Some(e) = beat_failure.take() {
        return Err(e);
    }
    if let Some((w, _)) = worker.record.as_mut() {
        w.flush()?;
    }
    let c = &worker.counters;
    let cpu_s = os::process_cpu_us() as f64 / 1e6;
    eprintln!(
        "estimator: received {} frames, estimated {}, missing {}, rejected {}; published {} estimates ({} not delivered to every subscriber); CPU {:.2} s in {:.1} s",
        c.frames_received,
        c.frames_estimated,
        c.frames_missing,
        c.frames_rejected,
        c.estimates_published,
        c.estimates_undelivered,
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
