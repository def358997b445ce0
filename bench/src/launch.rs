//! Start `sensor-gateway`, `estimator` and `adhesion-monitor` as separate processes, wire
//! them to one vehicle id, wait for the end of the run, stop them cleanly, collect reports.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::rss::RssTrack;
use anyhow::{Context, Result, bail};

/// The three binaries.
pub const BINARIES: [&str; 3] = ["sensor-gateway", "estimator", "adhesion-monitor"];

/// Set by a caller that has built the binaries itself (the tests: `cargo test --workspace`
/// builds every binary), so that the launcher does not run cargo again.
pub const BINARIES_BUILT_ENV: &str = "CREEPFORCE_BINARIES_BUILT";

/// Find the pipeline's binaries next to the running executable. When run through cargo
/// (`cargo run --bin pipeline` builds only the launcher), build them first with the same
/// profile, so a fresh clone works with one command; not when [`BINARIES_BUILT_ENV`] is set
/// (a nested `cargo build -p …` resolves features for those packages alone and rebuilds
/// them next to the test build's).
pub fn locate_binaries() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the running executable")?;
    let dir = exe
        .parent()
        .context("executable has no directory")?
        .to_path_buf();
    if let Ok(cargo) = std::env::var("CARGO")
        && std::env::var_os(BINARIES_BUILT_ENV).is_none()
    {
        let release = dir.file_name().is_some_and(|n| n == "release");
        let mut cmd = Command::new(cargo);
        cmd.args(["build", "-q"]);
        if release {
            cmd.arg("--release");
        }
        for b in BINARIES {
            cmd.args(["-p", b]);
        }
        let status = cmd
            .status()
            .context("running cargo build for the pipeline's binaries")?;
        if !status.success() {
            bail!("building the pipeline's binaries failed");
        }
    }
    for b in BINARIES {
        if !dir.join(b).is_file() {
            bail!(
                "{} not found next to {}: build with `cargo build --release --workspace`",
                b,
                exe.display()
            );
        }
    }
    Ok(dir)
}

/// A running process of the pipeline.
pub struct Proc {
    /// Which binary.
    pub name: &'static str,
    child: Child,
    exit: Option<Option<i32>>,
}

impl Proc {
    /// Start `dir/name args…`. With `stdout_lines`, the child's stdout is read line by line
    /// on a thread and handed to the callback (alerts as they arrive).
    pub fn spawn(
        dir: &Path,
        name: &'static str,
        args: &[String],
        stdout_lines: Option<Box<dyn FnMut(String) + Send>>,
    ) -> Result<Self> {
        Self::spawn_logged(dir, name, args, stdout_lines, None)
    }

