//! Cross-process tests live in `tests/`; this library finds the workspace's binaries and
//! holds the small process helpers the tests share.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Directory of the workspace's binaries for the profile the tests were built with
/// (`cargo test --workspace` builds them all).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> → target/<profile>
    let dir = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("target directory")
        .to_path_buf();
    for b in ["sensor-gateway", "estimator", "adhesion-monitor"] {
        assert!(
            dir.join(b).is_file(),
            "{b} missing in {}: run `cargo test --workspace` (it builds every binary)",
            dir.display()
        );
    }
    dir
}

/// A fresh temporary directory for one test: `<tmp>/<prefix>-<pid>-<test>`.
pub fn tmp_dir(prefix: &str, test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("{prefix}-{}-{test}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temporary directory");
    d
}

/// Start one of the workspace's binaries, stdout to `stdout` when given.
pub fn spawn(name: &str, args: &[&str], stdout: Option<&Path>) -> Child {
    let mut c = Command::new(bin_dir().join(name));
    c.args(args).stdin(Stdio::null());
    if let Some(p) = stdout {
        c.stdout(std::fs::File::create(p).expect("stdout file"));
    }
    c.spawn().unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Wait for a child's exit code; kill it and fail the test after `limit`.
pub fn wait(child: &mut Child, name: &str, limit: Duration) -> i32 {
    let start = Instant::now();
    loop {
        if let Some(s) = child.try_wait().expect("try_wait") {
            return s.code().unwrap_or(-1);
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("{name} did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Send a signal to a child.
pub fn signal(child: &Child, sig: i32) {
    // SAFETY: kill on our own child's pid.
    unsafe {
        libc::kill(child.id() as i32, sig);
    }
}

/// A JSON file (a process's `--summary-json`).
pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(
        &std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    )
    .expect("JSON")
}

/// A path as `&str` for an argument list.
pub fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}
