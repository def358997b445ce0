//! The `estimator` command line with real files, stdin and malformed input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use tests::TestDir;

fn bin(name: &str) -> PathBuf {
    // Binaries of other workspace crates sit next to this one's.
    let me = PathBuf::from(env!("CARGO_BIN_EXE_estimator"));
    me.with_file_name(name)
}

fn run(exe: &str, args: &[&str]) -> Output {
    Command::new(bin(exe))
        .args(args)
        .output()
        .expect("binary runs")
}

/// Frames and truth of a simulated wet run of `duration` seconds, in `dir`.
fn simulate(dir: &Path, duration: &str) -> (PathBuf, PathBuf) {
    let f = dir.join("frames.csv");
    let t = dir.join("truth.csv");
    let o = run(
        "sensor-gateway",
        &[
            "simulate",
            "--scenario",
            "wet",
            "--duration",
            duration,
            "--frames",
            f.to_str().unwrap(),
            "--truth",
            t.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    (f, t)
}

#[test]
fn offline_from_a_file_and_from_stdin_are_byte_identical() {
    if !bin("sensor-gateway").exists() {
        panic!("build the workspace first: sensor-gateway binary missing");
    }
    let d = TestDir::new("est-cli", "file-vs-stdin");
    let (frames, truth) = simulate(&d, "6");
    let out = d.join("est-file.csv");
    let o = run(
        "estimator",
        &[
            "offline",
            "--frames",
            frames.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut child = Command::new(bin("estimator"))
        .args(["offline", "--frames", "-", "--out", "-"])
        .stdin(std::fs::File::open(&frames).unwrap())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut piped = Vec::new();
    std::io::Read::read_to_end(child.stdout.as_mut().unwrap(), &mut piped).unwrap();
    assert!(child.wait().unwrap().success());
    let from_file = std::fs::read(&out).unwrap();
    assert_eq!(piped, from_file);
    assert_eq!(String::from_utf8_lossy(&from_file).lines().count(), 6002);

    let o = run(
        "estimator",
        &[
            "score",
            "--estimates",
            out.to_str().unwrap(),
            "--truth",
            truth.to_str().unwrap(),
            "--json",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for c in [
        "F_FF", "F_FR", "F_RF", "F_RR", "M_FF", "M_FR", "M_RF", "M_RR",
    ] {
        let r2 = v[c]["r2"].as_f64().unwrap();
        assert!(r2 > 0.9 && r2 <= 1.0, "{c}: {r2}");
        assert!(v[c]["rms_error"].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn pipe_from_the_simulator_works() {
    let mut sim = Command::new(bin("sensor-gateway"))
        .args([
            "simulate",
            "--scenario",
            "dry",
            "--duration",
            "1",
            "--frames",
            "-",
        ])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let o = Command::new(bin("estimator"))
        .args(["offline", "--frames", "-", "--out", "-"])
        .stdin(sim.stdout.take().unwrap())
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(sim.wait().unwrap().success());
    assert_eq!(String::from_utf8_lossy(&o.stdout).lines().count(), 1002);
}

#[test]
fn malformed_frames_give_file_line_and_column() {
    let d = TestDir::new("est-cli", "malformed");
    let (frames, _) = simulate(&d, "6");
    let text = std::fs::read_to_string(&frames).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let header = lines[0];
    let fields = |i: usize| lines[i].split(',').map(str::to_string).collect::<Vec<_>>();
    let join = |v: Vec<String>| v.join(",");
    let mut text_in_number = fields(5);
    text_in_number[4] = "12abc".into();
    let mut backwards = fields(6);
    backwards[0] = "0.001".into();
    let mut short = fields(5);
    short.pop();
    let cases: Vec<(String, String, &str)> = vec![
        (
            "missing-column".into(),
            format!("{}\n{}\n", header.replace(",ydot_FR", ""), lines[1]),
            ":1: bad header: missing columns: ydot_FR",
        ),
        (
            "text".into(),
            format!(
                "{header}\n{}\n{}\n{}\n{}\n{}\n",
                lines[1],
                lines[2],
                lines[3],
                lines[4],
                join(text_in_number)
            ),
            ":6: column 5 (`psi_FF`): not a number: \"12abc\"",
        ),
        (
            "count".into(),
            format!(
                "{header}\n{}\n{}\n{}\n{}\n{}\n",
                lines[1],
                lines[2],
                lines[3],
                lines[4],
                join(short)
            ),
            ":6: expected 32 fields, found 31",
        ),
        (
            "backwards".into(),
            format!(
                "{header}\n{}\n{}\n{}\n{}\n{}\n{}\n",
                lines[1],
                lines[2],
                lines[3],
                lines[4],
                lines[5],
                join(backwards)
            ),
            ":7: column 1 (`t`): time must increase",
        ),
        ("empty".into(), String::new(), "empty file"),
    ];
    for (name, content, needle) in cases {
        let path = d.join(format!("bad-{name}.csv"));
        std::fs::write(&path, content).unwrap();
        let o = run(
            "estimator",
            &[
                "offline",
                "--frames",
                path.to_str().unwrap(),
                "--out",
                d.join("bad-out.csv").to_str().unwrap(),
            ],
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert!(
            err.contains(path.to_str().unwrap()) && err.contains(needle),
            "{name}: {err}"
        );
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
}

#[test]
fn table3_json_and_export_model_are_well_formed() {
    let o = run("estimator", &["table3", "--duration", "4", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for level in ["dry", "wet", "low", "very_low"] {
        for c in [
            "F_FF", "F_FR", "F_RF", "F_RR", "M_FF", "M_FR", "M_RF", "M_RR",
        ] {
            assert!(v[level][c].as_f64().unwrap().is_finite(), "{level} {c}");
        }
    }
    let d = TestDir::new("est-cli", "export-model");
    let out = d.join("model.json");
    let o = run(
        "estimator",
        &["export-model", "--out", out.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let dim = |k: &str| {
        (
            m[k].as_array().unwrap().len(),
            m[k][0].as_array().map_or(0, |r| r.len()),
        )
    };
    assert_eq!(dim("A"), (36, 36));
    assert_eq!(dim("Phi"), (36, 36));
    assert_eq!(dim("H"), (28, 36));
    assert_eq!(m["Rd"].as_array().unwrap().len(), 28);
    assert_eq!(m["dt"].as_f64(), Some(1e-3));
    let p = &m["P_prior_steady"];
    for i in 0..36 {
        assert!(p[i][i].as_f64().unwrap() > 0.0);
        for j in 0..i {
            let (a, b) = (p[i][j].as_f64().unwrap(), p[j][i].as_f64().unwrap());
            assert!((a - b).abs() <= 1e-12 * (a.abs() + b.abs()) + 1e-300);
        }
    }
}
