//! `fleet-uplink run`: the shell around [`fleet_uplink::outbox::Outbox`].

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Args;
use fleet_protocol::{Channel, LinkState};
use fleet_uplink::link;
use fleet_uplink::outbox::Outbox;
use fleet_uplink::queue::DiskQueue;
use fleet_uplink::session::Session;
use runtime::event_loop::{self, Flow};
use runtime::ipc::{Inlet, create_node};
use runtime::os;
use shm_types::{AdhesionAlert, AdhesionSummary, Stream};

/// `fleet-uplink run`.
#[derive(Args)]
pub struct RunArgs {
    /// The installation's config file (`[uplink]`, `vehicle_id`, `vehicle.route`,
    /// `buffers.alerts`).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Vehicle id [`vehicle_id`].
    #[arg(long)]
    vehicle_id: Option<String>,
    /// Broker as HOST:PORT [`uplink.broker_host`, `uplink.broker_port`].
    #[arg(long)]
    broker: Option<String>,
    /// Fleet name in the topics [`uplink.fleet`].
    #[arg(long)]
    fleet: Option<String>,
    /// Route name in the messages [`uplink.route_id`; default `vehicle.route`].
    #[arg(long)]
    route_id: Option<String>,
    /// Directory of the on-disk queue [`uplink.queue_dir`; default: in memory only].
    #[arg(long)]
    queue_dir: Option<PathBuf>,
    /// Events the queue holds at most [`uplink.queue_max_events`].
    #[arg(long)]
    queue_max_events: Option<usize>,
    /// Seconds between status messages [`uplink.status_every_s`].
    #[arg(long)]
    status_every: Option<f64>,
    /// Seconds without an acknowledgement before the queue is sent again
    /// [`uplink.resend_after_s`].
    #[arg(long)]
    resend_after: Option<f64>,
    /// Core to pin to [`uplink.cpu`].
    #[arg(long)]
    cpu: Option<usize>,
    /// Final counters as JSON [`uplink.summary_json`].
    #[arg(long)]
    summary_json: Option<PathBuf>,
}

pub fn run(a: RunArgs) -> Result<()> {
    let c = pipeline_config::load_for("fleet-uplink", a.config.as_deref())
        .map_err(anyhow::Error::msg)?;
    let configured = a.config.is_some();
    let vehicle = a.vehicle_id.unwrap_or(c.vehicle_id);
    let mut u = c.uplink;
    if let Some(b) = a.broker.as_deref() {
        (u.broker_host, u.broker_port) =
            fleet_protocol::parse_broker(b).map_err(|e| anyhow::anyhow!("--broker: {e}"))?;
    }
    if let Some(f) = a.fleet {
        u.fleet = f;
    }
    let route = a.route_id.or(u.route_id.clone()).or(c.vehicle.route);
    let queue_dir = a.queue_dir.or(u.queue_dir.clone());
    let max_events = a.queue_max_events.unwrap_or(u.queue_max_events);
    let status_every = a.status_every.unwrap_or(u.status_every_s).max(0.1);
    let summary_json = a.summary_json.or(u.summary_json.clone());
    let resend_after = a.resend_after.unwrap_or(u.resend_after_s).max(0.5);
    os::apply_process_settings("fleet-uplink", a.cpu.or(u.cpu), None);

    let queue = DiskQueue::open(queue_dir.as_deref(), max_events).context("uplink.queue_dir")?;
    if !queue.is_empty() {
        eprintln!(
            "fleet-uplink: {} event(s) from before the restart queued again (events {}..)",
            queue.len(),
            queue.oldest()
        );
    }
    let outbox = Outbox::new(&vehicle, route.as_deref(), queue);
    let link = link::open(&u, &vehicle)?;
    let node = create_node("fleet-uplink")?;
    let inlet: Inlet<AdhesionAlert> = Inlet::open(
        &node,
        &vehicle,
        Stream::Alerts,
        configured.then_some(c.buffers.alerts),
    )?;
    let summaries: Inlet<AdhesionSummary> = Inlet::open(&node, &vehicle, Stream::Summaries, None)?;
    eprintln!(
        "fleet-uplink: vehicle {vehicle}: alerts and summaries of train/{vehicle}/ to {}:{} as {}",
        u.broker_host,
        u.broker_port,
        link.topics.topic(Channel::Alerts)
    );
    let mut st = Session::new(outbox, link, Duration::from_secs_f64(resend_after), true);
    let mut failure: Option<anyhow::Error> = None;
    // Ticks: 0 the link's reports, 1 fsync and resend, 2 status.
    event_loop::run(
        inlet.listener(),
        &[
            Duration::from_millis(10),
            Duration::from_secs(1),
            Duration::from_secs_f64(status_every),
        ],
        |wake| {
            if let Err(e) = inlet.drain(|alert| {
                if failure.is_none()
                    && let Err(e) = st.on_alert(alert)
                {
                    failure = Some(e);
                }
            }) {
                failure = Some(e.into());
            }
            // The summaries (one per 100 m) wait for the next wake-up: an alert or the 10 ms
            // tick.
            if let Err(e) = summaries.drain(|s| {
                if failure.is_none()
                    && let Err(e) = st.on_summary(s)
                {
                    failure = Some(e);
                }
            }) {
                failure = Some(e.into());
            }
            if failure.is_none()
                && let Err(err) = st.pump()
            {
                failure = Some(err);
            }
            if wake.tick(1)
                && failure.is_none()
                && let Err(e) = st.every_second()
            {
                failure = Some(e);
            }
            if wake.tick(2) && st.connected() {
                st.publish_status(LinkState::Online);
            }
            if failure.is_some() {
                Flow::Stop
            } else {
                Flow::Continue
            }
        },
    )?;
    // A clean exit: say so, and leave the session (its queued messages are on disk).
    st.shutdown();
    st.outbox_mut().queue_mut().sync().context("the queue")?;
    let c = st.outbox().counters();
    let q = st.outbox().queue().counters();
    eprintln!(
        "fleet-uplink: {} alert(s) received ({} already queued, {} refused), {} summar(ies) received ({} already queued, {} refused), {} message(s) sent ({} again), {} queued unacknowledged, acknowledged up to event {}, {} alert(s) and {} summar(ies) dropped",
        c.alerts_received,
        c.alerts_duplicate,
        c.alerts_rejected,
        c.summaries_received,
        c.summaries_duplicate,
        c.summaries_rejected,
        c.messages_sent,
        c.messages_resent,
        st.outbox().queue().len(),
        st.outbox().queue().acked(),
        q.alerts_dropped,
        q.summaries_dropped
    );
    if let Some(p) = summary_json {
        let mut v = serde_json::to_value(c)?;
        v["process"] = "fleet-uplink".into();
        v["queued"] = st.outbox().queue().len().into();
        v["acked"] = st.outbox().queue().acked().into();
        v["alerts_dropped"] = q.alerts_dropped.into();
        v["summaries_dropped"] = q.summaries_dropped.into();
        v["bad_acks"] = st.bad_acks().into();
        v["cpu_s"] = (os::process_cpu_us() as f64 / 1e6).into();
        v["peak_rss_kib"] = os::peak_rss_kib().into();
        std::fs::write(&p, v.to_string())
            .with_context(|| format!("{}: cannot write", p.display()))?;
    }
    if let Some(e) = failure {
        return Err(e);
    }
    Ok(())
}
