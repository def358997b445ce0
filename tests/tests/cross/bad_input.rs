//! Bad input from files, through the real `estimator offline`: every case gives a clear message
//! naming file and line (and column where one field is at fault), a non-zero exit under
//! `--on-bad-row stop`, counted skips under `skip`, and never a panic.

use std::io::Write;
use std::path::Path;
use std::process::Command;

use tests::TestDir;

fn header() -> String {
    let bodies = ["FF", "FR", "BF", "RF", "RR", "BR", "V"];
    let mut cols = vec!["t".to_string(), "seq".into()];
    for b in bodies {
        for q in ["y", "ydot", "psi", "psidot"] {
            cols.push(format!("{q}_{b}"));
        }
    }
    cols.extend(["speed".to_string(), "position".into()]);
    cols.join(",")
}

fn row(seq: u64) -> String {
    let mut f = vec![format!("{}", seq as f64 * 1e-3), seq.to_string()];
    f.extend((0..28).map(|i| format!("{}", 1e-5 * i as f64)));
    f.extend(["20".to_string(), format!("{}", seq as f64 * 0.02)]);
    f.join(",")
}

fn good_rows(n: u64) -> Vec<String> {
    (0..n).map(row).collect()
}

/// `estimator offline` on `content`, in `dir`: exit code, stderr and the estimates written.
fn offline(dir: &Path, content: &[u8], policy: &str) -> (i32, String, String) {
    let path = dir.join("in.csv");
    std::fs::File::create(&path)
        .unwrap()
        .write_all(content)
        .unwrap();
    let out = dir.join("out.csv");
    // An earlier case's output must not pass for this one's.
    let _ = std::fs::remove_file(&out);
    let o = Command::new(tests::bin_dir().join("estimator"))
        .args([
            "offline",
            "--frames",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--on-bad-row",
            policy,
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!err.contains("panicked"), "panic: {err}");
    let written = std::fs::read_to_string(&out).unwrap_or_default();
    (o.status.code().unwrap_or(-1), err, written)
}

fn file(lines: &[String]) -> Vec<u8> {
    let mut s = header();
    for l in lines {
        s.push('\n');
        s.push_str(l);
    }
    s.push('\n');
    s.into_bytes()
}

#[test]
fn every_bad_input_case_is_reported_or_counted() {
    let _run = tests::shared();
    let d = TestDir::new("badinput", "cases");
    let mut rows = good_rows(10);
    // (name, rows with one bad row at index 5, expected message fragment)
    let mut text = rows.clone();
    text[5] = text[5].replacen(",0.00001,", ",1e-5x,", 1);
    let mut count = rows.clone();
    count[5].push_str(",7");
    let mut dup = rows.clone();
    dup[5] = row(4);
    let mut back = rows.clone();
    back[5] = back[5].replacen("0.005,5,", "0.001,5,", 1);
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "text in a number",
            file(&text),
            ":7: column 4 (`ydot_FF`): not a number: \"1e-5x\"",
        ),
        (
            "wrong column count",
            file(&count),
            ":7: expected 32 fields, found 33",
        ),
        (
            "duplicate timestamp",
            file(&dup),
            ":7: column 1 (`t`): time must increase",
        ),
        (
            "backwards timestamp",
            file(&back),
            ":7: column 1 (`t`): time must increase",
        ),
    ];
    for (name, content, needle) in &cases {
        let (code, err, _) = offline(&d, content, "stop");
        assert_eq!(code, 1, "{name}: {err}");
        assert!(err.contains(needle), "{name}: {err}");
        let (code, err, written) = offline(&d, content, "skip");
        assert_eq!(code, 0, "{name} with skip: {err}");
        assert!(err.contains("skipped 1 bad row"), "{name} with skip: {err}");
        assert_eq!(
            written.lines().count(),
            1 + 9,
            "{name}: 9 good rows estimated"
        );
    }
    // Whole-file problems: always fatal, with the file named.
    let mut unknown = header().replace("psi_V", "psi_X").into_bytes();
    unknown.extend_from_slice(b"\n");
    let mut missing = header().replace(",psidot_V", "").into_bytes();
    missing.extend_from_slice(b"\n");
    let fatal: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty file", Vec::new(), "empty file"),
        ("unknown channel", unknown, ":1: column 29 (`psi_X`)"),
        (
            "missing channel",
            missing,
            ":1: bad header: missing columns: psidot_V",
        ),
        (
            "binary garbage",
            [
                header().into_bytes(),
                b"\n".to_vec(),
                vec![0xff, 0xfe, 0x00, 0x9c, b'\n'],
            ]
            .concat(),
            ":2: not UTF-8",
        ),
    ];
    for (name, content, needle) in &fatal {
        for policy in ["stop", "skip"] {
            let (code, err, _) = offline(&d, content, policy);
            assert_eq!(code, 1, "{name} ({policy}): {err}");
            assert!(err.contains(needle), "{name} ({policy}): {err}");
        }
    }
    // NaN/inf mark the channel invalid; the frame is still estimated.
    rows[5] = rows[5]
        .replacen(",0.00001,", ",NaN,", 1)
        .replacen(",0.00002,", ",inf,", 1);
    let (code, err, written) = offline(&d, &file(&rows), "stop");
    assert_eq!(code, 0, "{err}");
    assert_eq!(written.lines().count(), 11);
    let column = run_files::estimate_columns()
        .iter()
        .position(|c| c == "health")
        .expect("a health column");
    let health: u32 = written
        .lines()
        .nth(6)
        .unwrap()
        .split(',')
        .nth(column)
        .unwrap()
        .parse()
        .unwrap();
    let health = shm_types::EstimateHealth::from_bits_truncate(health);
    assert!(
        health.contains(shm_types::EstimateHealth::INVALID_CHANNELS),
        "invalid-channel flag on the NaN frame"
    );
    // A truncated last line (no newline, too few fields).
    let mut truncated = file(&good_rows(6));
    truncated.extend_from_slice(b"0.006,6,0.1,0.2");
    let (code, err, _) = offline(&d, &truncated, "stop");
    assert_eq!(code, 1);
    assert!(
        err.contains(":8: expected 32 fields, found 4 (truncated last line?)"),
        "{err}"
    );
    // A 100 MB line is refused without being read into memory.
    let mut huge = file(&good_rows(3));
    huge.extend(std::iter::repeat_n(b'7', 100 * 1024 * 1024));
    huge.extend_from_slice(b"\n");
    huge.extend_from_slice(row(3).as_bytes());
    huge.extend_from_slice(b"\n");
    let (code, err, _) = offline(&d, &huge, "stop");
    assert_eq!(code, 1);
    assert!(err.contains(":5: line longer than 65536 bytes"), "{err}");
    let (code, err, written) = offline(&d, &huge, "skip");
    assert_eq!(code, 0, "{err}");
    assert_eq!(written.lines().count(), 1 + 4);
}
