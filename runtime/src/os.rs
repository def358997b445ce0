//! Process settings for the vehicle PC: CPU pinning, real-time priority, locked memory.
//! Each returns an error message when not permitted; callers warn and continue.

/// Pin the calling thread (and so a single-threaded process) to one CPU core.
pub fn pin_to_cpu(cpu: usize) -> Result<(), String> {
    // SAFETY: cpu_set_t is plain data; the calls only read and write it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_ZERO(&mut set);
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Err(format!(
                "cannot pin to CPU {cpu}: {}",
                std::io::Error::last_os_error()
            ));
        }
    }
    Ok(())
}

/// Switch to SCHED_FIFO at `priority` (1–99).
pub fn set_realtime(priority: i32) -> Result<(), String> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: plain syscall with a valid parameter struct.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
        return Err(format!(
            "cannot set SCHED_FIFO {priority}: {}",
            std::io::Error::last_os_error()
        ));
    }
    Ok(())
}

/// Lock all current and future memory (no page faults on the per-frame path).
pub fn lock_memory() -> Result<(), String> {
    // SAFETY: plain syscall.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
        return Err(format!(
            "cannot mlockall: {}",
            std::io::Error::last_os_error()
        ));
    }
    Ok(())
}

/// CPU time used by this process so far (µs).
pub fn process_cpu_us() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: writes into our timespec.
    unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    ts.tv_sec as u64 * 1_000_000 + ts.tv_nsec as u64 / 1000
}

/// Peak resident set size of this process (KiB).
pub fn peak_rss_kib() -> u64 {
    // SAFETY: getrusage fills our struct.
    unsafe {
        let mut ru: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_SELF, &mut ru);
        ru.ru_maxrss as u64
    }
}

/// CLOCK_MONOTONIC now (ns): one system-wide clock, so stamps compare across processes.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    if rc != 0 {
        return 0;
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Pin to `cpu` and, with `realtime`, switch to SCHED_FIFO at that priority and lock memory;
/// each step that is not permitted is warned about on stderr as `process: warning: …`, and
/// the process goes on without it.
pub fn apply_process_settings(process: &str, cpu: Option<usize>, realtime: Option<i32>) {
    if let Some(cpu) = cpu
        && let Err(e) = pin_to_cpu(cpu)
    {
        eprintln!("{process}: warning: {e}");
    }
    if let Some(prio) = realtime {
        for r in [set_realtime(prio), lock_memory()] {
            if let Err(e) = r {
                eprintln!("{process}: warning: {e} (continuing without)");
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_clock_advances() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(a > 0 && b >= a);
    }

    #[test]
    fn rss_and_cpu_time_are_read() {
        assert!(peak_rss_kib() > 0);
        let mut x = 0u64;
        for i in 0..2_000_000u64 {
            x = x.wrapping_add(i * i);
        }
        std::hint::black_box(x);
        assert!(process_cpu_us() > 0);
    }
}
