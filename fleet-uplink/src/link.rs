//! The MQTT link: a rumqttc client whose connection is driven on its own thread, which
//! reports what matters to the uplink (connected, an acknowledgement, lost) on a channel.

use std::time::Duration;

use anyhow::{Context, Result};
use crossbeam_channel::{Receiver, Sender};
use fleet_protocol::{Channel, ClientPem, StatusMessage, Topics, decode_ack};
use pipeline_config::UplinkConfig;
use rumqttc::{Client, Event, LastWill, MqttOptions, Packet, QoS, Transport};

/// What the connection thread reports.
#[derive(Debug, PartialEq)]
pub enum LinkEvent {
    /// Connected (again): subscribe, announce, send what is queued.
    Connected,
    /// The map acknowledged every event up to this one.
    Ack(u64),
    /// An acknowledgement that could not be read (counted).
    BadAck(String),
    /// The connection dropped; the thread reconnects.
    Lost(String),
}

/// The client side of the link.
pub struct Link {
    /// The client, to publish and subscribe.
    pub client: Client,
    /// The connection thread's reports.
    pub events: Receiver<LinkEvent>,
    /// The vehicle's topics.
    pub topics: Topics,
}

/// Requests the client queues before `try_publish` reports it full.
const CLIENT_CAPACITY: usize = 1024;

/// Open the link to the broker of `c` for `vehicle`: a persistent session (clean session
/// off, client id `creepforce-<fleet>-<vehicle>`), keep-alive, the last will `offline` on
/// `status` (retained, QoS 1), and TLS with the client certificate when configured.
pub fn open(c: &UplinkConfig, vehicle: &str) -> Result<Link> {
    let topics = Topics::new(&c.fleet, vehicle);
    let mut o = MqttOptions::new(
        format!("creepforce-{}-{vehicle}", c.fleet),
        c.broker_host.clone(),
        c.broker_port,
    );
    o.set_keep_alive(Duration::from_secs(c.keep_alive_s.max(1)));
    o.set_clean_session(false);
    o.set_last_will(LastWill::new(
        topics.topic(Channel::Status),
        StatusMessage::last_will(vehicle).to_json(),
        QoS::AtLeastOnce,
        true,
    ));
    if let Some(tls) = &c.tls {
        let pem = ClientPem::read(
            [&tls.ca, &tls.cert, &tls.key],
            ["uplink.tls_ca", "uplink.tls_cert", "uplink.tls_key"],
        )?;
        o.set_transport(Transport::tls(pem.ca, Some((pem.cert, pem.key)), None));
    }
    let (client, mut connection) = Client::new(o, CLIENT_CAPACITY);
    let (tx, rx) = crossbeam_channel::unbounded();
    let ack_topic = topics.topic(Channel::Ack);
    std::thread::Builder::new()
        .name("mqtt".into())
        .spawn(move || drive(&mut connection, &tx, &ack_topic))
        .context("starting the MQTT thread")?;
    Ok(Link {
        client,
        events: rx,
        topics,
    })
}

/// Drive the connection until the client is dropped (the iterator ends).
fn drive(connection: &mut rumqttc::Connection, tx: &Sender<LinkEvent>, ack_topic: &str) {
    for notification in connection.iter() {
        let report = match notification {
            Ok(Event::Incoming(Packet::ConnAck(_))) => Some(LinkEvent::Connected),

            Ok(Event::Incoming(Packet::Publish(p))) if p.topic == ack_topic => {
                Some(match decode_ack(&p.payload) {
                    Ok(a) => LinkEvent::Ack(a.event),
                    Err(e) => LinkEvent::BadAck(e.to_string()),
                })
            }
            Ok(_) => None,
            Err(e) => {
                let lost = LinkEvent::Lost(e.to_string());
                if tx.send(lost).is_err() {
                    return;
                }
                // rumqttc reconnects on the next poll: pace the attempts.
                std::thread::sleep(Duration::from_millis(500));
                None
            }
        };
        if let Some(r) = report
            && tx.send(r).is_err()
        {
            return;
        }
    }
}
