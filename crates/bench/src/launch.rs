//! Start `sensor-gateway`, `estimator` and `adhesion-monitor` as separate processes, wire
//! them to one vehicle id, wait for the end of the run, stop them cleanly, collect reports.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};

/// The three binaries.
pub const BINARIES: [&str; 3] = ["sensor-gateway", "estimator", "adhesion-monitor"];

/// Find the pipeline's binaries next to the running executable. When run through cargo
/// (`cargo run --bin pipeline` builds only the launcher), build them first with the same
/// profile, so a fresh clone works with one command.
pub fn locate_binaries() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the running executable")?;
    let dir = exe
        .parent()
        .context("executable has no directory")?
        .to_path_buf();
    if let Ok(cargo) = std::env::var("CARGO") {
        let release = dir.file_name().is_some_and(|n| n == "release");
        let mut cmd = Command::new(cargo);
        cmd.args(["build", "-q"]);
        if release {
            cmd.arg("--release");
        }
        for b in BINARIES {
            cmd.args(["-p", b]);
        }
        let status = cmd
            .status()
            .context("running cargo build for the pipeline's binaries")?;
        if !status.success() {
            bail!("building the pipeline's binaries failed");
        }
    }
    for b in BINARIES {
        if !dir.join(b).is_file() {
            bail!(
                "{} not found next to {}: build with `cargo build --release --workspace`",
                b,
                exe.display()
            );
        }
    }
    Ok(dir)
}

/// A running process of the pipeline.
pub struct Proc {
    /// Which binary.
    pub name: &'static str,
    child: Child,
    exit: Option<Option<i32>>,
}

impl Proc {
    /// Start `dir/name args…`. With `stdout_lines`, the child's stdout is read line by line
    /// on a thread and handed to the callback (alerts as they arrive).
    pub fn spawn(
        dir: &Path,
        name: &'static str,
        args: &[String],
        stdout_lines: Option<Box<dyn FnMut(String) + Send>>,
    ) -> Result<Self> {
        let mut cmd = Command::new(dir.join(name));
        cmd.args(args).stdin(Stdio::null());
        if stdout_lines.is_some() {
            cmd.stdout(Stdio::piped());
        }
        let mut child = cmd.spawn().with_context(|| format!("starting {name}"))?;
        if let (Some(mut f), Some(out)) = (stdout_lines, child.stdout.take()) {
            std::thread::spawn(move || {
                for line in BufReader::new(out).lines().map_while(Result::ok) {
                    f(line);
                }
            });
        }
        Ok(Proc {
            name,
            child,
            exit: None,
        })
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Send a signal (SIGINT, SIGTERM, SIGKILL).
    pub fn signal(&self, sig: i32) {
        // SAFETY: kill on our own child's pid.
        unsafe {
            libc::kill(self.child.id() as i32, sig);
        }
    }

    /// Exited already? Returns its exit code (signal = None).
    pub fn try_exit(&mut self) -> Option<Option<i32>> {
        if self.exit.is_none() {
            self.exit = self.child.try_wait().ok().flatten().map(|s| s.code());
        }
        self.exit
    }

    /// Wait up to `timeout` for exit; then SIGINT, then SIGKILL. Returns the exit code.
    pub fn stop(&mut self, timeout: Duration) -> Option<i32> {
        for (sig, wait) in [
            (0, timeout),
            (libc::SIGINT, Duration::from_secs(5)),
            (libc::SIGKILL, Duration::from_secs(5)),
        ] {
            if sig != 0 {
                self.signal(sig);
            }
            let t0 = Instant::now();
            while t0.elapsed() < wait {
                if let Some(code) = self.try_exit() {
                    return code;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
        }
        self.child.wait().ok().and_then(|s| s.code())
    }
}

static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// Catch SIGINT and SIGTERM; [`stop_requested`] then turns true.
pub fn catch_termination() {
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
}

/// Whether SIGINT or SIGTERM arrived since [`catch_termination`].
pub fn stop_requested() -> bool {
    STOP.load(std::sync::atomic::Ordering::SeqCst)
}

/// Read a process's `--summary-json` report.
pub fn read_summary(path: &Path) -> Result<serde_json::Value> {
    let text = std::fs::read_to_string(path).with_context(|| {
        format!(
            "{}: no report (did the process exit cleanly?)",
            path.display()
        )
    })?;
    serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))
}
