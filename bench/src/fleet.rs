//! `bench fleet`: N simulated vehicles through a real broker into the map.
//!
//! Each vehicle is the product's uplink session (`fleet_uplink::session`: the on-disk queue,
//! its own MQTT connection, re-sends, acknowledgements). Its alerts are one recorded stream,
//! the `demo` route's alerts as the shipped libraries raise them with the `onboard` sensors,
//! replayed time-shifted (vehicle v starts at v·duration/N and repeats the stream until the
//! duration ends). No estimator runs. The broker (`embedded-broker`) and the map
//! (`adhesion-map`) are real processes. Faults: `cut_link_s` cuts every vehicle's connection
//! at a third of the duration (a loopback proxy the bench controls) for that long;
//! `kill_broker` SIGKILLs the broker at two thirds and restarts it 1 s later.
//!
//! The latency is from the alert's decision on the vehicle (its `utc_ms`) to its row in the
//! map's database (`received_utc_ms`), which the API serves from then on.

use std::io::{Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use adhesion_map::store::Store;
use adhesion_monitor::alerts::{AlertEvent, Episodes};
use adhesion_monitor::segment_summary::SegmentSummary;
use anyhow::{Context, Result, bail};
use fleet_uplink::outbox::Outbox;
use fleet_uplink::queue::DiskQueue;
use fleet_uplink::session::Session;
use pipeline_config::UplinkConfig;
use shm_types::AdhesionAlert;
use vehicle_model::route_simulation::RouteRun;
use vehicle_model::{Route, SensorSet};

/// What to run.
#[derive(Clone, Debug)]
pub struct FleetOptions {
    /// The preset route whose recorded run every vehicle plays (`line`, `demo`).
    pub route: String,
    /// Simulated vehicles.
    pub vehicles: usize,
    /// The time over which the vehicles start and repeat their streams (s).
    pub duration_s: f64,
    /// Cut every vehicle's link at a third of the duration for this long (s).
    pub cut_link_s: Option<f64>,
    /// SIGKILL the broker at two thirds of the duration and restart it 1 s later.
    pub kill_broker: bool,
    /// The vehicles' `resend_after` (s).
    pub resend_after_s: f64,
    /// After the duration, wait this long at most for every queue to drain (s).
    pub drain_timeout_s: f64,
}

/// What came of it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct FleetReport {
    /// Vehicles.
    pub vehicles: usize,
    /// Alert events the vehicles' uplinks took.
    pub alerts_sent: u64,
    /// Distinct alert events in the map.
    pub alerts_received_unique: u64,
    /// Re-sent events the map received again (not stored twice).
    pub alerts_duplicates: u64,
    /// Segment summaries the vehicles' uplinks took.
    pub summaries_sent: u64,
    /// Distinct summaries in the map.
    pub summaries_received: u64,
    /// Re-sent summaries the map received again (not stored twice).
    pub summaries_duplicates: u64,
    /// Summaries dropped by the queues.
    pub summaries_dropped: u64,
    /// Alerts dropped by full queues.
    pub alerts_dropped: u64,
    /// Latency from decision to the map's row, median (ms).
    pub p50_ms: f64,
    /// 99th percentile (ms).
    pub p99_ms: f64,
    /// Largest (ms).
    pub max_ms: f64,
    /// The 99th percentile of the alerts decided in each minute of the run (ms): flat when
    /// the map keeps up.
    pub p99_ms_by_minute: Vec<f64>,
    /// Messages the map received (alerts, summaries, re-sends, statuses) per second of the
    /// run.
    pub msgs_per_s: f64,
    /// Every queue drained (acknowledged to empty) before the drain timeout.
    pub drained: bool,
    /// The run, from the first vehicle's start to the last queue drained (s).
    pub elapsed_s: f64,
    /// The faults injected.
    pub faults: Vec<String>,
}

/// One event of a vehicle's recorded stream.
#[derive(Clone, Debug)]
pub enum Recorded {
    /// An alert event.
    Alert(AlertEvent),
    /// A segment summary.
    Summary(SegmentSummary),
}

