//! Where `sensor-gateway run` takes its frames from, at what pace, and how it delivers them:
//! the gateway's work per frame without shared memory, in pieces a test can call. The
//! process shell opens the outlet, sleeps, stamps and sends.

use std::io::BufRead;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use pipeline_config::{load_route, load_scenario};
use run_files::{FileError, FrameReader, open_input};
use shm_types::{FrameFlags, SensorFrame};
use vehicle_model::route_simulation::{RouteRun, RouteSimulation};
use vehicle_model::sensors::Frame;
use vehicle_model::{SensorSet, Simulation, VehicleParams};

/// A simulated source's options beyond its scenario: each overrides the scenario's.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SimulationOverrides {
    /// Seed.
    pub seed: Option<u64>,
    /// Frame rate (Hz).
    pub rate: Option<f64>,
    /// Sensor set name.
    pub sensors: Option<String>,
    /// Duration (s).
    pub duration: Option<f64>,
}

/// The frames of a simulated vehicle or of a recorded file.
pub enum FrameSource {
    /// A live simulated vehicle.
    Simulation(Box<Simulation>, SensorSet),
    /// A live simulated vehicle running a route.
    Route(Box<RouteSimulation>, SensorSet),
    /// A frames CSV file (or stdin).
    File {
        /// The reader.
        reader: FrameReader<Box<dyn BufRead>>,
        /// The file is stdin: a live source whatever its pace.
        stdin: bool,
    },
}

/// What the source gave next.
// A frame (48 channels) per call on the publishing path: boxing it would allocate per frame.
#[allow(clippy::large_enum_variant)]
pub enum Next {
    /// A frame to publish.
    Frame(Frame),
    /// A bad row skipped under `skip` (counted by the caller, reported with file and line).
    Skipped(FileError),
    /// The source has no more frames.
    End,
}

impl FrameSource {
    /// Open `spec`: `sim:<scenario preset or file>`, `route:<route preset or file>` or a
    /// frames file (`-`: stdin). A route runs the `ward2011` vehicle as
    /// [`RouteRun::standard`] does, with the `onboard` sensors unless `sim.sensors` says
    /// otherwise (what a service train carries), until the train stops at the route's end.
    pub fn open(spec: &str, sim: &SimulationOverrides) -> Result<Self> {
        if let Some(route) = spec.strip_prefix("route:") {
            let route = load_route(route)?;
            let mut run = RouteRun {
                sensors: SensorSet::Onboard,
                duration: sim.duration,
                ..RouteRun::standard(route)
            };
            if let Some(s) = sim.seed {
                run.seed = s;
            }
            if let Some(r) = sim.rate {
                run.rate = r;
            }
            if let Some(s) = &sim.sensors {
                run.sensors = SensorSet::from_name(s).context("--sensors")?;
            }
            let simulation = RouteSimulation::new(&VehicleParams::ward2011(), &run)
                .with_context(|| format!("{spec}: cannot run"))?;
            return Ok(FrameSource::Route(Box::new(simulation), run.sensors));
        }
        if let Some(scenario) = spec.strip_prefix("sim:") {
            let (mut scenario, params) = load_scenario(scenario)?;
            if let Some(s) = sim.seed {
                scenario.seed = s;
            }
            if let Some(r) = sim.rate {
                scenario.rate = r;
                scenario.validate().context("--rate")?;
            }
            if let Some(s) = &sim.sensors {
                scenario.sensors.set = SensorSet::from_name(s).context("--sensors")?;
            }
            let duration = sim.duration.unwrap_or(scenario.duration);
            let set = scenario.sensors.set;
            let simulation = Simulation::new(&params, &scenario, duration)?;
            return Ok(FrameSource::Simulation(Box::new(simulation), set));
        }
        let (input, name) = open_input(spec).with_context(|| format!("{spec}: cannot open"))?;
        let reader = FrameReader::new(input, &name)?;
        if let Some(report) = reader.missing_report() {
            eprintln!("sensor-gateway: {report}");
        }
        Ok(FrameSource::File {
            reader,
            stdin: spec == "-",
        })
    }

    /// A source reading frames from `input`, named `name` in errors.
    pub fn reader(input: Box<dyn BufRead>, name: &str) -> Result<Self> {
        Ok(FrameSource::File {
            reader: FrameReader::new(input, name)?,
            stdin: false,
        })
    }

    /// The sensor set of its frames.
    pub fn sensors(&self) -> SensorSet {
        match self {
            FrameSource::Simulation(_, s) | FrameSource::Route(_, s) => *s,
            FrameSource::File { reader, .. } => reader.sensors(),
        }
    }

