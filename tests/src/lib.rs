//! Cross-process tests live in `tests/`; this library finds the workspace's binaries and
//! holds the small process helpers the tests share.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Directory of the workspace's binaries for the profile the tests were built with
/// (`cargo test --workspace` builds them all).
pub fn bin_dir() -> PathBuf {
    let dir = profile_dir();
    for b in ["sensor-gateway", "estimator", "adhesion-monitor"] {
        assert!(
            dir.join(b).is_file(),
            "{b} missing in {}: run `cargo test --workspace` (it builds every binary)",
            dir.display()
        );
    }
    dir
}

/// `target/<profile>`, from this test executable's path `target/<profile>/deps/<test>`.
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    exe.parent()
        .and_then(|d| d.parent())
        .expect("target directory")
        .to_path_buf()
}

/// A fresh scratch directory for one test, `target/tmp/<prefix>-<test>-<random>`: removed
/// when the test passes, kept when it fails (its path is printed), so a failed cross-process
/// run can be looked at and a passing one leaves nothing behind.
pub struct TestDir(tempfile::TempDir);

impl TestDir {
    pub fn new(prefix: &str, test: &str) -> Self {
        // target/tmp, where Cargo puts the scratch data of tests.
        let root = profile_dir()
            .parent()
            .expect("target directory")
            .join("tmp");
        std::fs::create_dir_all(&root).expect("target/tmp");
        let dir = tempfile::Builder::new()
            .prefix(&format!("{prefix}-{test}-"))
            .tempdir_in(&root)
            .expect("scratch directory");
        TestDir(dir)
    }
}

impl std::ops::Deref for TestDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        self.0.path()
    }
}

impl Drop for TestDir {
    fn drop(&mut self) {
        // The TempDir's own drop, which follows, removes the directory unless told not to.
        if std::thread::panicking() {
            self.0.disable_cleanup(true);
            eprintln!(
                "test failed: its files are kept in {}",
                self.0.path().display()
            );
        }
    }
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

/// Wait for a child to exit. Past `limit` it is asked to stop (SIGTERM, so it can release
/// its shared memory) and killed 20 s later. Returns the exit status and whether the limit
/// was hit.
fn wait_or_stop(child: &mut Child, limit: Duration) -> (ExitStatus, bool) {
    let start = Instant::now();
    let mut timed_out = false;
    loop {
        if let Some(status) = child.try_wait().expect("try_wait") {
            return (status, timed_out);
        }
        if !timed_out && start.elapsed() > limit {
            timed_out = true;
            signal(child, libc::SIGTERM);
        }
        if timed_out && start.elapsed() > limit + Duration::from_secs(20) {
            let _ = child.kill();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Wait for a child's exit code; stop it and fail the test after `limit`.
pub fn wait(child: &mut Child, name: &str, limit: Duration) -> i32 {
    let (status, timed_out) = wait_or_stop(child, limit);
    assert!(!timed_out, "{name} did not finish within {limit:?}");
    status.code().unwrap_or(-1)
}

/// Read a pipe to its end on a thread of its own.
fn read_on_thread(pipe: Option<impl Read + Send + 'static>) -> JoinHandle<Vec<u8>> {
    std::thread::spawn(move || {
        let mut buf = Vec::new();
        if let Some(mut p) = pipe {
            let _ = p.read_to_end(&mut buf);
        }
        buf
    })
}

/// Run a command to completion with its output captured, as [`Command::output`], but stop it
/// and fail the test once `limit` has passed (as [`wait`]): a hang then fails one test with
/// what the command had printed, instead of stalling the whole run.
pub fn output_within(cmd: &mut Command, limit: Duration) -> Output {
    let what = format!("{cmd:?}");
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{what}: {e}"));
    let out = read_on_thread(child.stdout.take());
    let err = read_on_thread(child.stderr.take());
    let (status, timed_out) = wait_or_stop(&mut child, limit);
    let stdout = out.join().unwrap_or_default();
    let stderr = err.join().unwrap_or_default();
    assert!(
        !timed_out,
        "{what} did not finish within {limit:?}; it printed:\n{}",
        String::from_utf8_lossy(&stderr)
    );
    Output {
        status,
        stdout,
        stderr,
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

#[cfg(test)]
mod unit {
    use super::*;

    #[test]
    fn output_within_returns_what_the_command_printed() {
        let o = output_within(
            Command::new("sh").args(["-c", "echo out; echo err >&2"]),
            Duration::from_secs(30),
        );
        assert!(o.status.success());
        assert_eq!(o.stdout, b"out\n");
        assert_eq!(o.stderr, b"err\n");
    }

    #[test]
    #[should_panic(expected = "did not finish within")]
    fn output_within_stops_a_hung_command_and_fails() {
        output_within(Command::new("sleep").arg("30"), Duration::from_millis(200));
    }
}

#[cfg(test)]
mod test_dir {
    use super::TestDir;

    #[test]
    fn a_passing_test_leaves_nothing_and_a_failing_one_keeps_its_files() {
        let passed = std::thread::spawn(|| {
            let d = TestDir::new("testdir", "passes");
            std::fs::write(d.join("out.txt"), "x").unwrap();
            d.to_path_buf()
        })
        .join()
        .unwrap();
        assert!(!passed.exists(), "{} left behind", passed.display());
        let (tx, rx) = std::sync::mpsc::channel();
        let failed = std::thread::spawn(move || {
            let d = TestDir::new("testdir", "fails");
            std::fs::write(d.join("out.txt"), "x").unwrap();
            tx.send(d.to_path_buf()).unwrap();
            panic!("the test fails");
        })
        .join();
        assert!(failed.is_err());
        let kept = rx.recv().unwrap();
        assert_eq!(std::fs::read_to_string(kept.join("out.txt")).unwrap(), "x");
        std::fs::remove_dir_all(&kept).unwrap();
    }
}

/// The cross-process tests share one binary and run on the harness's threads. A test that
/// judges real-time behaviour (latency, liveness, nothing lost live) or inspects the machine's
/// shared memory runs [`alone`]; every other test runs [`shared`], beside the others but never
/// beside one that runs alone.
static RUN_LOCK: std::sync::RwLock<()> = std::sync::RwLock::new(());

/// Hold for the whole test: no other test of the binary runs meanwhile.
pub fn alone() -> std::sync::RwLockWriteGuard<'static, ()> {
    RUN_LOCK.write().unwrap_or_else(|e| e.into_inner())
}

/// Hold for the whole test: it may run beside other shared tests, never beside one run
/// [`alone`].
pub fn shared() -> std::sync::RwLockReadGuard<'static, ()> {
    RUN_LOCK.read().unwrap_or_else(|e| e.into_inner())
}

/// Poll `probe` every 50 ms until it gives `Some`, or panic with `what` after `limit`.
pub fn eventually<T>(what: &str, limit: Duration, mut probe: impl FnMut() -> Option<T>) -> T {
    let start = Instant::now();
    loop {
        if let Some(v) = probe() {
            return v;
        }
        assert!(start.elapsed() < limit, "{what}: not within {limit:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
}