/// The recorded stream: a preset route with the `onboard` sensors, seed 1, through the
/// shipped estimator and monitor: its alert events and its segment summaries (at their last
/// window's time), each with its time from the stream's start (s), in order. The stream
/// starts 1 s before the first alert.
pub fn recorded_stream(name: &str) -> Result<Vec<(f64, Recorded)>> {
    let route = Route::preset(name).map_err(anyhow::Error::msg)?;
    let run = RouteRun {
        sensors: SensorSet::Onboard,
        ..RouteRun::standard(route.clone())
    };
    let r = crate::route_run::run_route(&run, &route, route.creep_law(), 1000, Default::default());
    if r.alerts.is_empty() {
        bail!("the {name} run raised no alert");
    }
    let events: Vec<(f64, Recorded)> = r
        .alerts
        .into_iter()
        .map(|a| (a.t_s, Recorded::Alert(a)))
        .chain(
            r.summaries
                .into_iter()
                .map(|s| (s.t_last, Recorded::Summary(s))),
        )
        .collect();
    // The stream starts 1 s before the first alert; what came before it (the summaries of
    // the way there) goes to its end, 5 s after the last event, as a next lap would.
    let (first, last) = events
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), e| {
            (a.min(e.0), b.max(e.0))
        });
    let start = events
        .iter()
        .find(|e| matches!(e.1, Recorded::Alert(_)))
        .map_or(first, |e| e.0 - 1.0)
        .max(first);
    let lap = last - first + 5.0;
    let mut events: Vec<(f64, Recorded)> = events
        .into_iter()
        .map(|(t, e)| {
            (
                if t >= start {
                    t - start
                } else {
                    t - start + lap
                },
                e,
            )
        })
        .collect();
    events.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(events)
}

/// A free TCP port on 127.0.0.1 (bound, then released: another process could take it in
/// between, which shows as a failure to listen).
pub fn free_port() -> Result<u16> {
    Ok(TcpListener::bind("127.0.0.1:0")?.local_addr()?.port())
}

fn spawn(bin: &Path, args: &[&str]) -> Result<Child> {
    Command::new(bin)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .with_context(|| format!("starting {}", bin.display()))
}