    /// The next frame. A bad row is an error, or with `skip_bad` skipped (a fatal one, such
    /// as a read error or an over-long line, is an error still).
    pub fn next_frame(&mut self, skip_bad: bool) -> Result<Next> {
        match self {
            FrameSource::Simulation(sim, _) => {
                Ok(sim.next().map_or(Next::End, |s| Next::Frame(s.frame())))
            }
            FrameSource::Route(sim, _) => {
                Ok(sim.next().map_or(Next::End, |s| Next::Frame(s.frame())))
            }
            FrameSource::File { reader, .. } => match reader.next_frame() {
                None => Ok(Next::End),
                Some(Ok(rec)) => Ok(Next::Frame(rec.frame)),
                Some(Err(e)) if skip_bad && !e.is_fatal() => Ok(Next::Skipped(e)),
                Some(Err(e)) => Err(e.into()),
            },
        }
    }

    /// The pace when none is asked for: real time for a simulation, as fast as taken for a
    /// file, as it arrives for stdin.
    pub fn default_pace(&self) -> Pace {
        match self {
            FrameSource::Simulation(..) | FrameSource::Route(..) => Pace::Factor(1.0),
            FrameSource::File { .. } => Pace::Max,
        }
    }

    /// How its frames are delivered at `pace`: a live source (a simulation in real time or
    /// faster than nothing, stdin) never blocks on a slow consumer; a replay waits for every
    /// subscriber and marks its frames [`FrameFlags::LOSSLESS`] so every hop after it waits.
    pub fn delivery(&self, pace: Pace) -> Delivery {
        let live = match self {
            FrameSource::Simulation(..) | FrameSource::Route(..) => pace != Pace::Max,
            FrameSource::File { stdin, .. } => *stdin,
        };
        if live {
            Delivery::Live
        } else {
            Delivery::Lossless
        }
    }
}

/// Live or lossless delivery.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Delivery {
    /// Never block: a full subscriber buffer loses its oldest frame.
    Live,
    /// Wait for every subscriber.
    Lossless,
}

impl Delivery {
    /// The flags every frame carries.
    pub fn flags(self) -> FrameFlags {
        match self {
            Delivery::Live => FrameFlags::empty(),
            Delivery::Lossless => FrameFlags::LOSSLESS,
        }
    }
}

/// How fast frames are published.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pace {
    /// As fast as the consumers take them.
    Max,
    /// At this multiple of real time.
    Factor(f64),
}

impl Pace {
    /// `realtime`, `max` or a positive factor; `None`: `default`.
    pub fn parse(spec: Option<&str>, default: Pace) -> Result<Pace> {
        match spec {
            None => Ok(default),
            Some("max") => Ok(Pace::Max),
            Some("realtime") => Ok(Pace::Factor(1.0)),
            Some(x) => match x.parse::<f64>() {
                Ok(f) if f > 0.0 && f.is_finite() => Ok(Pace::Factor(f)),
                _ => bail!("--pace: `{x}` is not realtime, max or a positive factor"),
            },
        }
    }
}

/// When each frame is due at a pace: frame times from the first frame's, divided by the
/// factor.
#[derive(Clone, Copy, Debug)]
pub struct Pacer {
    pace: Pace,
    t0: Option<f64>,
}

impl Pacer {
    /// A pacer for `pace`.
    pub fn new(pace: Pace) -> Self {
        Pacer { pace, t0: None }
    }

    /// How long to wait before publishing a frame of sample time `t` (s), `elapsed` after
    /// the start; `None`: publish now.
    pub fn wait(&mut self, t: f64, elapsed: Duration) -> Option<Duration> {
        let Pace::Factor(f) = self.pace else {
            return None;
        };
        let base = *self.t0.get_or_insert(t);
        let due = Duration::from_secs_f64(((t - base) / f).max(0.0));
        (due > elapsed).then(|| due - elapsed)
    }
}

/// What the gateway counted (the `--summary-json` object, with `process`, `cpu_s` and
/// `peak_rss_kib` added by the shell).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct GatewayCounters {
    /// Frames published.
    pub published: u64,
    /// Frames some subscriber did not get (a live hop's full buffer).
    pub undelivered: u64,
    /// Bad rows skipped.
    pub rejected_rows: u64,
    /// A signal stopped the run before the source's end (no end-of-stream sent).
    pub stopped_by_signal: bool,
}

impl GatewayCounters {
    /// The one-line report at exit.
    pub fn summary_line(&self, run_s: f64, cpu_s: f64) -> String {
        format!(
            "sensor-gateway: published {} frames ({} not delivered to every subscriber), rejected {} rows, {run_s:.1} s, CPU {cpu_s:.2} s",
            self.published, self.undelivered, self.rejected_rows
        )
    }
}

