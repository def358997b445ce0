//! Mosquitto as deployed (`deploy/mosquitto/creepforce.conf` and `acl`, only the port and the
//! paths changed): TLS with client certificates, each client's user name its certificate's
//! CN, and the per-vehicle ACL. In the long suite (`--ignored`), which `.ci/run` runs after
//! installing Mosquitto; where it is missing these tests fail with the install command.
//!
//! - the fleet path of `fleet.rs` (uplink, then broker, killed with SIGKILL) over TLS through
//!   Mosquitto: every alert stored once;
//! - a client without a certificate, or with one the fleet CA did not sign, cannot connect;
//! - vehicle A's certificate cannot publish under vehicle B's topics, nor read B's acks.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use rumqttc::{Client, Connection, Event, MqttOptions, Packet, QoS, Transport};

use crate::fleet::{Broker, LIMIT, every_alert_once, free_port, kill};

/// What installs what these tests need.
const INSTALL: &str = "apt-get install -y mosquitto openssl";

const MOSQUITTO: &str = "/usr/sbin/mosquitto";

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the workspace")
        .to_owned()
}

/// Run `openssl` in `dir`; panics with its stderr (or the install command) on failure.
fn openssl(dir: &Path, args: &[&str]) {
    let out = Command::new("openssl")
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap_or_else(|e| panic!("openssl cannot be run ({e}): {INSTALL}"));
    assert!(
        out.status.success(),
        "openssl {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A client's PEM files.
pub(crate) struct ClientCert {
    pub ca: PathBuf,
    pub cert: PathBuf,
    pub key: PathBuf,
}

impl ClientCert {
    fn transport(&self) -> Transport {
        let read = |p: &Path| std::fs::read(p).expect("a PEM file");
        Transport::tls(
            read(&self.ca),
            Some((read(&self.cert), read(&self.key))),
            None,
        )
    }
}

/// A fleet CA with the broker's certificate, clients' certificates signed by it, and a
/// second, foreign CA (P-256 keys, valid two days).
pub(crate) struct Pki {
    dir: PathBuf,
}

impl Pki {
    pub(crate) fn new(dir: &Path) -> Self {
        std::fs::create_dir_all(dir).expect("the PKI directory");
        let pki = Self {
            dir: dir.to_owned(),
        };
        for ca in ["fleet-ca", "foreign-ca"] {
            openssl(
                dir,
                &[
                    "req",
                    "-x509",
                    "-newkey",
                    "ec",
                    "-pkeyopt",
                    "ec_paramgen_curve:prime256v1",
                    "-nodes",
                    "-keyout",
                    &format!("{ca}.key"),
                    "-out",
                    &format!("{ca}.pem"),
                    "-days",
                    "2",
                    "-subj",
                    &format!("/CN={ca}"),
                ],
            );
        }
        pki.sign(
            "fleet-ca",
            "broker",
            "localhost",
            "extendedKeyUsage=serverAuth\nsubjectAltName=DNS:localhost,IP:127.0.0.1\n",
        );
        pki
    }

    fn sign(&self, ca: &str, name: &str, cn: &str, ext: &str) -> ClientCert {
        let d = &self.dir;
        std::fs::write(
            d.join(format!("{name}.ext")),
            format!("basicConstraints=CA:FALSE\nkeyUsage=digitalSignature\n{ext}"),
        )
        .expect("the extensions file");
        let (key, csr, pem, extfile) = (
            format!("{name}.key"),
            format!("{name}.csr"),
            format!("{name}.pem"),
            format!("{name}.ext"),
        );
        openssl(
            d,
            &[
                "req",
                "-newkey",
                "ec",
                "-pkeyopt",
                "ec_paramgen_curve:prime256v1",
                "-nodes",
                "-keyout",
                &key,
                "-out",
                &csr,
                "-subj",
                &format!("/CN={cn}"),
            ],
        );
        openssl(
            d,
            &[
                "x509",
                "-req",
                "-in",
                &csr,
                "-CA",
                &format!("{ca}.pem"),
                "-CAkey",
                &format!("{ca}.key"),
                "-CAcreateserial",
                "-out",
                &pem,
                "-days",
                "2",
                "-extfile",
                &extfile,
            ],
        );
        ClientCert {
            ca: d.join("fleet-ca.pem"),
            cert: d.join(pem),
            key: d.join(key),
        }
    }

    /// A client certificate with CN `cn`, signed by the fleet CA.
    pub(crate) fn client(&self, cn: &str) -> ClientCert {
        self.sign(
            "fleet-ca",
            &format!("client-{cn}"),
            cn,
            "extendedKeyUsage=clientAuth\n",
        )
    }

    /// A client certificate with CN `cn`, signed by the foreign CA.
    fn foreign_client(&self, cn: &str) -> ClientCert {
        self.sign(
            "foreign-ca",
            &format!("foreign-{cn}"),
            cn,
            "extendedKeyUsage=clientAuth\n",
        )
    }
}

/// Mosquitto with the deployed config on a loopback port, killed when dropped.
pub(crate) struct Mosquitto {
    port: u16,
    dir: PathBuf,
    pki: Pki,
    child: Option<Child>,
}

impl Mosquitto {
    /// The deployed config and ACL under `dir`, with a fresh PKI; started.
    pub(crate) fn started(dir: &Path) -> Self {
        assert!(
            Path::new(MOSQUITTO).exists(),
            "{MOSQUITTO} is missing: {INSTALL}"
        );
        let port = free_port();
        let etc = dir.join("etc");
        let pki = Pki::new(&etc);
        let deployed = workspace().join("deploy/mosquitto");
        let conf = std::fs::read_to_string(deployed.join("creepforce.conf")).expect("the config");
        let persist = dir.join("persist");
        std::fs::create_dir_all(&persist).expect("the persistence directory");
        let mut text = conf.clone();
        for (from, to) in [
            (
                "listener 8883".to_owned(),
                format!("listener {port} 127.0.0.1"),
            ),
            (
                "/etc/mosquitto/creepforce/".to_owned(),
                format!("{}/", etc.display()),
            ),
            (
                "/var/lib/mosquitto/".to_owned(),
                format!("{}/", persist.display()),
            ),
        ] {
            assert!(
                text.contains(&from),
                "deploy/mosquitto/creepforce.conf lost `{from}`"
            );
            text = text.replace(&from, &to);
        }
        std::fs::copy(deployed.join("acl"), etc.join("acl")).expect("the ACL");
        text.push_str(&format!(
            "\n# the test's\nlog_dest file {}/mosquitto.log\nlog_type all\n",
            dir.display()
        ));
        // Run as root, Mosquitto changes to the user `mosquitto`, who cannot read the test's
        // files; the deployed config relies on the package's own user and paths.
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } == 0 {
            text.push_str("user root\n");
        }
        std::fs::write(dir.join("mosquitto.conf"), text).expect("the config");
        let mut m = Self {
            port,
            dir: dir.to_owned(),
            pki,
            child: None,
        };
        m.start();
        m
    }

    /// Its log, for a failure's message.
    fn log(&self) -> String {
        std::fs::read_to_string(self.dir.join("mosquitto.log")).unwrap_or_default()
    }

    /// A client on this broker with `transport`.
    fn client(&self, id: &str, transport: Option<Transport>) -> (Client, Connection) {
        let mut o = MqttOptions::new(id, "127.0.0.1", self.port);
        o.set_keep_alive(Duration::from_secs(5));
        if let Some(t) = transport {
            o.set_transport(t);
        }
        Client::new(o, 16)
    }
}

impl Broker for Mosquitto {
    fn port(&self) -> u16 {
        self.port
    }
    fn start(&mut self) {
        let log = std::fs::File::create(self.dir.join("mosquitto.stderr")).expect("a log");
        let child = Command::new(MOSQUITTO)
            .arg("-c")
            .arg(self.dir.join("mosquitto.conf"))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .unwrap_or_else(|e| panic!("{MOSQUITTO} cannot be started ({e}): {INSTALL}"));
        let mut child = child;
        let until = Instant::now() + LIMIT;
        while std::net::TcpStream::connect(("127.0.0.1", self.port)).is_err() {
            if let Ok(Some(status)) = child.try_wait() {
                panic!(
                    "mosquitto exited ({status}): {}{}",
                    std::fs::read_to_string(self.dir.join("mosquitto.stderr")).unwrap_or_default(),
                    self.log()
                );
            }
            assert!(
                Instant::now() < until,
                "mosquitto does not listen: {}",
                self.log()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        self.child = Some(child);
    }
    fn kill(&mut self) {
        if let Some(c) = self.child.take() {
            kill(c);
        }
    }
    fn map_args(&self) -> Vec<String> {
        let c = self.pki.client("adhesion-map");
        [
            ("--tls-ca", c.ca),
            ("--tls-cert", c.cert),
            ("--tls-key", c.key),
        ]
        .into_iter()
        .flat_map(|(k, v)| [k.to_owned(), v.display().to_string()])
        .collect()
    }
    fn uplink_config(&self, vehicle: &str) -> Option<PathBuf> {
        let c = self.pki.client(vehicle);
        let path = self.dir.join(format!("uplink-{vehicle}.toml"));
        std::fs::write(
            &path,
            format!(
                "[uplink]\ntls_ca = \"{}\"\ntls_cert = \"{}\"\ntls_key = \"{}\"\n",
                c.ca.display(),
                c.cert.display(),
                c.key.display()
            ),
        )
        .expect("the uplink's config");
        Some(path)
    }
}

impl Drop for Mosquitto {
    fn drop(&mut self) {
        self.kill();
    }
}

/// What a client's connection does first: `Ok` on the broker's CONNACK accepting it, `Err`
/// with the error otherwise (a refused TLS handshake, a closed connection, a refusal).
fn first_answer(connection: &mut Connection) -> Result<(), String> {
    let until = Instant::now() + LIMIT;
    while Instant::now() < until {
        match connection.recv_timeout(Duration::from_secs(1)) {
            Ok(Ok(Event::Incoming(Packet::ConnAck(a)))) => {
                return if a.code == rumqttc::ConnectReturnCode::Success {
                    Ok(())
                } else {
                    Err(format!("refused: {:?}", a.code))
                };
            }
            Ok(Ok(_)) | Err(_) => {}
            Ok(Err(e)) => return Err(e.to_string()),
        }
    }
    panic!("no answer from the broker within {LIMIT:?}");
}

#[test]
#[ignore = "long suite: needs Mosquitto (apt-get install -y mosquitto openssl)"]
fn every_alert_reaches_the_map_once_through_mosquitto_over_tls() {
    let _run = tests::shared();
    let d = tests::TestDir::new("mosquitto", "crashes");
    let mut broker = Mosquitto::started(&d.join("broker"));
    every_alert_once(&mut broker, &d);
}

#[test]
#[ignore = "long suite: needs Mosquitto (apt-get install -y mosquitto openssl)"]
fn the_uplinks_tls_config_passes_check_config() {
    let _run = tests::shared();
    let d = tests::TestDir::new("mosquitto", "check");
    let broker = Mosquitto::started(&d.join("broker"));
    let config = broker.uplink_config("v-check").expect("a config");
    let out = tests::output_within(
        Command::new(tests::bin_dir().join("fleet-uplink"))
            .args(["check-config", "--config"])
            .arg(&config),
        LIMIT,
    );
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    // And a key file that is not there is named with its key.
    let text = std::fs::read_to_string(&config).expect("config");
    let broken = d.join("broken.toml");
    std::fs::write(&broken, text.replace("client-v-check.key", "missing.key")).expect("write");
    let out = tests::output_within(
        Command::new(tests::bin_dir().join("fleet-uplink"))
            .args(["check-config", "--config"])
            .arg(&broken),
        LIMIT,
    );
    let report = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!out.status.success(), "{report}");
    assert!(report.contains("uplink.tls_key"), "{report}");
}

#[test]
#[ignore = "long suite: needs Mosquitto (apt-get install -y mosquitto openssl)"]
fn a_client_without_a_fleet_certificate_cannot_connect() {
    let _run = tests::shared();
    let d = tests::TestDir::new("mosquitto", "certs");
    let broker = Mosquitto::started(&d.join("broker"));
    // The control: a certificate of the fleet CA connects.
    let good = broker.pki.client("v-good");
    let (_c, mut conn) = broker.client("v-good", Some(good.transport()));
    assert_eq!(first_answer(&mut conn), Ok(()), "{}", broker.log());

    // TLS, the fleet CA trusted, no client certificate.
    let ca = std::fs::read(&good.ca).expect("the CA");
    let (_c, mut conn) = broker.client("v-none", Some(Transport::tls(ca, None, None)));
    let none = first_answer(&mut conn);
    assert!(none.is_err(), "connected without a certificate");

    // A certificate the fleet CA did not sign, CN of a real vehicle.
    let foreign = broker.pki.foreign_client("v-good");
    let (_c, mut conn) = broker.client("v-foreign", Some(foreign.transport()));
    let foreign = first_answer(&mut conn);
    assert!(foreign.is_err(), "connected with a foreign certificate");

    // Plain TCP to the TLS listener.
    let (_c, mut conn) = broker.client("v-plain", None);
    assert!(first_answer(&mut conn).is_err(), "connected without TLS");
    eprintln!("refused: no certificate: {none:?}; foreign: {foreign:?}");
}

/// The first `n` incoming packets on `connection` that `pick` keeps, within `within`.
fn incoming<T>(
    connection: &mut Connection,
    n: usize,
    within: Duration,
    mut pick: impl FnMut(Packet) -> Option<T>,
) -> Vec<T> {
    let mut got = Vec::new();
    let until = Instant::now() + within;
    while got.len() < n && Instant::now() < until {
        if let Ok(Ok(Event::Incoming(p))) = connection.recv_timeout(Duration::from_millis(100))
            && let Some(t) = pick(p)
        {
            got.push(t);
        }
    }
    got
}

/// The topics of the first `n` messages `connection` receives within `within`.
fn receive(connection: &mut Connection, n: usize, within: Duration) -> Vec<String> {
    incoming(connection, n, within, |p| match p {
        Packet::Publish(p) => Some(p.topic),
        _ => None,
    })
}

/// Wait for the SUBACK of a subscription on `connection` (after its CONNACK).
fn subscribed(connection: &mut Connection) {
    let acks = incoming(connection, 1, LIMIT, |p| {
        matches!(p, Packet::SubAck(_)).then_some(())
    });
    assert_eq!(acks.len(), 1, "no SUBACK within {LIMIT:?}");
}

/// Wait for `n` PUBACKs on `connection`.
fn published(connection: &mut Connection, n: usize) {
    let acks = incoming(connection, n, LIMIT, |p| {
        matches!(p, Packet::PubAck(_)).then_some(())
    });
    assert_eq!(acks.len(), n, "PUBACKs");
}

#[test]
#[ignore = "long suite: needs Mosquitto (apt-get install -y mosquitto openssl)"]
fn a_vehicle_cannot_publish_under_another_vehicles_topics() {
    let _run = tests::shared();
    let d = tests::TestDir::new("mosquitto", "acl");
    let broker = Mosquitto::started(&d.join("broker"));
    // The map's identity reads the fleet's alerts, summaries and status (as the map does).
    let map = broker.pki.client("adhesion-map");
    let (m, mut mconn) = broker.client("map", Some(map.transport()));
    assert_eq!(first_answer(&mut mconn), Ok(()), "{}", broker.log());
    for channel in ["alerts", "summary", "status"] {
        m.subscribe(format!("creepforce/test/+/{channel}"), QoS::AtLeastOnce)
            .expect("subscribe");
        subscribed(&mut mconn);
    }

    let a = broker.pki.client("veh-a");
    let (ca, mut aconn) = broker.client("veh-a", Some(a.transport()));
    assert_eq!(first_answer(&mut aconn), Ok(()), "{}", broker.log());
    // A publishes as B on each of B's channels, then on its own alerts topic.
    for channel in ["alerts", "summary", "status"] {
        ca.publish(
            format!("creepforce/test/veh-b/{channel}"),
            QoS::AtLeastOnce,
            false,
            format!("forged {channel}"),
        )
        .expect("publish");
    }
    ca.publish(
        "creepforce/test/veh-a/alerts",
        QoS::AtLeastOnce,
        false,
        "own alert",
    )
    .expect("publish");
    published(&mut aconn, 4);
    // The map sees A's own alert and no forgery (one client's messages are delivered in
    // order, so a forgery would have come first; a second more for stragglers).
    let mut got = receive(&mut mconn, 1, LIMIT);
    got.extend(receive(&mut mconn, 1, Duration::from_secs(1)));
    assert_eq!(got, ["creepforce/test/veh-a/alerts"], "{}", broker.log());
    let log = broker.log();
    for channel in ["alerts", "summary", "status"] {
        let denial = "Denied PUBLISH from veh-a";
        assert!(
            log.lines()
                .any(|l| l.contains(denial) && l.contains(&format!("veh-b/{channel}'"))),
            "no denial of veh-b/{channel} in the log: {log}"
        );
    }

    // A subscribes to B's acknowledgements and to its own; the map acknowledges B, then A.
    for own in ["veh-b", "veh-a"] {
        ca.subscribe(format!("creepforce/test/{own}/ack"), QoS::AtLeastOnce)
            .expect("subscribe");
        subscribed(&mut aconn);
    }
    for v in ["veh-b", "veh-a"] {
        m.publish(
            format!("creepforce/test/{v}/ack"),
            QoS::AtLeastOnce,
            false,
            format!("ack {v}"),
        )
        .expect("publish");
    }
    published(&mut mconn, 2);
    // A receives its own and never B's (which was sent first).
    let mut got = receive(&mut aconn, 1, LIMIT);
    got.extend(receive(&mut aconn, 1, Duration::from_secs(1)));
    assert_eq!(got, ["creepforce/test/veh-a/ack"], "{}", broker.log());
}
