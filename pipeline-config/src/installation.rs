//! Checks of a parsed config against this machine: the files it names, the directories it
//! writes to, the cores it pins to. Separate from [`crate::parse`] because they read the file
//! system.

use std::ffi::CString;
use std::os::unix::ffi::OsStrExt;
use std::path::Path;

use crate::Config;
use crate::parse::Reader;

/// A loader of a named file: `Ok` when it loads, else its own error message.
pub type Loader<'a> = &'a dyn Fn(&str) -> Result<(), String>;

/// Loaders of the files a config names, from the crates that own their formats. Each returns
/// the loader's own error message (which names the file and key).
pub struct Resolvers<'a> {
    /// Vehicle parameters: a preset name or a TOML file.
    pub params: Loader<'a>,
    /// A scenario of a `sim:` source: a preset name or a TOML file.
    pub scenario: Loader<'a>,
    /// A route of a `route:` source: a preset name or a TOML file.
    pub route: Loader<'a>,
    /// A tuning file (`None`: only checked to exist and be readable).
    pub tuning: Option<Loader<'a>>,
}

/// The tuning names that are not files.
const TUNING_PRESETS: [&str; 4] = ["auto", "paper", "default", "inertial"];

/// Cores online on this machine (not the ones this process may use: under systemd's
/// `CPUAffinity=` that would be fewer).
pub fn online_cpus() -> usize {
    // SAFETY: sysconf has no preconditions.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    usize::try_from(n).unwrap_or(1).max(1)
}

fn access(path: &Path, mode: libc::c_int) -> bool {
    let Ok(c) = CString::new(path.as_os_str().as_bytes()) else {
        return false;
    };
    // SAFETY: `c` is a valid NUL-terminated path for the duration of the call.
    unsafe { libc::access(c.as_ptr(), mode) == 0 }
}

fn check_readable(r: &mut Reader, key: &str, path: &str) {
    let p = Path::new(path);
    if !p.is_file() {
        r.error(key, format!("`{path}`: no such file"));
    } else if !access(p, libc::R_OK) {
        r.error(key, format!("`{path}`: not readable by this user"));
    }
}

fn check_writable(r: &mut Reader, key: &str, path: &Path) {
    if path.is_dir() {
        r.error(key, format!("`{}` is a directory", path.display()));
        return;
    }
    if path.exists() {
        if !access(path, libc::W_OK) {
            r.error(
                key,
                format!("`{}`: not writable by this user", path.display()),
            );
        }
        return;
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        r.error(
            key,
            format!(
                "`{}`: directory `{}` does not exist",
                path.display(),
                dir.display()
            ),
        );
    } else if !access(dir, libc::W_OK) {
        r.error(
            key,
            format!(
                "`{}`: directory `{}` is not writable by this user",
                path.display(),
                dir.display()
            ),
        );
    }
}

/// Check `config` against this machine, adding the problems to those `r` (the reader that
/// parsed it, which knows the lines of the keys) has collected.
pub(crate) fn check_installation(config: &Config, r: &mut Reader, resolve: &Resolvers<'_>) {
    if let Err(e) = (resolve.params)(&config.vehicle.params) {
        r.error("vehicle.params", e);
    }
    if let Some(route) = &config.vehicle.route
        && let Err(e) = (resolve.route)(route)
    {
        r.error("vehicle.route", e);
    }
    let source = &config.gateway.source;
    if let Some(spec) = source.strip_prefix("route:")
        && config.vehicle.route.as_deref() != Some(spec)
    {
        r.warning(
            "gateway.source",
            format!(
                "the gateway simulates route `{spec}` but vehicle.route is {}: the estimator's curving inputs come from vehicle.route",
                config.vehicle.route.as_deref().map_or("not set".to_string(), |v| format!("`{v}`"))
            ),
        );
    }
    if let Some(spec) = source.strip_prefix("sim:") {
        if let Err(e) = (resolve.scenario)(spec) {
            r.error("gateway.source", e);
        }
    } else if let Some(spec) = source.strip_prefix("route:") {
        if let Err(e) = (resolve.route)(spec) {
            r.error("gateway.source", e);
        }
    } else if source != "-" {
        check_readable(r, "gateway.source", source);
    }
    let tuning = &config.estimator.tuning;
    if !TUNING_PRESETS.contains(&tuning.as_str()) {
        match resolve.tuning {
            Some(load) => {
                if let Err(e) = load(tuning) {
                    r.error("estimator.tuning", e);
                }
            }
            None => check_readable(r, "estimator.tuning", tuning),
        }
    }
    let cpus = online_cpus();
    for (key, cpu) in [
        ("gateway.cpu", config.gateway.cpu),
        ("estimator.cpu", config.estimator.cpu),
        ("monitor.cpu", config.monitor.cpu),
        ("uplink.cpu", config.uplink.cpu),
    ] {
        if let Some(c) = cpu
            && c >= cpus
        {
            r.error(
                key,
                format!(
                    "core {c} does not exist: this machine has {cpus} (0–{})",
                    cpus - 1
                ),
            );
        }
    }
    for (key, path) in config.outputs() {
        if let Some(p) = path {
            check_writable(r, key, p);
        }
    }
    if let Some(tls) = &config.uplink.tls {
        for (key, p) in [
            ("uplink.tls_ca", &tls.ca),
            ("uplink.tls_cert", &tls.cert),
            ("uplink.tls_key", &tls.key),
        ] {
            check_readable(r, key, &p.to_string_lossy());
        }
    }
    if let Some(dir) = &config.uplink.queue_dir {
        if dir.is_dir() {
            if !access(dir, libc::W_OK) {
                r.error(
                    "uplink.queue_dir",
                    format!("`{}`: not writable by this user", dir.display()),
                );
            }
        } else {
            // Created on start: its parent must be writable.
            check_writable(r, "uplink.queue_dir", dir);
        }
    }
}
