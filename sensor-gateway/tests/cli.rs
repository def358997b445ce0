//! The `sensor-gateway` command line, run as a user would.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use tests::TestDir;

fn gateway(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sensor-gateway"))
        .args(args)
        .output()
        .expect("sensor-gateway runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn simulate(seed: &str, frames: &Path, truth: &Path) {
    let o = gateway(&[
        "simulate",
        "--scenario",
        "switching",
        "--duration",
        "2",
        "--seed",
        seed,
        "--frames",
        frames.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn same_seed_gives_byte_identical_files_and_another_seed_differs() {
    let d = TestDir::new("sg-cli", "seeds");
    let (f1, t1, f2, t2, f3, t3) = (
        d.join("f1.csv"),
        d.join("t1.csv"),
        d.join("f2.csv"),
        d.join("t2.csv"),
        d.join("f3.csv"),
        d.join("t3.csv"),
    );
    simulate("7", &f1, &t1);
    simulate("7", &f2, &t2);
    simulate("8", &f3, &t3);
    let read = |p: &PathBuf| std::fs::read(p).unwrap();
    assert_eq!(read(&f1), read(&f2));
    assert_eq!(read(&t1), read(&t2));
    assert_ne!(read(&f1), read(&f3));
    assert_ne!(read(&t1), read(&t3));
    let text = String::from_utf8(read(&f1)).unwrap();
    assert_eq!(text.lines().count(), 2002, "header + 2001 frames");
}

#[test]
fn frames_to_stdout_match_the_file() {
    let d = TestDir::new("sg-cli", "stdout");
    let f = d.join("stdout-ref.csv");
    let o = gateway(&[
        "simulate",
        "--scenario",
        "wet",
        "--duration",
        "0.5",
        "--sensors",
        "inertial",
        "--frames",
        f.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let o = gateway(&[
        "simulate",
        "--scenario",
        "wet",
        "--duration",
        "0.5",
        "--sensors",
        "inertial",
        "--frames",
        "-",
    ]);
    assert!(o.status.success());
    assert_eq!(o.stdout, std::fs::read(&f).unwrap());
    let header = String::from_utf8_lossy(&o.stdout)
        .lines()
        .next()
        .unwrap()
        .to_string();
    assert!(
        header.starts_with("t,seq,ay_FF,yawrate_FF,ay_FR"),
        "{header}"
    );
}

#[test]
fn bad_scenario_files_and_arguments_give_one_line_errors() {
    let d = TestDir::new("sg-cli", "bad-scenario");
    let cases: Vec<(String, &str)> = vec![
        ("rate = -3.0".into(), "key `rate`"),
        ("rate = \"fast\"".into(), "rate"),
        ("rate = 1000.0\nwheels = 3".into(), "wheels"),
    ];
    for (i, (line, needle)) in cases.iter().enumerate() {
        let text = format!(
            "name = \"x\"\nvehicle = \"ward2011\"\nseed = 1\n{line}\nmax_step = 2.5e-4\nduration = 1.0\n[track]\nlevel = \"low\"\n[adhesion]\ninitial = \"dry\"\n[sensors]\nset = \"full-state\"\n"
        );
        let path = d.join(format!("bad{i}.toml"));
        std::fs::write(&path, text).unwrap();
        let o = gateway(&[
            "simulate",
            "--scenario",
            path.to_str().unwrap(),
            "--frames",
            "-",
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
        assert!(
            err.contains(path.to_str().unwrap()) && err.contains(needle),
            "{err}"
        );
        assert!(!err.contains("panicked"));
    }
    // A vehicle parameter file with a bad value, named by the scenario.
    let params = d.join("veh.toml");
    let good = String::from_utf8(gateway(&["params"]).stdout).unwrap();
    std::fs::write(&params, good.replace("k_y1 = 40000000.0", "k_y1 = -1.0")).unwrap();
    let scen = d.join("uses-veh.toml");
    std::fs::write(
        &scen,
        "name = \"x\"\nvehicle = \"veh.toml\"\nseed = 1\nrate = 1000.0\nmax_step = 2.5e-4\nduration = 1.0\n[track]\nlevel = \"low\"\n[adhesion]\ninitial = \"dry\"\n[sensors]\nset = \"full-state\"\n",
    )
    .unwrap();
    let o = gateway(&[
        "simulate",
        "--scenario",
        scen.to_str().unwrap(),
        "--frames",
        "-",
    ]);
    let err = stderr(&o);
    assert!(!o.status.success());
    assert!(
        err.contains("veh.toml") && err.contains("suspension.k_y1"),
        "{err}"
    );

    for args in [
        vec!["simulate", "--scenario", "nope", "--frames", "-"],
        vec![
            "simulate",
            "--scenario",
            "dry",
            "--sensors",
            "radar",
            "--frames",
            "-",
        ],
        vec![
            "simulate",
            "--scenario",
            "dry",
            "--rate",
            "-1",
            "--frames",
            "-",
        ],
        vec![
            "simulate",
            "--scenario",
            "dry",
            "--duration",
            "abc",
            "--frames",
            "-",
        ],
        vec!["eigen", "--speed", "-4"],
        vec!["critical-speed", "--adhesion", "icy"],
    ] {
        let o = gateway(&args);
        let err = stderr(&o);
        assert!(!o.status.success(), "{args:?}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(err.contains("error"), "{args:?}: {err}");
    }
}

#[test]
fn params_preset_round_trips_and_eigen_reports_json() {
    let d = TestDir::new("sg-cli", "params");
    let o = gateway(&["params", "--preset", "ward2011"]);
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(text.contains("m_v = 22000.0") && text.contains("m_w = 1250.0"));
    let path = d.join("ward.toml");
    std::fs::write(&path, &text).unwrap();
    let o = gateway(&[
        "critical-speed",
        "--json",
        "--params",
        path.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let speed = v["critical_speed_mps"].as_f64().unwrap();
    let freq = v["hunting_frequency_hz"].as_f64().unwrap();
    assert!(speed > 20.0 && freq > 0.0, "{v}");
    let o = gateway(&["eigen", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let modes = v["modes"].as_array().unwrap();
    assert!(modes.len() >= 14);
    assert!(
        modes
            .iter()
            .all(|m| m["damping_ratio"].as_f64().unwrap() > 0.0),
        "stable at 20 m/s"
    );
}

#[test]
fn creep_curves_csv_has_the_four_levels() {
    let d = TestDir::new("sg-cli", "creep-curves");
    let svg = d.join("creep.svg");
    let o = gateway(&["creep-curves", "--plot", svg.to_str().unwrap()]);
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("creepage,dry,wet,low,very_low"));
    let last: Vec<f64> = lines
        .last()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(last[0], 0.05);
    // Saturated: ordered by friction level, and below μ0.
    assert!(last[1] > last[2] && last[2] > last[3] && last[3] > last[4]);
    assert!(last[1] < 0.55 && last[4] < 0.03);
    assert!(std::fs::read_to_string(svg).unwrap().starts_with("<svg"));
}

#[test]
fn creep_curves_under_polach2005_keep_the_columns_and_lower_the_wet_slope() {
    let rows = |law: &str| -> Vec<Vec<f64>> {
        let o = gateway(&["creep-curves", "--creep-law", law]);
        assert!(o.status.success(), "{}", stderr(&o));
        let text = String::from_utf8(o.stdout).unwrap();
        assert_eq!(text.lines().next(), Some("creepage,dry,wet,low,very_low"));
        text.lines()
            .skip(1)
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect()
    };
    let (table1, polach) = (rows("table1"), rows("polach2005"));
    assert_eq!(table1.len(), polach.len());
    // ξ = 1e-4 (row 1): wet nearly dry under table1, under a third of it under polach2005.
    let small = 1;
    assert_eq!(polach[small][1], table1[small][1]);
    assert!(table1[small][2] > 0.95 * table1[small][1]);
    assert!(polach[small][2] < 0.33 * polach[small][1]);
    let o = gateway(&["creep-curves", "--creep-law", "kalker"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--creep-law"), "{}", stderr(&o));
}

#[test]
fn a_printed_route_checks_and_plots_and_a_bad_one_names_file_segment_and_field() {
    let d = TestDir::new("sg-cli", "route");
    let o = gateway(&["route", "--preset", "line"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let file = d.join("line.toml");
    std::fs::write(&file, &o.stdout).unwrap();
    let o = gateway(&["route", "--check", file.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["id"], "line");
    assert_eq!(summary["curve_radii_m"].as_array().unwrap().len(), 6);
    assert_eq!(summary["stops"], 2);
    // The file and the preset are the same route.
    let preset = gateway(&["route", "--check", "line"]);
    let preset: serde_json::Value = serde_json::from_slice(&preset.stdout).unwrap();
    assert_eq!(summary["checksum"], preset["checksum"]);

    let svg = d.join("line.svg");
    let o = gateway(&[
        "plot-route",
        "--route",
        file.to_str().unwrap(),
        "--plot",
        svg.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&svg).unwrap();
    for panel in ["curvature", "cant", "speed", "adhesion schedule"] {
        assert!(text.contains(panel), "no `{panel}` panel");
    }

    let toml = String::from_utf8(std::fs::read(&file).unwrap()).unwrap();
    let bad = d.join("bad.toml");
    std::fs::write(
        &bad,
        toml.replacen("radius_m = 400.0", "radius_m = 120.0", 1),
    )
    .unwrap();
    let o = gateway(&["route", "--check", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("bad.toml") && e.contains("segment[6].radius_m") && e.contains("150 m"),
        "{e}"
    );
    std::fs::write(&bad, toml.replacen("line_speed_ms = 33.0\n", "", 1)).unwrap();
    let e = stderr(&gateway(&["route", "--check", bad.to_str().unwrap()]));
    assert!(e.contains("bad.toml") && e.contains("line_speed_ms"), "{e}");
}

/// The header and data rows of a CSV file.
fn csv_rows(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

#[test]
fn simulate_runs_a_route_with_its_options_and_refuses_a_prescribed_speed() {
    let d = TestDir::new("sg-cli", "route-run");
    let (frames, truth) = (d.join("f.csv"), d.join("t.csv"));
    let args = |extra: &[&str]| {
        let mut a = vec![
            "simulate",
            "--route",
            "demo",
            "--duration",
            "3",
            "--frames",
            frames.to_str().unwrap(),
            "--truth",
            truth.to_str().unwrap(),
        ];
        a.extend_from_slice(extra);
        gateway(&a)
    };
    let o = args(&[
        "--schedule",
        "wet",
        "--creep-law",
        "polach2005",
        "--truth-rate",
        "100",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (header, f) = csv_rows(&frames);
    assert_eq!(f.len(), 3001, "--duration cuts the run");
    assert!(header.iter().any(|c| c == "position"));
    let (header, t) = csv_rows(&truth);
    assert_eq!(t.len(), 301, "--truth-rate thins the truth");
    let col = |name: &str| header.iter().position(|c| c == name).unwrap();
    for name in [
        "kappa",
        "cant",
        "a_cd",
        "speed",
        "Fx_FF",
        "omega_RR",
        "tgamma_RF",
    ] {
        col(name);
    }
    // Wet everywhere under polach2005: k_A = 0.3 at every wheelset; the train starts off.
    assert!(
        t.iter()
            .all(|r| r[col("kA_FF")] == 0.3 && r[col("kA_RR")] == 0.3)
    );
    assert!(t.last().unwrap()[col("speed")] > 0.5);

    let o = args(&["--speed", "20"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--speed"), "{}", stderr(&o));
    let o = args(&["--creep-law", "table2"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("creep law"), "{}", stderr(&o));

    // The onboard set: its own columns, no true speed or position, the seeded errors
    // printed; refused without a route.
    let o = args(&["--sensors", "onboard"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("seeded sensor errors"),
        "{}",
        stderr(&o)
    );
    let (header, f) = csv_rows(&frames);
    assert_eq!(f.len(), 3001);
    for name in [
        "omega_RR",
        "torque_FF",
        "wsp_RF",
        "v_ground",
        "ax_V",
        "odo_position",
    ] {
        assert!(header.iter().any(|c| c == name), "{name} in {header:?}");
    }
    assert!(!header.iter().any(|c| c == "speed" || c == "position"));
    let o = gateway(&[
        "simulate",
        "--scenario",
        "dry",
        "--sensors",
        "onboard",
        "--duration",
        "1",
        "--frames",
        frames.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("need a route"), "{}", stderr(&o));

    // The reference set: the full-state channels, the longitudinal ones, speed and position.
    let o = args(&["--sensors", "full-state-onboard"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (header, _) = csv_rows(&frames);
    for name in [
        "y_FF",
        "psidot_V",
        "omega_RR",
        "odo_position",
        "speed",
        "position",
    ] {
        assert!(header.iter().any(|c| c == name), "{name} in {header:?}");
    }
    assert_eq!(header.len(), 2 + 43 + 2);
}
