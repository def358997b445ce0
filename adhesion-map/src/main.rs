//! `adhesion-map`: the fleet's alerts from MQTT into SQLite, acknowledged end to end, served
//! as a read-only HTTP JSON API and a web page.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, SystemTime};

use adhesion_map::api::{MapCounters, handle};
use adhesion_map::store::Store;
use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use fleet_protocol::time::unix_ms;
use fleet_protocol::{
    AckMessage, Channel, ClientPem, DecodeError, Topics, decode_alert, decode_status,
    decode_summary, fleet_filter, parse_topic,
};
use rumqttc::{Client, Event, MqttOptions, Packet, QoS, Transport};

#[derive(Parser)]
#[command(
    version,
    about = "The network adhesion map: the fleet's alerts over MQTT into SQLite, served over HTTP"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Subscribe, store, acknowledge and serve until SIGINT/SIGTERM.
    Run(RunArgs),
}

#[derive(clap::Args)]
struct RunArgs {
    /// The broker, HOST:PORT.
    #[arg(long, default_value = "127.0.0.1:1883")]
    broker: String,
    /// The fleet.
    #[arg(long, default_value = "fleet")]
    fleet: String,
    /// The SQLite database (created if missing).
    #[arg(long, default_value = "adhesion-map.sqlite")]
    db: PathBuf,
    /// Address of the HTTP API and page.
    #[arg(long, default_value = "127.0.0.1:8080")]
    http: String,
    /// The vehicles this instance serves, as the middle level of the topic filters
    /// (`creepforce/<fleet>/<vehicle>/…`; repeatable; default `+`, all). A partition of the
    /// fleet over several instances gives each its own vehicles (docs/fleet.md).
    #[arg(long = "vehicle")]
    vehicles: Vec<String>,
    /// MQTT client id (one per instance).
    #[arg(long, default_value = "creepforce-adhesion-map")]
    client_id: String,
    /// Final counters as JSON.
    #[arg(long)]
    summary_json: Option<PathBuf>,
    /// TLS: the fleet CA's certificate (PEM) the broker's must chain to. With `--tls-cert`
    /// and `--tls-key` (all three or none), the map connects over TLS with its client
    /// certificate, whose CN is its user name in the broker's ACL (`adhesion-map` in
    /// `deploy/mosquitto/acl`).
    #[arg(long, requires_all = ["tls_cert", "tls_key"])]
    tls_ca: Option<PathBuf>,
    /// TLS: the map's client certificate (PEM).
    #[arg(long, requires_all = ["tls_ca", "tls_key"])]
    tls_cert: Option<PathBuf>,
    /// TLS: the map's private key (PEM).
    #[arg(long, requires_all = ["tls_ca", "tls_cert"])]
    tls_key: Option<PathBuf>,
}

fn main() -> Result<()> {
    match Cli::parse().command {
        Command::Run(a) => run(a),
    }
}

/// Acknowledge `vehicle`'s events up to `acked`, after the commit; retained, so a restarted
/// uplink learns it on subscribing. A duplicate is acknowledged again: its sender missed the
/// acknowledgement.
fn acknowledge(client: &Client, counters: &MapCounters, fleet: &str, vehicle: &str, acked: u64) {
    let ack = AckMessage::new(vehicle, acked);
    if client
        .try_publish(
            Topics::new(fleet, vehicle).topic(Channel::Ack),
            QoS::AtLeastOnce,
            true,
            ack.to_json(),
        )
        .is_ok()
    {
        counters.acks_sent.fetch_add(1, Ordering::Relaxed);
    }
}

/// What one received message did to the counters, the store and the acknowledgements.
fn on_publish(
    store: &mut Store,
    counters: &MapCounters,
    client: &Client,
    fleet: &str,
    topic: &str,
    payload: &[u8],
) -> Result<()> {
    counters.received.fetch_add(1, Ordering::Relaxed);
    let Some((topic_fleet, vehicle, channel)) = parse_topic(topic) else {
        counters.unknown_schema.fetch_add(1, Ordering::Relaxed);
        return Ok(());
    };
    let count = |e: &DecodeError| {
        let c = match e {
            DecodeError::NotJson(_) => &counters.not_json,
            DecodeError::UnknownSchema { .. } => &counters.unknown_schema,
            DecodeError::Invalid { .. } => &counters.invalid,
        };
        c.fetch_add(1, Ordering::Relaxed);
    };
    let now = unix_ms(SystemTime::now());
    match channel {
        Channel::Alerts => match decode_alert(payload) {
            Ok(m) if m.vehicle != vehicle || topic_fleet != fleet => {
                counters.wrong_vehicle.fetch_add(1, Ordering::Relaxed);
            }
            Ok(m) => {
                let s = store.store_alert(&m, now).context("storing an alert")?;
                let c = if s.new {
                    &counters.stored
                } else {
                    &counters.duplicates
                };
                c.fetch_add(1, Ordering::Relaxed);
                acknowledge(client, counters, fleet, vehicle, s.acked);
            }
            Err(e) => count(&e),
        },
        Channel::Status => match decode_status(payload) {
            Ok(s) if s.vehicle != vehicle => {
                counters.wrong_vehicle.fetch_add(1, Ordering::Relaxed);
            }
            Ok(s) => {
                store.store_status(&s, now).context("storing a status")?;
                counters.statuses.fetch_add(1, Ordering::Relaxed);
            }
            Err(e) => count(&e),
        },
        Channel::Summary => match decode_summary(payload) {
            Ok(m) if m.vehicle != vehicle || topic_fleet != fleet => {
                counters.wrong_vehicle.fetch_add(1, Ordering::Relaxed);
            }
            Ok(m) => {
                let s = store.store_summary(&m, now).context("storing a summary")?;
                let c = if s.new {
                    &counters.summaries_stored
                } else {
                    &counters.summary_duplicates
                };
                c.fetch_add(1, Ordering::Relaxed);
                acknowledge(client, counters, fleet, vehicle, s.acked);
            }
            Err(e) => count(&e),
        },
        // Acknowledgements are ours.
        Channel::Ack => {
            counters.unknown_schema.fetch_add(1, Ordering::Relaxed);
        }
    }
    Ok(())
}