    /// As [`Proc::spawn`], with the child's stderr written to `log` when given.
    pub fn spawn_logged(
        dir: &Path,
        name: &'static str,
        args: &[String],
        stdout_lines: Option<Box<dyn FnMut(String) + Send>>,
        log: Option<&Path>,
    ) -> Result<Self> {
        let mut cmd = Command::new(dir.join(name));
        cmd.args(args).stdin(Stdio::null());
        if let Some(path) = log {
            cmd.stderr(
                std::fs::File::create(path)
                    .with_context(|| format!("{}: cannot create", path.display()))?,
            );
        }
        if stdout_lines.is_some() {
            cmd.stdout(Stdio::piped());
        }
        let mut child = cmd.spawn().with_context(|| format!("starting {name}"))?;
        if let (Some(mut f), Some(out)) = (stdout_lines, child.stdout.take()) {
            std::thread::spawn(move || {
                for line in BufReader::new(out).lines().map_while(Result::ok) {
                    f(line);
                }
            });
        }
        Ok(Proc {
            name,
            child,
            exit: None,
        })
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Send a signal (SIGINT, SIGTERM, SIGKILL).
    pub fn signal(&self, sig: i32) {
        // SAFETY: kill on our own child's pid.
        unsafe {
            libc::kill(self.child.id() as i32, sig);
        }
    }

    /// Exited already? Returns its exit code (signal = None).
    pub fn try_exit(&mut self) -> Option<Option<i32>> {
        if self.exit.is_none() {
            self.exit = self.child.try_wait().ok().flatten().map(|s| s.code());
        }
        self.exit
    }

    /// Wait up to `timeout` for exit; then SIGINT, then SIGKILL. Returns the exit code.
    pub fn stop(&mut self, timeout: Duration) -> Option<i32> {
        for (sig, wait) in [
            (0, timeout),
            (libc::SIGINT, Duration::from_secs(5)),
            (libc::SIGKILL, Duration::from_secs(5)),
        ] {
            if sig != 0 {
                self.signal(sig);
            }
            let t0 = Instant::now();
            while t0.elapsed() < wait {
                if let Some(code) = self.try_exit() {
                    return code;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
        }
        self.child.wait().ok().and_then(|s| s.code())
    }
}

/// A process still running when its `Proc` goes (a run given up on an error) is stopped:
/// SIGINT, then SIGKILL after 5 s.
impl Drop for Proc {
    fn drop(&mut self) {
        if self.try_exit().is_none() {
            let _ = self.stop(Duration::ZERO);
        }
    }
}

static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// Catch SIGINT and SIGTERM; [`stop_requested`] then turns true.
pub fn catch_termination() {
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
}

/// Whether SIGINT or SIGTERM arrived since [`catch_termination`].
pub fn stop_requested() -> bool {
    STOP.load(std::sync::atomic::Ordering::SeqCst)
}

/// Read a process's `--summary-json` report.
pub fn read_summary(path: &Path) -> Result<serde_json::Value> {
    let text = std::fs::read_to_string(path).with_context(|| {
        format!(
            "{}: no report (did the process exit cleanly?)",
            path.display()
        )
    })?;
    serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))
}

/// What one pipeline run is.
#[derive(Clone, Debug, Default)]
pub struct PipelineOptions {
    /// Scenario of the simulated vehicle (when no `source`).
    pub scenario: String,
    /// Duration of the simulated run (s); default the scenario's, or a route's whole run.
    pub duration: Option<f64>,
    /// A frames CSV to replay instead, or another gateway source (`route:demo`).
    pub source: Option<String>,
    /// Gateway pace.
    pub pace: Option<String>,
    /// Frame rate of the simulated source (Hz); default the scenario's.
    pub rate: Option<f64>,
    /// Sensor set of the simulated source.
    pub sensors: Option<String>,
    /// Estimator busy-polls.
    pub spin: bool,
    /// Vehicle id (default unique per run).
    pub vehicle_id: Option<String>,
    /// Report directory (default a temporary one).
    pub out_dir: Option<PathBuf>,
    /// RSS growth is measured from this run time on (s; default 60 s, or half the run if
    /// shorter).
    pub rss_warmup_s: Option<f64>,
    /// The route installed in the estimator (its curving inputs); default the route of a
    /// `route:` source, none otherwise.
    pub route: Option<String>,
    /// Run `fleet-uplink` beside the monitor (core 0), to this broker.
    pub uplink: Option<UplinkOptions>,
}

/// The fleet uplink in a pipeline run.
#[derive(Clone, Debug)]
pub struct UplinkOptions {
    /// The broker, `HOST:PORT`.
    pub broker: String,
    /// The fleet (the topics' second level).
    pub fleet: String,
    /// The route id in the messages.
    pub route_id: Option<String>,
}

/// Run the three processes once and return the combined report. `on_alert` gets every alert
/// line as it arrives.
pub fn run_pipeline(
    a: &PipelineOptions,
    on_alert: Box<dyn FnMut(String) + Send>,
) -> Result<serde_json::Value> {
    catch_termination();
    let dir = locate_binaries()?;
    let vehicle = a
        .vehicle_id
        .clone()
        .unwrap_or_else(|| format!("pipeline-{}", std::process::id()));
    let out = a
        .out_dir
        .clone()
        .unwrap_or_else(|| std::env::temp_dir().join(format!("pipeline-{}", std::process::id())));
    std::fs::create_dir_all(&out)?;
    let p = |f: &str| out.join(f).to_string_lossy().into_owned();
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let rate = a.rate.unwrap_or(1000.0).to_string();
    let log = |n: &str| out.join(format!("{n}.log"));
    let installed = a.route.clone().or_else(|| {
        a.source
            .as_deref()
            .and_then(|s| s.strip_prefix("route:"))
            .map(str::to_string)
    });
    let mut mon_args = s(&[
        "run",
        "--vehicle-id",
        &vehicle,
        "--cpu",
        "0",
        "--exit-on-eos",
        "--rate",
        &rate,
        "--alerts",
        &p("alerts.jsonl"),
        "--hist-log",
        &p("latency.hlog"),
        "--summary-json",
        &p("monitor.json"),
    ]);
    if let Some(route) = &installed {
        mon_args.extend(s(&["--route", route]));
    }
    let mut monitor = Proc::spawn_logged(
        &dir,
        "adhesion-monitor",
        &mon_args,
        Some(on_alert),
        Some(&log("adhesion-monitor")),
    )?;
    let mut est_args = s(&[
        "run",
        "--vehicle-id",
        &vehicle,
        "--cpu",
        "1",
        "--exit-on-eos",
        "--wait-subscribers",
        "1",
        "--rate",
        &rate,
        "--summary-json",
        &p("estimator.json"),
    ]);
    if a.spin {
        est_args.push("--spin".into());
    }
    if let Some(route) = &installed {
        est_args.extend(s(&["--route", route]));
    }
    let mut estimator =
        Proc::spawn_logged(&dir, "estimator", &est_args, None, Some(&log("estimator")))?;
    // The uplink subscribes to the monitor's alerts (the monitor gives a late subscriber its
    // history); its queue lives in the report directory.
    let mut uplink = match &a.uplink {
        None => None,
        Some(u) => {
            let mut args = s(&[
                "run",
                "--vehicle-id",
                &vehicle,
                "--broker",
                &u.broker,
                "--fleet",
                &u.fleet,
                "--cpu",
                "0",
                "--queue-dir",
                &p("uplink-queue"),
                "--summary-json",
                &p("uplink.json"),
            ]);
            if let Some(r) = u.route_id.as_ref().or(installed.as_ref()) {
                args.extend(s(&["--route-id", r]));
            }
            Some(Proc::spawn_logged(
                &dir,
                "fleet-uplink",
                &args,
                None,
                Some(&log("fleet-uplink")),
            )?)
        }
    };
    let source = match &a.source {
        Some(f) => f.clone(),
        None => format!("sim:{}", a.scenario),
    };
    let mut gw_args = s(&[
        "run",
        "--vehicle-id",
        &vehicle,
        "--source",
        &source,
        "--cpu",
        "0",
        "--wait-subscribers",
        "1",
        "--summary-json",
        &p("gateway.json"),
    ]);
    // A simulated source (a scenario, or a `route:`) takes the duration and the sensor set;
    // a file has its own.
    let simulated = a
        .source
        .as_deref()
        .is_none_or(|s| s.starts_with("sim:") || s.starts_with("route:"));
    if simulated {
        if let Some(d) = a.duration {
            gw_args.extend(s(&["--duration", &d.to_string()]));
        }
        if let Some(set) = &a.sensors {
            gw_args.extend(s(&["--sensors", set]));
        }
    }
    if let Some(pace) = &a.pace {
        gw_args.extend(s(&["--pace", pace]));
    }
    if let Some(rate) = a.rate {
        gw_args.extend(s(&["--rate", &rate.to_string()]));
    }
    let wall = Instant::now();
    let mut gateway = Proc::spawn_logged(
        &dir,
        "sensor-gateway",
        &gw_args,
        None,
        Some(&log("sensor-gateway")),
    )?;
    // Run until the gateway's source ends, or until we are asked to stop; sample the RSS of
    // the three processes every second meanwhile.
    let names = ["sensor-gateway", "estimator", "adhesion-monitor"];
    let pids = [gateway.pid(), estimator.pid(), monitor.pid()];
    let mut rss = RssTrack::new(&names);
    let mut next_sample = 0.0;
    let gw_code = loop {
        let t = wall.elapsed().as_secs_f64();
        if t >= next_sample {
            rss.sample(t, &pids);
            next_sample += 1.0;
        }
        if stop_requested() {
            gateway.signal(libc::SIGINT);
        }
        if let Some(code) = gateway.try_exit() {
            break code;
        }
        for p in [Some(&mut estimator), Some(&mut monitor), uplink.as_mut()]
            .into_iter()
            .flatten()
        {
            // A clean exit here is the end of stream overtaking the gateway's own exit.
            if let Some(code) = p.try_exit().filter(|c| *c != Some(0)) {
                gateway.signal(libc::SIGINT);
                let _ = gateway.stop(Duration::from_secs(5));
                let text = std::fs::read_to_string(log(p.name)).unwrap_or_default();
                bail!(
                    "{} exited early ({code:?}) while the gateway was running; its messages:\n{text}",
                    p.name
                );
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    // The end-of-stream frame lets the estimator and then the monitor finish on their own.
    let est_code = estimator.stop(Duration::from_secs(10));
    let mon_code = monitor.stop(Duration::from_secs(10));
    // The uplink has no end of stream: it is given half a second to send what the last
    // decisions raised, then stopped, its queue kept on disk.
    let up_code = uplink.as_mut().map(|u| {
        std::thread::sleep(Duration::from_millis(500));
        u.signal(libc::SIGTERM);
        u.stop(Duration::from_secs(10))
    });
    for (name, code) in [
        ("sensor-gateway", gw_code),
        ("estimator", est_code),
        ("adhesion-monitor", mon_code),
        ("fleet-uplink", up_code.unwrap_or(Some(0))),
    ] {
        if code != Some(0) {
            let text = std::fs::read_to_string(log(name)).unwrap_or_default();
            bail!("{name} did not exit cleanly ({code:?}); its messages:\n{text}");
        }
    }
    std::fs::write(out.join("rss.csv"), rss.csv())?;
    let gw = read_summary(&out.join("gateway.json"))?;
    let est = read_summary(&out.join("estimator.json"))?;
    let mon = read_summary(&out.join("monitor.json"))?;
    let up = match uplink {
        Some(_) => read_summary(&out.join("uplink.json"))?,
        None => serde_json::Value::Null,
    };
    let published = gw["published"].as_u64().unwrap_or(0);
    let received = est["frames_received"].as_u64().unwrap_or(0);
    let dropped = published.saturating_sub(received);
    let report = serde_json::json!({
        "frames": {
            "published": published,
            "received": received,
            "dropped": dropped,
            "estimated": est["frames_estimated"],
            "rejected": est["frames_rejected"],
            "missing_in_sequence": est["frames_missing"],
        },
        "estimates": { "published": est["estimates_published"], "received": mon["estimates_received"], "missing": mon["estimates_missing"], "unassessable": mon["estimates_unassessable"], "smoothing_lag_frames": mon["smoothing_lag_frames"], "smoothed": mon["estimates_smoothed"], "not_smoothed": mon["estimates_not_smoothed"], "frames_off_gain": est["frames_off_gain"] },
        "judgement": { "windows": mon["judgement_windows"], "wheelsets_judged": mon["wheelsets_judged"], "wheelsets_flagged": mon["wheelsets_flagged"], "estimates_other_route": mon["estimates_other_route"], "evidence_conflicts": mon["evidence_conflicts"] },
        "alerts_raised": mon["alerts_raised"],
        "liveness_events": mon["liveness_events"],
        "latency_us": mon["latency"],
        "cpu_s": { "sensor-gateway": gw["cpu_s"], "estimator": est["cpu_s"], "adhesion-monitor": mon["cpu_s"], "fleet-uplink": up["cpu_s"] },
        "peak_rss_kib": { "sensor-gateway": gw["peak_rss_kib"], "estimator": est["peak_rss_kib"], "adhesion-monitor": mon["peak_rss_kib"], "fleet-uplink": up["peak_rss_kib"] },
        "uplink": up,
        "rss_kib": rss.report(a.rss_warmup_s.unwrap_or(60.0_f64.min(a.duration.unwrap_or(60.0) / 2.0))),
        "out_dir": out.display().to_string(),
        "wall_s": wall.elapsed().as_secs_f64(),
    });
    Ok(report)
}