/// The end-of-stream frame after `last` (a copy of it, flagged): lets the estimator and the
/// monitor after it finish cleanly.
pub fn end_of_stream(last: &SensorFrame, delivery: Delivery) -> SensorFrame {
    let mut eos = *last;
    eos.flags = (delivery.flags() | FrameFlags::END_OF_STREAM).bits();
    eos
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(text: &str) -> FrameSource {
        let input: Box<dyn BufRead> = Box::new(std::io::Cursor::new(text.as_bytes().to_vec()));
        FrameSource::reader(input, "frames.csv").unwrap()
    }

    #[test]
    fn paces_parse_and_pace_frames_by_their_sample_times() {
        assert_eq!(Pace::parse(None, Pace::Max).unwrap(), Pace::Max);
        assert_eq!(
            Pace::parse(Some("realtime"), Pace::Max).unwrap(),
            Pace::Factor(1.0)
        );
        assert_eq!(
            Pace::parse(Some("4"), Pace::Max).unwrap(),
            Pace::Factor(4.0)
        );
        for bad in ["0", "-1", "fast", "inf"] {
            let e = Pace::parse(Some(bad), Pace::Max).unwrap_err().to_string();
            assert!(e.contains(&format!("`{bad}`")), "{e}");
        }
        let mut p = Pacer::new(Pace::Factor(2.0));
        assert_eq!(
            p.wait(10.0, Duration::ZERO),
            None,
            "the first frame is due now"
        );
        assert_eq!(
            p.wait(11.0, Duration::from_millis(100)),
            Some(Duration::from_millis(400))
        );
        assert_eq!(
            p.wait(11.0, Duration::from_secs(1)),
            None,
            "late: publish now"
        );
        assert_eq!(Pacer::new(Pace::Max).wait(5.0, Duration::ZERO), None);
    }

    #[test]
    fn a_file_replays_lossless_a_simulation_live_and_bad_rows_skip_only_when_asked() {
        let short = SimulationOverrides {
            duration: Some(0.002),
            ..SimulationOverrides::default()
        };
        let mut sim = FrameSource::open("sim:dry", &short).unwrap();
        let mut w = run_files::FrameWriter::new(Vec::new(), sim.sensors()).unwrap();
        while let Next::Frame(f) = sim.next_frame(false).unwrap() {
            w.write(&f).unwrap();
        }
        let good = String::from_utf8(w.finish().unwrap()).unwrap();
        assert_eq!(good.lines().count(), 4, "header and three frames");
        // Line 3 (the second frame) gets a bad time.
        let text: String = good
            .lines()
            .enumerate()
            .map(|(i, l)| match i {
                2 => format!("x{}\n", &l[l.find(',').unwrap()..]),
                _ => format!("{l}\n"),
            })
            .collect();
        let text = text.as_str();
        let mut f = file(text);
        assert_eq!(f.default_pace(), Pace::Max);
        assert_eq!(f.delivery(Pace::Max), Delivery::Lossless);
        assert_eq!(f.delivery(Pace::Factor(1.0)), Delivery::Lossless);
        let mut frames = 0;
        let mut skipped = Vec::new();
        loop {
            match f.next_frame(true).unwrap() {
                Next::Frame(_) => frames += 1,
                Next::Skipped(e) => skipped.push(e.to_string()),
                Next::End => break,
            }
        }
        assert_eq!(frames, 2);
        assert_eq!(skipped.len(), 1);
        assert!(skipped[0].contains("frames.csv:3"), "{}", skipped[0]);
        let mut strict = file(text);
        assert!(matches!(strict.next_frame(false).unwrap(), Next::Frame(_)));
        assert!(strict.next_frame(false).is_err());

        assert_eq!(sim.default_pace(), Pace::Factor(1.0));
        assert_eq!(sim.delivery(Pace::Factor(1.0)), Delivery::Live);
        assert_eq!(sim.delivery(Pace::Max), Delivery::Lossless);
        let last = Frame::new(0, 0.0, f64::NAN, f64::NAN, &[]).to_wire(
            SensorSet::FullState,
            1,
            FrameFlags::LOSSLESS,
        );
        let eos = end_of_stream(&last, Delivery::Lossless);
        assert!(
            eos.flags()
                .contains(FrameFlags::LOSSLESS | FrameFlags::END_OF_STREAM)
        );
    }

    #[test]
    fn a_route_source_runs_live_with_the_onboard_sensors_and_names_a_bad_route() {
        let short = SimulationOverrides {
            duration: Some(0.002),
            ..SimulationOverrides::default()
        };
        let mut route = FrameSource::open("route:demo", &short).unwrap();
        assert_eq!(route.sensors(), SensorSet::Onboard);
        assert_eq!(route.default_pace(), Pace::Factor(1.0));
        assert_eq!(route.delivery(Pace::Factor(1.0)), Delivery::Live);
        let mut frames = 0;
        while let Next::Frame(f) = route.next_frame(false).unwrap() {
            assert!(f.speed.is_nan(), "an onboard frame has no true speed");
            frames += 1;
        }
        assert_eq!(frames, 3);
        let full = SimulationOverrides {
            sensors: Some("full-state".into()),
            ..short.clone()
        };
        let s = FrameSource::open("route:line", &full).unwrap();
        assert_eq!(s.sensors(), SensorSet::FullState);
        let e = FrameSource::open("route:nowhere", &short).err().unwrap();
        assert!(format!("{e:#}").contains("nowhere"), "{e:#}");
    }
}
