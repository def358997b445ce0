//! `sensor-gateway run`: publish frames into shared memory.

use std::io::BufRead;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use iceoryx2_bb_posix::signal::SignalHandler;
use run_files::{FrameReader, open_input};
use sensor_gateway::inputs::load_scenario;
use shm_types::ipc::{Outlet, create_node};
use shm_types::{FRAME_END_OF_STREAM, SensorFrame, Stream, monotonic_ns, os};
use vehicle_model::sensors::Frame;
use vehicle_model::{SensorSet, Simulation};

/// Options of `sensor-gateway run`.
#[derive(clap::Args, Debug, Clone)]
pub struct RunArgs {
    /// Frame source: `sim:<scenario preset or file>`, a frames CSV file, or `-` for stdin.
    #[arg(long)]
    pub source: String,
    /// Pace: `realtime`, `max` (as fast as the estimator takes them), or a speed-up factor.
    /// Default: realtime for `sim:`, max for files, as-it-arrives for stdin.
    #[arg(long)]
    pub pace: Option<String>,
    /// Duration of a simulated source (s); default the scenario's.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Seed of a simulated source.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Frame rate of a simulated source (Hz); default the scenario's (1000).
    #[arg(long)]
    pub rate: Option<f64>,
    /// Sensor set of a simulated source: full-state or inertial (default: the scenario's).
    #[arg(long)]
    pub sensors: Option<String>,
    /// Vehicle id: services are `train/<id>/…`.
    #[arg(long, default_value = "1")]
    pub vehicle_id: String,
    /// Pin the process to this CPU core.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Wait for this many frame subscribers before the first frame (s of patience: 30).
    #[arg(long, default_value_t = 0)]
    pub wait_subscribers: usize,
    /// Policy for bad rows of a file: `stop` (default) or `skip` (count and go on).
    #[arg(long, default_value = "stop")]
    pub on_bad_row: String,
    /// Write the final counters as JSON to this file.
    #[arg(long)]
    pub summary_json: Option<String>,
}

#[derive(Debug, Default, serde::Serialize)]
struct Counters {
    published: u64,
    undelivered: u64,
    rejected_rows: u64,
    stopped_by_signal: bool,
}

enum Source {
    Sim(Box<Simulation>, SensorSet),
    File(FrameReader<Box<dyn BufRead>>),
}

impl Source {
    fn sensors(&self) -> SensorSet {
        match self {
            Source::Sim(_, s) => *s,
            Source::File(r) => r.sensors(),
        }
    }
}

pub fn run(a: RunArgs) -> Result<()> {
    let skip_bad = match a.on_bad_row.as_str() {
        "stop" => false,
        "skip" => true,
        other => bail!("--on-bad-row: `{other}` is neither stop nor skip"),
    };
    let (mut source, live_default, is_stdin) = if let Some(spec) = a.source.strip_prefix("sim:") {
        let (mut scenario, params) = load_scenario(spec)?;
        if let Some(s) = a.seed {
            scenario.seed = s;
        }
        if let Some(r) = a.rate {
            scenario.rate = r;
            scenario.validate().context("--rate")?;
        }
        if let Some(s) = &a.sensors {
            scenario.sensors.set = SensorSet::from_name(s).context("--sensors")?;
        }
        let duration = a.duration.unwrap_or(scenario.duration);
        let set = scenario.sensors.set;
        (
            Source::Sim(
                Box::new(Simulation::new(&params, &scenario, duration)?),
                set,
            ),
            true,
            false,
        )
    } else {
        let (input, name) =
            open_input(&a.source).with_context(|| format!("{}: cannot open", a.source))?;
        (
            Source::File(FrameReader::new(input, &name)?),
            false,
            a.source == "-",
        )
    };
    // Pace: None = as fast as possible.
    let factor: Option<f64> = match a.pace.as_deref() {
        None if live_default => Some(1.0),
        None | Some("max") => None,
        Some("realtime") => Some(1.0),
        Some(x) => Some(
            x.parse::<f64>()
                .ok()
                .filter(|f| *f > 0.0)
                .with_context(|| {
                    format!("--pace: `{x}` is not realtime, max or a positive factor")
                })?,
        ),
    };
    // A live source never blocks on a slow consumer; a replay applies backpressure.
    let live = is_stdin || (live_default && factor.is_some());
    let block_when_full = !live;
    if let Some(cpu) = a.cpu
        && let Err(e) = os::pin_to_cpu(cpu)
    {
        eprintln!("sensor-gateway: warning: {e}");
    }
    let node = create_node("sensor-gateway")?;
    let outlet: Outlet<SensorFrame> =
        Outlet::open(&node, &a.vehicle_id, Stream::Frames, block_when_full)?;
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
    let mut counters = Counters::default();
    let start = Instant::now();
    let mut t0: Option<f64> = None;
    let mut last =
        SensorFrame::from_frame(&Frame::new(0, 0.0, f64::NAN, f64::NAN, &[]), sensors, epoch);
    loop {
        if SignalHandler::termination_requested() {
            counters.stopped_by_signal = true;
            break;
        }
        let frame = match &mut source {
            Source::Sim(sim, _) => match sim.next() {
                Some(s) => Frame::new(s.seq, s.t, s.speed, s.position, s.channel_values()),
                None => break,
            },
            Source::File(r) => match r.next_frame() {
                None => break,
                Some(Ok(rec)) => rec.frame,
                Some(Err(e)) if skip_bad && !e.is_fatal() => {
                    counters.rejected_rows += 1;
                    eprintln!("sensor-gateway: skipped: {e}");
                    continue;
                }
                Some(Err(e)) => return Err(e.into()),
            },
        };
        if let Some(f) = factor {
            let base = *t0.get_or_insert(frame.t);
            let due = Duration::from_secs_f64(((frame.t - base) / f).max(0.0));
            let now = start.elapsed();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
        let mut wire = SensorFrame::from_frame(&frame, sensors, epoch);
        wire.publish_ns = monotonic_ns();
        let subscribers = outlet.subscribers();
        let delivered = outlet.send(wire)?;
        counters.published += 1;
        if delivered < subscribers {
            counters.undelivered += 1;
        }
        last = wire;
    }
    // End of stream: lets the estimator (and the monitor after it) finish cleanly.
    if !counters.stopped_by_signal {
        let mut eos = last;
        eos.flags = FRAME_END_OF_STREAM;
        eos.publish_ns = monotonic_ns();
        outlet.send(eos)?;
    }
    let cpu_s = os::process_cpu_us() as f64 / 1e6;
    eprintln!(
        "sensor-gateway: published {} frames ({} not delivered to every subscriber), rejected {} rows, {:.1} s, CPU {:.2} s",
        counters.published,
        counters.undelivered,
        counters.rejected_rows,
        start.elapsed().as_secs_f64(),
        cpu_s
    );
    if let Some(path) = &a.summary_json {
        let mut v = serde_json::to_value(&counters)?;
        v["process"] = "sensor-gateway".into();
        v["cpu_s"] = cpu_s.into();
        v["peak_rss_kib"] = os::peak_rss_kib().into();
        std::fs::write(path, v.to_string()).with_context(|| format!("{path}: cannot write"))?;
    }
    Ok(())
}
