//! The teaching examples of the product crates run and do what their doc comments say:
//! `estimate_csv` (the library on a CSV file), `own_driver` (frames from your own driver
//! into a running estimator) and `subscribe_alerts` (alerts from a running monitor).

use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

use tests::{TestDir, bin_dir, json, output_within, s, spawn, wait};

/// `target/<profile>/examples/<name>` (`cargo test --workspace` builds the examples).
fn example(name: &str) -> PathBuf {
    let p = bin_dir().join("examples").join(name);
    assert!(
        p.is_file(),
        "{} missing: run `cargo test --workspace`",
        p.display()
    );
    p
}

fn simulate(dir: &std::path::Path, scenario: &str, duration: &str) -> PathBuf {
    let frames = dir.join("frames.csv");
    let o = output_within(
        Command::new(bin_dir().join("sensor-gateway")).args([
            "simulate",
            "--scenario",
            scenario,
            "--duration",
            duration,
            "--frames",
            s(&frames),
        ]),
        Duration::from_secs(120),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    frames
}

#[test]
fn estimate_csv_prints_the_forces_once_a_second_and_names_a_bad_line() {
    let _run = tests::shared();
    let d = TestDir::new("examples", "estimate-csv");
    let frames = simulate(&d, "dry", "3");
    let o = output_within(
        Command::new(example("estimate_csv")).arg(s(&frames)),
        Duration::from_secs(120),
    );
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows: Vec<&str> = out.lines().skip(1).collect();
    assert_eq!(rows.len(), 4, "t = 0, 1, 2, 3 s: {out}");
    // By 1 s the smoother's window is full and the filter has settled.
    assert!(rows[1].contains("[["), "smoothed forces at 1 s: {out}");
    let text = std::fs::read_to_string(&frames).unwrap();
    let bad: String = text.lines().take(4).collect::<Vec<_>>().join("\n") + "\n1,2,x\n";
    let bad_path = d.join("bad.csv");
    std::fs::write(&bad_path, bad).unwrap();
    let o = output_within(
        Command::new(example("estimate_csv")).arg(s(&bad_path)),
        Duration::from_secs(60),
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains(&format!("{}:5:", s(&bad_path))), "{err}");
}

#[test]
fn own_driver_frames_reach_a_running_estimator() {
    let _run = tests::alone();
    let d = TestDir::new("examples", "own-driver");
    let vehicle = format!("ex-driver-{}", std::process::id());
    let summary = d.join("est.json");
    let driver = example("own_driver");
    let mut est = spawn(
        "estimator",
        &[
            "run",
            "--vehicle-id",
            &vehicle,
            "--exit-on-eos",
            "--summary-json",
            s(&summary),
        ],
        None,
    );
    let o = output_within(
        Command::new(driver).args([&vehicle, "0.5"]),
        Duration::from_secs(60),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(wait(&mut est, "estimator", Duration::from_secs(30)), 0);
    let v = json(&summary);
    assert_eq!(v["frames_received"], 501, "{v}");
    assert_eq!(v["frames_estimated"], 501, "{v}");
}

#[test]
fn subscribe_alerts_prints_the_alerts_of_a_running_monitor() {
    let _run = tests::alone();
    let d = TestDir::new("examples", "subscribe");
    let vehicle = format!("ex-alerts-{}", std::process::id());
    let frames = simulate(&d, "switching", "14");
    let listen = d.join("listen.txt");
    let mut sub = std::process::Command::new(example("subscribe_alerts"))
        .args([&vehicle, "25"])
        .stdout(std::fs::File::create(&listen).unwrap())
        .spawn()
        .unwrap();
    // The subscriber is up when it has said where it listens.
    let start = std::time::Instant::now();
    while !std::fs::read_to_string(&listen).is_ok_and(|t| t.contains("listening")) {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "subscriber never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let v = ["--vehicle-id", &vehicle];
    let mut mon = spawn(
        "adhesion-monitor",
        &[&["run", "--exit-on-eos"], &v[..]].concat(),
        None,
    );
    let mut est = spawn(
        "estimator",
        &[&["run", "--exit-on-eos", "--wait-subscribers", "1"], &v[..]].concat(),
        None,
    );
    let mut gw = spawn(
        "sensor-gateway",
        &[
            &["run", "--source", s(&frames), "--wait-subscribers", "1"],
            &v[..],
        ]
        .concat(),
        None,
    );
    for (p, name) in [
        (&mut gw, "gateway"),
        (&mut est, "estimator"),
        (&mut mon, "monitor"),
    ] {
        assert_eq!(wait(p, name, Duration::from_secs(60)), 0, "{name}");
    }
    assert_eq!(wait(&mut sub, "subscriber", Duration::from_secs(40)), 0);
    let out = std::fs::read_to_string(&listen).unwrap();
    assert!(
        out.lines()
            .any(|l| l.contains("LOW_ADHESION raised level low")),
        "{out}"
    );
}