fn serve(server: tiny_http::Server, db: PathBuf, counters: Arc<MapCounters>) {
    let store = match Store::open(Some(&db)) {
        Ok(s) => s,
        Err(e) => {
            eprintln!(
                "adhesion-map: the HTTP API cannot open {}: {e}",
                db.display()
            );
            return;
        }
    };
    for request in server.incoming_requests() {
        let r = handle(
            &store,
            &counters,
            request.method().as_str(),
            request.url(),
            unix_ms(SystemTime::now()),
        );
        let header =
            tiny_http::Header::from_bytes("Content-Type", r.content_type).expect("a valid header");
        let response = tiny_http::Response::from_data(r.body)
            .with_status_code(r.status)
            .with_header(header);
        let _ = request.respond(response);
    }
}

fn run(a: RunArgs) -> Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, stop.clone()).context("installing signal handlers")?;
    }
    let (host, port) =
        fleet_protocol::parse_broker(&a.broker).map_err(|e| anyhow::anyhow!("--broker: {e}"))?;
    let mut store = Store::open(Some(&a.db)).context("--db")?;
    let counters = Arc::new(MapCounters::default());
    let server = tiny_http::Server::http(&a.http)
        .map_err(|e| anyhow::anyhow!("--http {}: cannot listen: {e}", a.http))?;
    let http = server
        .server_addr()
        .to_ip()
        .map(|s| s.to_string())
        .unwrap_or_else(|| a.http.clone());
    {
        let (db, counters) = (a.db.clone(), counters.clone());
        std::thread::Builder::new()
            .name("http".into())
            .spawn(move || serve(server, db, counters))
            .context("starting the HTTP thread")?;
    }
    let mut o = MqttOptions::new(a.client_id.clone(), host, port);
    o.set_keep_alive(Duration::from_secs(5));
    // A persistent session: what the broker queued for the map while it was away comes.
    o.set_clean_session(false);
    o.set_max_packet_size(1 << 20, 1 << 20);
    if let (Some(ca), Some(cert), Some(key)) = (&a.tls_ca, &a.tls_cert, &a.tls_key) {
        let pem = ClientPem::read([ca, cert, key], ["--tls-ca", "--tls-cert", "--tls-key"])?;
        o.set_transport(Transport::tls(pem.ca, Some((pem.cert, pem.key)), None));
    }
    let (client, mut connection) = Client::new(o, 4096);
    let vehicles = if a.vehicles.is_empty() {
        vec!["+".to_owned()]
    } else {
        a.vehicles.clone()
    };
    let filters: Vec<String> = vehicles
        .iter()
        .flat_map(|v| {
            [Channel::Alerts, Channel::Summary, Channel::Status].map(|c| {
                if v == "+" {
                    fleet_filter(&a.fleet, c)
                } else {
                    Topics::new(&a.fleet, v).topic(c)
                }
            })
        })
        .collect();
    eprintln!(
        "adhesion-map: fleet {} from {}, database {}, HTTP on http://{http}/",
        a.fleet,
        a.broker,
        a.db.display()
    );
    // The connection is driven on its own thread (rumqttc's blocking iterator: a poll cut
    // short by a timeout can lose the request it was writing); this thread stores and
    // acknowledges what it reports.
    let (tx, rx) = crossbeam_channel::unbounded();
    std::thread::Builder::new()
        .name("mqtt".into())
        .spawn(move || {
            for notification in connection.iter() {
                let failed = notification.is_err();
                if tx.send(notification).is_err() {
                    return;
                }
                if failed {
                    // rumqttc reconnects on the next poll: pace the attempts.
                    std::thread::sleep(Duration::from_millis(500));
                }
            }
        })
        .context("starting the MQTT thread")?;
    let mut connected = false;
    while !stop.load(Ordering::Relaxed) {
        match rx.recv_timeout(Duration::from_millis(100)) {
            Err(crossbeam_channel::RecvTimeoutError::Timeout) => {}
            Err(crossbeam_channel::RecvTimeoutError::Disconnected) => break,
            Ok(Ok(Event::Incoming(Packet::ConnAck(_)))) => {
                eprintln!(
                    "adhesion-map: connected; subscribing to {}",
                    filters.join(", ")
                );
                connected = true;
                for f in &filters {
                    client
                        .try_subscribe(f.clone(), QoS::AtLeastOnce)
                        .context("subscribing")?;
                }
            }
            Ok(Ok(Event::Incoming(Packet::Publish(p)))) => {
                on_publish(
                    &mut store, &counters, &client, &a.fleet, &p.topic, &p.payload,
                )?;
            }
            Ok(Ok(_)) => {}
            Ok(Err(e)) => {
                if connected {
                    eprintln!("adhesion-map: link lost: {e}; reconnecting");
                }
                connected = false;
            }
        }
    }
    let _ = client.disconnect();
    let c = counters.to_json();
    eprintln!("adhesion-map: {c}");
    if let Some(p) = a.summary_json {
        std::fs::write(&p, c.to_string())
            .with_context(|| format!("{}: cannot write", p.display()))?;
    }
    Ok(())
}
