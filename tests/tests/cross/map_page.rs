//! The map's web page in headless Chromium (long suite: `.ci/run` installs Chromium; where it
//! is missing the test fails with the install command). Alerts at known spans go through a
//! broker into `adhesion-map`; Chromium loads the page at a fixed time and screenshots it;
//! the line's pixels at those spans must be in the level's colour, and grey where no train
//! reported.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, SystemTime};

use bench::fleet::http_get_json;
use fleet_protocol::{AlertContext, AlertMessage};
use rumqttc::{Client, Event, MqttOptions, Packet, QoS};
use shm_types::{AdhesionLevel, AlertState, JudgementSource, WheelsetMask};

use crate::fleet::{Broker, Embedded, LIMIT, Reaper, alert, free_port, start_map, stop};

const CHROMIUM: &str = "/usr/bin/chromium";
const INSTALL: &str = "apt-get install -y chromium";

/// The page's colours (`adhesion-map/src/page.html`, `COLOURS` and the empty line).
const GOOD: [u8; 3] = [0x2e, 0x7d, 0x32];
const LOW: [u8; 3] = [0xef, 0x6c, 0x00];
const VERY_LOW: [u8; 3] = [0xc6, 0x28, 0x28];
const NO_REPORT: [u8; 3] = [0xbb, 0xbb, 0xbb];

/// An RGBA screenshot.
struct Picture {
    width: usize,
    height: usize,
    rgba: Vec<u8>,
}

impl Picture {
    fn read(path: &Path) -> Self {
        let file = std::fs::File::open(path).expect("the screenshot");
        let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
        decoder.set_transformations(png::Transformations::normalize_to_color8());
        let mut reader = decoder.read_info().expect("a PNG");
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).expect("a frame");
        let channels = info.color_type.samples();
        let mut rgba = Vec::with_capacity(info.width as usize * info.height as usize * 4);
        for px in buf[..info.buffer_size()].chunks(channels) {
            match channels {
                3 => rgba.extend_from_slice(&[px[0], px[1], px[2], 255]),
                4 => rgba.extend_from_slice(px),
                n => panic!("a PNG of {n} channels"),
            }
        }
        Picture {
            width: info.width as usize,
            height: info.height as usize,
            rgba,
        }
    }

    fn rgb(&self, x: usize, y: usize) -> [u8; 3] {
        let i = 4 * (y * self.width + x);
        [self.rgba[i], self.rgba[i + 1], self.rgba[i + 2]]
    }
}

fn near(a: [u8; 3], b: [u8; 3]) -> bool {
    a.iter().zip(b).all(|(&p, q)| p.abs_diff(q) <= 6)
}

/// The drawn line: the row with the most pixels in one of the line's colours, and the first
/// and last such pixel on it (the line spans the route, 0 m to its length).
fn find_line(p: &Picture) -> (usize, usize, usize) {
    let colours = [GOOD, LOW, VERY_LOW, NO_REPORT];
    let on_line = |x, y| colours.iter().any(|&c| near(p.rgb(x, y), c));
    let (row, count) = (0..p.height)
        .map(|y| (y, (0..p.width).filter(|&x| on_line(x, y)).count()))
        .max_by_key(|&(_, n)| n)
        .expect("rows");
    assert!(
        count > p.width / 2,
        "no line in the screenshot ({count} px)"
    );
    let first = (0..p.width).find(|&x| on_line(x, row)).expect("first");
    let last = (0..p.width).rev().find(|&x| on_line(x, row)).expect("last");
    (row, first, last)
}

/// Publish `messages` as vehicle `v1` of fleet `test` and wait for their PUBACKs.
fn publish(port: u16, messages: &[AlertMessage]) {
    let mut o = MqttOptions::new("page-test-v1", "127.0.0.1", port);
    o.set_keep_alive(Duration::from_secs(5));
    let (client, mut connection) = Client::new(o, 16);
    for m in messages {
        client
            .publish(
                "creepforce/test/v1/alerts",
                QoS::AtLeastOnce,
                false,
                m.to_json(),
            )
            .expect("publish");
    }
    let mut acked = 0;
    for n in connection.iter() {
        if let Ok(Event::Incoming(Packet::PubAck(_))) = n {
            acked += 1;
            if acked == messages.len() {
                break;
            }
        }
    }
}

