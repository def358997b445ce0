//! The `adhesion-monitor` command line: file vs stdin, malformed input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use tests::TestDir;

fn bin(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_adhesion-monitor")).with_file_name(name)
}

fn run(exe: &str, args: &[&str]) -> Output {
    Command::new(bin(exe))
        .args(args)
        .output()
        .expect("binary runs")
}

/// Estimates (and frames, truth) of `duration` seconds of the switching scenario, in `dir`.
fn estimates(dir: &Path, duration: &str) -> PathBuf {
    let (f, t, e) = (
        dir.join("frames.csv"),
        dir.join("truth.csv"),
        dir.join("est.csv"),
    );
    let o = run(
        "sensor-gateway",
        &[
            "simulate",
            "--scenario",
            "switching",
            "--duration",
            duration,
            "--frames",
            f.to_str().unwrap(),
            "--truth",
            t.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = run(
        "estimator",
        &[
            "offline",
            "--frames",
            f.to_str().unwrap(),
            "--out",
            e.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    e
}

#[test]
fn alerts_are_identical_from_a_file_and_from_stdin() {
    let d = TestDir::new("mon-cli", "file-vs-stdin");
    let est = estimates(&d, "14");
    let from_file = run(
        "adhesion-monitor",
        &["offline", "--estimates", est.to_str().unwrap()],
    );
    assert!(
        from_file.status.success(),
        "{}",
        String::from_utf8_lossy(&from_file.stderr)
    );
    let from_stdin = Command::new(bin("adhesion-monitor"))
        .args(["offline", "--estimates", "-"])
        .stdin(std::fs::File::open(&est).unwrap())
        .stdout(Stdio::piped())
        .output()
        .unwrap();
    assert!(from_stdin.status.success());
    assert_eq!(from_file.stdout, from_stdin.stdout);
    let text = String::from_utf8(from_file.stdout).unwrap();
    let first: serde_json::Value =
        serde_json::from_str(text.lines().next().expect("an alert in 14 s of switching")).unwrap();
    assert_eq!(first["alert"], "LOW_ADHESION");
    assert_eq!(first["state"], "raised");
    for k in [
        "level",
        "confidence",
        "wheelsets",
        "t_s",
        "position_m",
        "seq",
        "id",
    ] {
        assert!(!first[k].is_null(), "{k} in {first}");
    }
    let o = run(
        "adhesion-monitor",
        &[
            "evaluate",
            "--truth",
            d.join("truth.csv").to_str().unwrap(),
            "--estimates",
            est.to_str().unwrap(),
            "--json",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["accuracy"]["dry"].as_f64().is_some() && v["transitions"][0]["from"] == "dry");
    assert!(v["false_alerts"].as_u64().is_some() && v["false_alerts_per_hour"].as_f64().is_some());
}

#[test]
fn the_monitor_classifies_what_the_estimator_smoothed_and_says_so() {
    // The estimator smooths over 15 frames by default: the monitor classifies the smoothed
    // estimates, all but the first ~140 (the filter converging, the window filling).
    let d = TestDir::new("mon-cli", "smoothing");
    let est = estimates(&d, "14");
    let o = run("adhesion-monitor", &["offline", "--estimates", s(&est)]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{err}");
    assert!(!o.stdout.is_empty(), "an alert in 14 s of switching");
    let needle = "14001 estimates, smoothed over 15 frames by the estimator: ";
    let counts = err.split(needle).nth(1).unwrap_or_else(|| panic!("{err}"));
    let smoothed: u64 = counts.split(' ').next().unwrap().parse().unwrap();
    assert!((13_800..14_001).contains(&smoothed), "{err}");
    // Estimates without smoothing are classified with the settings for the filter's own.
    let raw = d.join("raw.csv");
    let o = run(
        "estimator",
        &[
            "offline",
            "--frames",
            s(&d.join("frames.csv")),
            "--out",
            s(&raw),
            "--smoothing-lag",
            "0",
        ],
    );
    assert!(o.status.success());
    let o = run("adhesion-monitor", &["offline", "--estimates", s(&raw)]);
    assert!(o.status.success());
    assert!(!o.stdout.is_empty());
    assert!(!String::from_utf8_lossy(&o.stderr).contains("smoothed over"));
}

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

#[test]
fn malformed_estimates_give_file_line_and_column() {
    let d = TestDir::new("mon-cli", "malformed");
    let est = std::fs::read_to_string(estimates(&d, "1")).unwrap();
    let lines: Vec<&str> = est.lines().collect();
    let mut bad_number: Vec<String> = lines[4].split(',').map(String::from).collect();
    bad_number[3] = "x1".into();
    let cases = [
        (
            "text",
            format!(
                "{}\n{}\n{}\n{}\n{}\n",
                lines[0],
                lines[1],
                lines[2],
                lines[3],
                bad_number.join(",")
            ),
            ":5: column 4 (`F_FR`): not a number: \"x1\"",
        ),
        (
            "short",
            format!(
                "{}\n{}\n{}\n",
                lines[0],
                lines[1],
                &lines[2][..lines[2].rfind(',').unwrap()]
            ),
            ":3: expected",
        ),
        (
            "missing",
            format!(
                "{}\n{}\n",
                lines[0].replace(",xi_y_RF,", ",xi_RF,"),
                lines[1]
            ),
            ":1: bad header: missing column `xi_y_RF`",
        ),
        (
            "half-smoothed",
            format!(
                "{}\n{}\n",
                lines[0].replace("smoothed_F_RR", "smoothed_F"),
                lines[1]
            ),
            ":1: bad header: missing column `smoothed_F_RR`",
        ),
        (
            "backwards",
            format!(
                "{}\n{}\n{}\n{}\n{}\n",
                lines[0], lines[1], lines[2], lines[4], lines[3]
            ),
            ":5: time must increase",
        ),
    ];
    for (name, content, needle) in cases {
        let path = d.join(format!("bad-{name}.csv"));
        std::fs::write(&path, content).unwrap();
        let o = run(
            "adhesion-monitor",
            &["offline", "--estimates", path.to_str().unwrap()],
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert!(
            err.contains(path.to_str().unwrap()) && err.contains(needle),
            "{name}: {err}"
        );
        assert!(!err.contains("panicked"));
    }
}

#[test]
fn on_a_route_each_wheelset_is_judged_and_alerted_and_another_route_is_refused() {
    // `demo` with the onboard set, seed 4: the trailer axles brake on the leaf patch (from
    // 1300 m) and read low there, nowhere else; the motored axles never roll free under this
    // driver, and `demo` brakes only on the leaf patch, so they are not calibrated against
    // the law either, and say so. The alerts come from those judgements.
    let dir = TestDir::new("mon-cli", "longitudinal");
    let (t, e, judgements) = (
        dir.join("truth.csv"),
        dir.join("est.csv"),
        dir.join("judgements.csv"),
    );
    let o = route_files(
        &dir,
        "demo",
        &["--seed", "4", "--truth", s(&t)],
        &[],
        &["--judgements", s(&judgements)],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("judged on route `demo`")
            && stderr.contains("RF: unknown")
            && stderr.contains("not_calibrated"),
        "{stderr}"
    );
    // One LOW_ADHESION episode, raised on the patch.
    let alerts: Vec<serde_json::Value> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let raised: Vec<_> = alerts.iter().filter(|a| a["state"] == "raised").collect();
    assert_eq!(raised.len(), 1, "{alerts:?}");
    assert!(raised[0]["span_start_m"].as_f64().unwrap() > 1290.0);
    let text = std::fs::read_to_string(&judgements).unwrap();
    let rows: Vec<Vec<&str>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert!(!rows.is_empty());
    let lowish = |v: &str| matches!(v, "low" | "very_low" | "low_or_very_low" | "wet_or_low");
    let mut on_patch = 0;
    for r in &rows {
        let (position, wheelset, level) = (r[1].parse::<f64>().unwrap(), r[2], r[3]);
        if lowish(level) {
            // The front wheelset leads the body centre by 10.25 m.
            assert!(position > 1280.0, "{wheelset} read {level} at {position} m");
            on_patch += 1;
        }
        if matches!(wheelset, "RF" | "RR") {
            assert_eq!(level, "unknown", "{r:?}");
        }
    }
    assert!(on_patch >= 20, "{on_patch} low windows on the leaf patch");
    // The evaluation against the truth: the leaf patch alerted within 1 s of the first
    // braked wheelset on it, no false alert, no wrong level.
    let o = run(
        "adhesion-monitor",
        &[
            "evaluate",
            "--truth",
            s(&t),
            "--estimates",
            s(&e),
            "--route",
            "demo",
            "--json",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for key in [
        "sections",
        "confusion",
        "false_alerts",
        "false_alerts_per_hour",
    ] {
        assert!(!report[key].is_null(), "{key} missing: {report}");
    }
    assert_eq!(report["false_alerts"], 0);
    assert_eq!(report["wrong_s"], 0.0);
    let sections = report["sections"].as_array().unwrap();
    let patch = sections.last().unwrap();
    for key in [
        "start_m",
        "end_m",
        "level",
        "reported",
        "alert_delay_s",
        "missed",
    ] {
        assert!(patch.get(key).is_some(), "{key} missing: {patch}");
    }
    assert_eq!(patch["level"], "low");
    assert_eq!(patch["missed"], false);
    assert!(
        patch["alert_delay_braked_s"].as_f64().unwrap() <= 1.0,
        "{patch}"
    );
    assert!(report["confusion"]["low"]["low"].as_f64().unwrap() > 0.0);
    // The same estimates against another route: refused, naming the line.
    let o = run(
        "adhesion-monitor",
        &[
            "offline",
            "--estimates",
            s(&e),
            "--out",
            "-",
            "--route",
            "line",
        ],
    );
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("line 2: route_checksum"), "{stderr}");
}

/// `sensor-gateway simulate --route <route> --sensors onboard` into `dir`'s `frames.csv`,
/// `estimator offline` into its `est.csv`, and `adhesion-monitor offline` with the alerts on
/// stdout, each with its `extra` arguments: the monitor's output, after the first two
/// succeeded.
fn route_files(
    dir: &Path,
    route: &str,
    simulate_extra: &[&str],
    estimator_extra: &[&str],
    monitor_extra: &[&str],
) -> Output {
    let (f, e) = (dir.join("frames.csv"), dir.join("est.csv"));
    let stage = |exe: &str, args: &[&str], extra: &[&str]| run(exe, &[args, extra].concat());
    let o = stage(
        "sensor-gateway",
        &[
            "simulate",
            "--route",
            route,
            "--sensors",
            "onboard",
            "--frames",
            s(&f),
        ],
        simulate_extra,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = stage(
        "estimator",
        &[
            "offline",
            "--frames",
            s(&f),
            "--out",
            s(&e),
            "--route",
            route,
        ],
        estimator_extra,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    stage(
        "adhesion-monitor",
        &[
            "offline",
            "--estimates",
            s(&e),
            "--out",
            "-",
            "--route",
            route,
        ],
        monitor_extra,
    )
}

/// Run `seed` of vehicle 2 on `line` with the onboard set under `polach2005` for `duration`
/// s, through the three stages with the two calibration state files in `dir`: the monitor's
/// stderr.
fn line_day(dir: &Path, seed: &str, duration: &str) -> String {
    let (radii, offsets) = (dir.join("radii.toml"), dir.join("offsets.toml"));
    let law = ["--creep-law", "polach2005"];
    let o = route_files(
        dir,
        "line",
        &[
            &law[..],
            &[
                "--seed",
                seed,
                "--vehicle-seed",
                "2",
                "--duration",
                duration,
            ],
        ]
        .concat(),
        &["--calibration-state", s(&radii)],
        &[&law[..], &["--calibration-state", s(&offsets)]].concat(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The seconds of `reason` (a level or why unknown) in wheelset `w`'s line of the monitor's
/// summary (0 when absent).
fn unknown_s(stderr: &str, w: &str, reason: &str) -> f64 {
    let line = stderr
        .lines()
        .find(|l| l.starts_with(&format!("  {w}: ")))
        .unwrap_or_else(|| panic!("no {w} line: {stderr}"));
    line.split(&format!("{reason} "))
        .nth(1)
        .map_or(0.0, |rest| rest.split(' ').next().unwrap().parse().unwrap())
}

#[test]
fn the_calibration_is_carried_from_one_run_of_a_vehicle_to_the_next_and_a_bad_file_is_named() {
    // Day one, 150 s of `line`: the trailer axles' radii learnt free rolling, the motored
    // axles' offsets against the law while braking; both written. Day two, its first 30 s
    // (the start's traction): judged from the first second instead of `not_calibrated`.
    let dir = TestDir::new("mon-cli", "carried");
    let first = line_day(&dir, "1002", "150");
    assert!(first.contains("no calibration state at"), "{first}");
    let radii = std::fs::read_to_string(dir.join("radii.toml")).unwrap();
    let offsets = std::fs::read_to_string(dir.join("offsets.toml")).unwrap();
    assert!(
        radii.contains("quantity = \"radius_m\"") && radii.contains("wheelset = \"FF\""),
        "{radii}"
    );
    assert!(
        offsets.contains("quantity = \"creepage_offset\"")
            && offsets.contains("\"RF\"")
            && offsets.contains("[[wheel]]\nwheelset = \"FF\"\nradius_ratio = "),
        "{offsets}\n{first}"
    );
    let fresh = TestDir::new("mon-cli", "uncarried");
    let uncarried = line_day(&fresh, "2", "30");
    let carried = line_day(&dir, "2", "30");
    assert!(
        carried.contains("creepage offsets carried from"),
        "{carried}"
    );
    // The estimator flags the trailer axles' carried radii until their first second of free
    // rolling has checked them (bit 8 of `axle_health`), and the monitor waits for that.
    let estimates = std::fs::read_to_string(dir.join("est.csv")).unwrap();
    let mut rows = estimates.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = rows.next().unwrap().split(',').collect();
    let column = header.iter().position(|c| *c == "axle_health_FF").unwrap();
    let carried_flag: Vec<bool> = rows
        .map(|r| r.split(',').nth(column).unwrap().parse::<u8>().unwrap() & 8 != 0)
        .collect();
    assert!(carried_flag[0] && !carried_flag[carried_flag.len() - 1]);
    // The start is traction, on the motored axles alone: judged from the trailer axles'
    // first radius of the day (1 s of free rolling) instead of after 50 braking windows.
    for w in ["RF", "RR"] {
        let (before, after) = (
            unknown_s(&uncarried, w, "not_calibrated"),
            unknown_s(&carried, w, "not_calibrated"),
        );
        assert!(
            before > 5.0 && after <= 1.5,
            "{w}: {before} s, {after} s\n{carried}"
        );
        assert!(unknown_s(&carried, w, "dry") > 5.0, "{carried}");
    }
    // A bad file: the error names the file, the line and the field, and nothing is run.
    std::fs::write(
        dir.join("offsets.toml"),
        offsets.replacen("sd = ", "sd = -", 1),
    )
    .unwrap();
    let o = run(
        "adhesion-monitor",
        &[
            "offline",
            "--estimates",
            s(&dir.join("est.csv")),
            "--out",
            "-",
            "--route",
            "line",
            "--calibration-state",
            s(&dir.join("offsets.toml")),
        ],
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && o.stdout.is_empty(), "{stderr}");
    assert!(
        stderr.contains("offsets.toml:") && stderr.contains("`axle[0].sd`: -"),
        "{stderr}"
    );
}
