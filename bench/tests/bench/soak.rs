//! The soak: the whole pipeline at 1 kHz for 10 minutes; zero frames lost and every process's
//! RSS flat after the first minute. Ignored in CI (it takes the 10 minutes); run it with
//!
//! ```sh
//! cargo test --release -p bench --test bench soak -- --ignored --nocapture
//! ```
//!
//! `SOAK_SECONDS` shortens it (the RSS warm-up is then a sixth of the run, at most 60 s).

use std::process::Command;
use std::time::Duration;

use tests::output_within;

/// RSS growth after warm-up allowed per process (KiB): a page cache of the allocator and
/// hdrhistogram's resizes are below it; a leak of one allocation per frame (≥ 16 B × 540 000
/// frames) is far above.
const FLAT_KIB: u64 = 1024;

#[test]
#[ignore = "10 minutes; run by the documented command"]
fn ten_minutes_at_1khz_lose_nothing_and_keep_rss_flat() {
    let seconds: f64 = std::env::var("SOAK_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(600.0);
    let warmup = (seconds / 6.0).min(60.0);
    let o = output_within(
        Command::new(env!("CARGO_BIN_EXE_bench"))
            .env(bench::launch::BINARIES_BUILT_ENV, "1")
            .args([
                "pipeline",
                "--rate",
                "1000",
                "--duration",
                &seconds.to_string(),
                "--rss-warmup",
                &warmup.to_string(),
                "--json",
            ]),
        Duration::from_secs_f64(seconds + 300.0),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON report");
    println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
    assert_eq!(v["lost"], 0, "frames or estimates lost");
    for p in ["sensor-gateway", "estimator", "adhesion-monitor"] {
        let r = &v["rss_kib"][p];
        let samples = r["samples"].as_u64().unwrap_or(0);
        assert!(
            samples as f64 >= (seconds - warmup) * 0.8,
            "{p}: too few RSS samples: {r}"
        );
        let growth = r["growth_kib"].as_u64().expect("growth");
        assert!(
            growth <= FLAT_KIB,
            "{p}: RSS grew {growth} KiB after warm-up: {r}"
        );
    }
}