#[test]
#[ignore = "long suite: needs Chromium (apt-get install -y chromium)"]
fn the_page_draws_each_segment_in_its_levels_colour() {
    let _run = tests::shared();
    assert!(
        Path::new(CHROMIUM).exists(),
        "{CHROMIUM} is missing: {INSTALL}"
    );
    let d = tests::TestDir::new("map-page", "colours");
    let broker = Embedded::started();
    let http = format!("127.0.0.1:{}", free_port());
    let mut reaper = Reaper::default();
    let map = start_map(&broker, &http, &d.join("map.sqlite"), "map-page");
    reaper.add(&map);
    eventually_json(&http, "/api/stats");
    // Give the map its subscription before publishing.
    std::thread::sleep(Duration::from_millis(500));

    let now_ms = fleet_protocol::time::unix_ms(SystemTime::now());
    let now_ns = runtime::monotonic_ns();
    // (event, state, level, span): low at 2 km, very low at 5 km, low then cleared at 8 km.
    let reports = [
        (1, AlertState::Raised, AdhesionLevel::Low, 2010.0),
        (2, AlertState::Raised, AdhesionLevel::VeryLow, 5010.0),
        (3, AlertState::Raised, AdhesionLevel::Low, 8010.0),
        (4, AlertState::Cleared, AdhesionLevel::Wet, 8010.0),
    ];
    let messages: Vec<AlertMessage> = reports
        .iter()
        .map(|&(event, state, level, start)| {
            let mut a = alert(event, event.min(3), now_ns);
            a.state = state.to_wire();
            a.level = level.to_wire();
            // FF and FR point to it, FR judged from its bogie's evidence.
            a.wheelsets = (WheelsetMask::FF | WheelsetMask::FR).bits();
            a.wheelset_levels = [level.to_wire(); 4];
            a.wheelset_sources = [
                JudgementSource::Longitudinal,
                JudgementSource::Bogie,
                JudgementSource::None,
                JudgementSource::None,
            ]
            .map(JudgementSource::to_wire);
            (a.span_start_m, a.span_end_m, a.position) = (start, start + 80.0, start + 80.0);
            let ctx = AlertContext {
                vehicle: "v1",
                event,
                oldest_queued: event,
                route: Some("line"),
                utc_ms: now_ms - 60_000 + event as i64 * 1000,
            };
            AlertMessage::from_wire(&a, &ctx).expect("a message")
        })
        .collect();
    publish(broker.port(), &messages);
    let at = now_ms + 1000;
    let seg = tests::eventually("three segments", LIMIT, || {
        let v = http_get_json(&http, &format!("/api/segments?route=line&at={at}"))?;
        (v["segments"].as_array()?.len() == 3).then_some(v)
    });
    eprintln!("segments: {seg}");

    let shot = d.join("page.png");
    let profile = d.join("chromium-profile");
    let url = format!("http://{http}/?route=line&length=10000&at={at}");
    let out = chromium(
        &profile,
        &[format!("--screenshot={}", shot.display()), url.clone()],
    );
    assert!(
        shot.exists(),
        "Chromium wrote no screenshot: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Kept to look at: target/tmp/map-page.png.
    let _ = std::fs::copy(
        &shot,
        Path::new(env!("CARGO_TARGET_TMPDIR")).join("map-page.png"),
    );
    let p = Picture::read(&shot);
    let (row, first, last) = find_line(&p);
    let at_m = |m: f64| first + ((m / 10_000.0) * (last + 1 - first) as f64) as usize;
    let sample = |m: f64| p.rgb(at_m(m), row);
    for (m, colour, what) in [
        (500.0, NO_REPORT, "no report at 0.5 km"),
        (2050.0, LOW, "low at 2 km"),
        (3500.0, NO_REPORT, "no report at 3.5 km"),
        (5050.0, VERY_LOW, "very low at 5 km"),
        (8050.0, GOOD, "good (cleared) at 8 km"),
        (9500.0, NO_REPORT, "no report at 9.5 km"),
    ] {
        assert!(
            near(sample(m), colour),
            "{what}: pixel ({}, {row}) is {:?}, not {colour:?} (line at x {first}..{last}; \
             screenshot {})",
            at_m(m),
            sample(m),
            shot.display()
        );
    }
    // The reports behind it: the page's table lists the four, newest first.
    let dom = chromium(&profile, &["--dump-dom".to_owned(), url.clone()]);
    let dom = String::from_utf8_lossy(&dom.stdout);
    let table = dom
        .split_once(r#"<tbody id="reports">"#)
        .and_then(|(_, t)| t.split_once("</tbody>"))
        .map(|(t, _)| t)
        .unwrap_or_else(|| panic!("no reports table in {dom}"));
    let states: Vec<&str> = table
        .split("<tr>")
        .skip(1)
        .filter_map(|row| row.split("<td>").nth(3)?.split("</td>").next())
        .collect();
    assert_eq!(states, ["cleared", "raised", "raised", "raised"], "{table}");
    // Each row names its wheelsets with their own levels and which its bogie judged.
    let wheelsets: Vec<&str> = table
        .split("<tr>")
        .skip(1)
        .filter_map(|row| row.split("<td>").nth(5)?.split("</td>").next())
        .collect();
    assert_eq!(
        wheelsets,
        [
            "FF wet, FR wet (bogie)",
            "FF low, FR low (bogie)",
            "FF very_low, FR very_low (bogie)",
            "FF low, FR low (bogie)"
        ],
        "{table}"
    );
    stop(map, "adhesion-map");
    drop(broker);
}

/// Headless Chromium, as the machine's notes say it runs here (no background networking, a
/// fresh profile), with `args` after the common ones.
fn chromium(profile: &Path, args: &[String]) -> std::process::Output {
    tests::output_within(
        Command::new(CHROMIUM)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--hide-scrollbars",
                "--force-device-scale-factor=1",
                "--window-size=1400,500",
                "--virtual-time-budget=10000",
            ])
            .arg(format!("--user-data-dir={}", profile.display()))
            .args(args),
        Duration::from_secs(120),
    )
}

fn eventually_json(http: &str, path: &str) -> serde_json::Value {
    tests::eventually(&format!("{path} answers"), LIMIT, || {
        http_get_json(http, path)
    })
}