fn wait_listening(port: u16, limit: Duration) -> Result<()> {
    let start = Instant::now();
    while TcpStream::connect(("127.0.0.1", port)).is_err() {
        if start.elapsed() > limit {
            bail!("nothing listens on {port} after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(())
}

/// `embedded-broker` on `port` for `connections` clients; returns when it listens.
fn start_broker(bin_dir: &Path, port: u16, connections: usize) -> Result<Child> {
    let args = [
        "--port".to_owned(),
        port.to_string(),
        "--max-connections".into(),
        connections.to_string(),
    ];
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let broker = spawn(&bin_dir.join("embedded-broker"), &args)?;
    wait_listening(port, Duration::from_secs(20))?;
    Ok(broker)
}

/// `adhesion-map` of `fleet` on the broker at `broker_port`, serving `http`; returns when it
/// serves (and has had a moment to subscribe).
fn start_map(
    bin_dir: &Path,
    broker_port: u16,
    http: &str,
    db: &Path,
    fleet: &str,
) -> Result<Child> {
    let map = spawn(
        &bin_dir.join("adhesion-map"),
        &[
            "run",
            "--broker",
            &format!("127.0.0.1:{broker_port}"),
            "--fleet",
            fleet,
            "--db",
            &db.to_string_lossy(),
            "--http",
            http,
            "--client-id",
            &format!("{fleet}-map"),
        ],
    )?;
    let port = http
        .rsplit_once(':')
        .and_then(|(_, p)| p.parse().ok())
        .unwrap_or(0);
    wait_listening(port, Duration::from_secs(20))?;
    std::thread::sleep(Duration::from_millis(300));
    Ok(map)
}

/// The fleet's side of a vehicle's uplink, on this machine: `embedded-broker` and
/// `adhesion-map` acknowledging what it stores. Both are killed when it is dropped.
pub struct FleetSide {
    broker: Child,
    map: Child,
    /// The broker, `127.0.0.1:PORT`.
    pub broker_addr: String,
    /// The map's HTTP API, `127.0.0.1:PORT`.
    pub http: String,
}

impl FleetSide {
    /// Start both for `fleet`, the map's database in `scratch`.
    pub fn start(bin_dir: &Path, scratch: &Path, fleet: &str) -> Result<Self> {
        let broker_port = free_port()?;
        let http = format!("127.0.0.1:{}", free_port()?);
        let broker = start_broker(bin_dir, broker_port, 100)?;
        let map = start_map(
            bin_dir,
            broker_port,
            &http,
            &scratch.join("map.sqlite"),
            fleet,
        )?;
        Ok(FleetSide {
            broker,
            map,
            broker_addr: format!("127.0.0.1:{broker_port}"),
            http,
        })
    }
}

impl Drop for FleetSide {
    fn drop(&mut self) {
        for c in [&mut self.map, &mut self.broker] {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// A loopback TCP proxy that can cut every connection through it and refuse new ones.
struct Proxy {
    port: u16,
    cut: Arc<AtomicBool>,
    open: Arc<Mutex<Vec<TcpStream>>>,
}

impl Proxy {
    fn start(target: u16) -> Result<Self> {
        let listener = TcpListener::bind("127.0.0.1:0")?;
        let port = listener.local_addr()?.port();
        let cut = Arc::new(AtomicBool::new(false));
        let open = Arc::new(Mutex::new(Vec::new()));
        let (c, o) = (cut.clone(), open.clone());
        std::thread::spawn(move || {
            for client in listener.incoming().flatten() {
                if c.load(Ordering::Relaxed) {
                    let _ = client.shutdown(Shutdown::Both);
                    continue;
                }
                let Ok(server) = TcpStream::connect(("127.0.0.1", target)) else {
                    continue;
                };
                if let (Ok(a), Ok(b), Ok(mut list)) =
                    (client.try_clone(), server.try_clone(), o.lock())
                {
                    list.push(a);
                    list.push(b);
                }
                pipe(client.try_clone(), server.try_clone());
                pipe(server.try_clone(), client.try_clone());
            }
        });
        Ok(Proxy { port, cut, open })
    }

    /// Cut every connection and refuse new ones until [`Proxy::restore`].
    fn cut(&self) {
        self.cut.store(true, Ordering::Relaxed);
        if let Ok(mut list) = self.open.lock() {
            for s in list.drain(..) {
                let _ = s.shutdown(Shutdown::Both);
            }
        }
    }

    fn restore(&self) {
        self.cut.store(false, Ordering::Relaxed);
    }
}

fn pipe(from: std::io::Result<TcpStream>, to: std::io::Result<TcpStream>) {
    let (Ok(mut from), Ok(mut to)) = (from, to) else {
        return;
    };
    std::thread::spawn(move || {
        let mut buf = [0u8; 16 * 1024];
        while let Ok(n) = from.read(&mut buf) {
            if n == 0 || to.write_all(&buf[..n]).is_err() {
                break;
            }
        }
        let _ = to.shutdown(Shutdown::Both);
        let _ = from.shutdown(Shutdown::Both);
    });
}

/// One simulated vehicle: its session and its alerts to come.
struct Vehicle {
    session: Session,
    /// (due, the event) in order; `due` from the bench's start.
    due: Vec<(Duration, Recorded)>,
    next: usize,
    episodes: Episodes,
    next_id: u64,
    /// Summaries given so far (their numbers).
    next_summary: u64,
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i]
}

/// Run the fleet with the binaries in `bin_dir` and scratch files in `scratch`.
pub fn run_fleet(o: &FleetOptions, bin_dir: &Path, scratch: &Path) -> Result<FleetReport> {
    let stream = recorded_stream(&o.route)?;
    let span = stream.last().map_or(0.0, |s| s.0);
    let period = Duration::from_secs_f64(span + 5.0);
    let duration = Duration::from_secs_f64(o.duration_s);
    let broker_port = free_port()?;
    let http_port = free_port()?;
    let mut broker = start_broker(bin_dir, broker_port, o.vehicles + 100)?;
    let http = format!("127.0.0.1:{http_port}");
    let db = scratch.join("map.sqlite");
    let mut map = start_map(bin_dir, broker_port, &http, &db, "bench")?;
    let proxy = match o.cut_link_s {
        Some(_) => Some(Proxy::start(broker_port)?),
        None => None,
    };
    let vehicle_port = proxy.as_ref().map_or(broker_port, |p| p.port);
    let config = UplinkConfig {
        broker_port: vehicle_port,
        fleet: "bench".into(),
        keep_alive_s: 2,
        ..UplinkConfig::default()
    };
    let start = Instant::now();
    let mut vehicles = Vec::with_capacity(o.vehicles);
    for v in 0..o.vehicles {
        let id = format!("v{v:04}");
        let queue = DiskQueue::open(Some(&scratch.join("queues").join(&id)), 10_000)
            .with_context(|| format!("vehicle {id}'s queue"))?;
        let link = fleet_uplink::link::open(&config, &id)?;
        let session = Session::new(
            Outbox::new(&id, Some(&o.route), queue),
            link,
            Duration::from_secs_f64(o.resend_after_s),
            false,
        );
        let offset = duration.mul_f64(v as f64 / o.vehicles as f64);
        let mut due = Vec::new();
        let mut rep = 0u32;
        while offset + period * rep < duration {
            for (t, a) in &stream {
                let at = offset + period * rep + Duration::from_secs_f64(*t);
                if at < duration {
                    due.push((at, a.clone()));
                }
            }
            rep += 1;
        }
        vehicles.push(Vehicle {
            session,
            due,
            next: 0,
            episodes: Episodes::default(),
            next_id: 1,
            next_summary: 0,
        });
    }
    let planned = |summary: bool| -> usize {
        vehicles
            .iter()
            .flat_map(|v| &v.due)
            .filter(|(_, e)| matches!(e, Recorded::Summary(_)) == summary)
            .count()
    };
    let (alerts_planned, summaries_planned) = (planned(false), planned(true));
    // Workers, each driving a share of the vehicles every 20 ms.
    let workers = 4usize.min(o.vehicles.max(1));
    let failed: Arc<Mutex<Option<String>>> = Arc::new(Mutex::new(None));
    let stop = Arc::new(AtomicBool::new(false));
    let mut shares: Vec<Vec<Vehicle>> = (0..workers).map(|_| Vec::new()).collect();
    for (i, v) in vehicles.into_iter().enumerate() {
        shares[i % workers].push(v);
    }
    let deadline = duration + period + Duration::from_secs_f64(o.drain_timeout_s);
    let handles: Vec<_> = shares
        .into_iter()
        .map(|mut share| {
            let (failed, stop) = (failed.clone(), stop.clone());
            std::thread::spawn(move || {
                let mut last_second = Instant::now();
                loop {
                    let now = start.elapsed();
                    let tick = last_second.elapsed() >= Duration::from_secs(1);
                    let mut busy = false;
                    for v in share.iter_mut() {
                        let r = (|| -> Result<()> {
                            v.session.pump()?;
                            while v.next < v.due.len() && v.due[v.next].0 <= now {
                                match &v.due[v.next].1 {
                                    Recorded::Alert(ev) => {
                                        let mut wire: AdhesionAlert =
                                            ev.to_wire(runtime::monotonic_ns(), 0);
                                        wire.id = v.next_id;
                                        wire.episode = v.episodes.of(ev.kind, ev.state, v.next_id);
                                        v.next_id += 1;
                                        v.session.on_alert(&wire)?;
                                    }
                                    Recorded::Summary(sm) => {
                                        v.next_summary += 1;
                                        let wire =
                                            sm.to_wire(v.next_summary, runtime::monotonic_ns(), 0);
                                        v.session.on_summary(&wire)?;
                                    }
                                }
                                v.next += 1;
                            }
                            if tick {
                                v.session.every_second()?;
                            }
                            Ok(())
                        })();
                        if let Err(e) = r
                            && let Ok(mut f) = failed.lock()
                        {
                            f.get_or_insert(format!("{e:#}"));
                        }
                        busy |= v.next < v.due.len() || !v.session.outbox().queue().is_empty();
                    }
                    if tick {
                        last_second = Instant::now();
                    }
                    if !busy || stop.load(Ordering::Relaxed) || now > deadline {
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(20));
                }
                let drained = share
                    .iter()
                    .all(|v| v.next == v.due.len() && v.session.outbox().queue().is_empty());
                let counts: Vec<_> = share
                    .iter()
                    .map(|v| {
                        (
                            v.session.outbox().counters(),
                            v.session.outbox().queue().counters(),
                        )
                    })
                    .collect();
                for v in share.iter_mut() {
                    v.session.shutdown();
                }
                (drained, counts, start.elapsed())
            })
        })
        .collect();
    // Faults, on this thread.
    let mut faults = Vec::new();
    if let (Some(p), Some(s)) = (&proxy, o.cut_link_s) {
        std::thread::sleep(duration / 3);
        p.cut();
        faults.push(format!(
            "link cut at {:.1} s for {s} s",
            start.elapsed().as_secs_f64()
        ));
        std::thread::sleep(Duration::from_secs_f64(s));
        p.restore();
    }
    if o.kill_broker {
        let at = duration * 2 / 3;
        if let Some(left) = at.checked_sub(start.elapsed()) {
            std::thread::sleep(left);
        }
        let _ = broker.kill();
        let _ = broker.wait();
        faults.push(format!(
            "broker SIGKILLed at {:.1} s, restarted 1 s later",
            start.elapsed().as_secs_f64()
        ));
        std::thread::sleep(Duration::from_secs(1));
        broker = start_broker(bin_dir, broker_port, o.vehicles + 100)?;
    }
    let mut drained = true;
    let mut elapsed = Duration::ZERO;
    let (mut alerts_sent, mut alerts_dropped) = (0, 0);
    let (mut summaries_sent, mut summaries_dropped) = (0, 0);
    for h in handles {
        let (d, counts, e) = h
            .join()
            .map_err(|_| anyhow::anyhow!("a vehicle worker panicked"))?;
        drained &= d;
        elapsed = elapsed.max(e);
        for (c, q) in counts {
            alerts_sent += c.alerts_received;
            summaries_sent += c.summaries_received;
            alerts_dropped += q.alerts_dropped;
            summaries_dropped += q.summaries_dropped;
        }
    }
    stop.store(true, Ordering::Relaxed);
    if let Some(e) = failed.lock().ok().and_then(|f| f.clone()) {
        bail!("a vehicle failed: {e}");
    }
    // Let the map finish what it received, then read its store and counters.
    std::thread::sleep(Duration::from_millis(500));
    let stats: serde_json::Value = http_get_json(&http, "/api/stats").unwrap_or_default();
    let store = Store::open(Some(&db)).context("the map's database")?;
    let rows = store
        .alerts(&o.route, 0, i64::MAX, usize::MAX)
        .context("reading the map")?;
    let summaries_received = store.summary_count().context("reading the map")?;
    let mut latency: Vec<f64> = rows
        .iter()
        .map(|r| (r.received_utc_ms - r.message.utc_ms) as f64)
        .collect();
    // A growing backlog shows as a latency that grows through the run: the p99 of each
    // minute's alerts (by their decision time).
    let first_ms = rows.iter().map(|r| r.message.utc_ms).min().unwrap_or(0);
    let mut by_minute: Vec<Vec<f64>> = Vec::new();
    for r in &rows {
        let m = ((r.message.utc_ms - first_ms) / 60_000) as usize;
        if by_minute.len() <= m {
            by_minute.resize(m + 1, Vec::new());
        }
        by_minute[m].push((r.received_utc_ms - r.message.utc_ms) as f64);
    }
    let p99_ms_by_minute = by_minute
        .iter_mut()
        .map(|l| {
            l.sort_by(f64::total_cmp);
            percentile(l, 0.99)
        })
        .collect();
    latency.sort_by(f64::total_cmp);
    let _ = map.kill();
    let _ = map.wait();
    let _ = broker.kill();
    let _ = broker.wait();
    let received = stats["received"].as_u64().unwrap_or(0);
    if alerts_sent != alerts_planned as u64 || summaries_sent != summaries_planned as u64 {
        faults.push(format!(
            "only {alerts_sent} of {alerts_planned} planned alerts and {summaries_sent} of {summaries_planned} summaries taken before the deadline"
        ));
    }
    Ok(FleetReport {
        vehicles: o.vehicles,
        alerts_sent,
        alerts_received_unique: rows.len() as u64,
        alerts_duplicates: stats["duplicates"].as_u64().unwrap_or(0),
        summaries_sent,
        summaries_received,
        summaries_duplicates: stats["summary_duplicates"].as_u64().unwrap_or(0),
        summaries_dropped,
        alerts_dropped,
        p50_ms: percentile(&latency, 0.5),
        p99_ms: percentile(&latency, 0.99),
        max_ms: latency.last().copied().unwrap_or(f64::NAN),
        p99_ms_by_minute,
        msgs_per_s: received as f64 / elapsed.as_secs_f64().max(1e-9),
        drained,
        elapsed_s: elapsed.as_secs_f64(),
        faults,
    })
}

/// `GET path` from the HTTP server at `addr` (HTTP/1.0, one request per connection): the
/// status and the body; `None` when nothing answers.
pub fn http_get(addr: &str, path: &str) -> Option<(u16, String)> {
    let mut s = TcpStream::connect(addr).ok()?;
    s.set_read_timeout(Some(Duration::from_secs(10))).ok()?;
    write!(s, "GET {path} HTTP/1.0\r\nHost: {addr}\r\n\r\n").ok()?;
    let mut text = String::new();
    s.read_to_string(&mut text).ok()?;
    let status = text.split_whitespace().nth(1)?.parse().ok()?;
    let body = text.split_once("\r\n\r\n").map(|(_, b)| b.to_owned())?;
    Some((status, body))
}

/// [`http_get`] of a JSON body; `None` unless the status is 200 and the body JSON.
pub fn http_get_json(addr: &str, path: &str) -> Option<serde_json::Value> {
    let (status, body) = http_get(addr, path)?;
    (status == 200).then(|| serde_json::from_str(&body).ok())?
}

/// A scratch directory for a run (removed at the end unless `keep`).
pub fn scratch_dir() -> Result<tempfile::TempDir> {
    tempfile::Builder::new()
        .prefix("bench-fleet-")
        .tempdir()
        .context("a scratch directory")
}

/// The directory of the running binary (where its sibling binaries are).
pub fn sibling_dir() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("the bench's path")?;
    exe.parent()
        .map(Path::to_path_buf)
        .context("the bench's directory")
}
