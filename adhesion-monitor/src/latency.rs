//! Latency of every pipeline stage, from the time stamps each estimate carries: HdrHistograms
//! over the whole run and over the current log interval. Times are the caller's.

use hdrhistogram::Histogram;
use shm_types::ForceEstimate;

/// A measured stage: its name in the summary table and its tag in the interval log.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stage {
    /// Name in the summary table.
    pub name: &'static str,
    /// Tag in the HdrHistogram interval log and key in the summary JSON.
    pub tag: &'static str,
}

/// The stages measured, in pipeline order.
pub const STAGES: [Stage; 4] = [
    Stage {
        name: "gateway publish → estimator receive",
        tag: "frame_hop",
    },
    Stage {
        name: "filter compute (receive → publish)",
        tag: "filter",
    },
    Stage {
        name: "estimator publish → monitor receive",
        tag: "estimate_hop",
    },
    Stage {
        name: "end to end (frame publish → alert decision)",
        tag: "end_to_end",
    },
];

fn new_histogram() -> Histogram<u64> {
    let mut h = Histogram::new_with_bounds(1, 60_000_000, 3).expect("valid bounds");
    // Touch every count now: the allocation is zeroed lazily by the kernel, so otherwise each
    // first latency of a new magnitude page-faults in the hot path and RSS creeps up for the
    // whole run.
    h.reset();
    h
}

/// The stages' latencies (µs, 1 µs to 60 s at 3 significant digits).
pub struct StageLatency {
    totals: [Histogram<u64>; 4],
    interval: [Histogram<u64>; 4],
}

impl Default for StageLatency {
    fn default() -> Self {
        StageLatency {
            totals: std::array::from_fn(|_| new_histogram()),
            interval: std::array::from_fn(|_| new_histogram()),
        }
    }
}

/// The stage latencies of one estimate (µs, at least 1), received at `receive_ns` and decided
/// on at `decided_ns`.
pub fn samples(e: &ForceEstimate, receive_ns: u64, decided_ns: u64) -> [u64; 4] {
    let us = |a: u64, b: u64| b.saturating_sub(a).div_ceil(1000).max(1);
    [
        us(e.frame_publish_ns, e.receive_ns),
        us(e.receive_ns, e.publish_ns),
        us(e.publish_ns, receive_ns),
        us(e.frame_publish_ns, decided_ns),
    ]
}

impl StageLatency {
    /// Record one estimate's stage latencies ([`samples`]).
    pub fn record(&mut self, e: &ForceEstimate, receive_ns: u64, decided_ns: u64) {
        let s = samples(e, receive_ns, decided_ns);
        for ((t, i), v) in self.totals.iter_mut().zip(self.interval.iter_mut()).zip(s) {
            t.saturating_record(v);
            i.saturating_record(v);
        }
    }

    /// The whole run's histograms, in [`STAGES`] order.
    pub fn totals(&self) -> &[Histogram<u64>; 4] {
        &self.totals
    }

    /// The current interval's histograms, in [`STAGES`] order.
    pub fn interval(&self) -> &[Histogram<u64>; 4] {
        &self.interval
    }

    /// Start a new interval.
    pub fn reset_interval(&mut self) {
        for h in self.interval.iter_mut() {
            h.reset();
        }
    }

    /// The summary table (µs): count, p50, p90, p99, p99.9 and max of every stage.
    pub fn table(&self, title: &str) -> String {
        let mut s = format!(
            "adhesion-monitor: latency {title} (µs)\n  {:<46} {:>8} {:>7} {:>7} {:>7} {:>8} {:>8}",
            "stage", "count", "p50", "p90", "p99", "p99.9", "max"
        );
        for (stage, h) in STAGES.iter().zip(&self.totals) {
            s.push_str(&format!(
                "\n  {:<46} {:>8} {:>7} {:>7} {:>7} {:>8} {:>8}",
                stage.name,
                h.len(),
                h.value_at_quantile(0.5),
                h.value_at_quantile(0.9),
                h.value_at_quantile(0.99),
                h.value_at_quantile(0.999),
                h.max()
            ));
        }
        s
    }

    /// The whole run's percentiles as JSON, keyed by stage tag.
    pub fn to_json(&self) -> serde_json::Value {
        let mut stages = serde_json::Map::new();
        for (stage, h) in STAGES.iter().zip(&self.totals) {
            stages.insert(
                stage.tag.to_string(),
                serde_json::json!({
                    "count": h.len(),
                    "p50_us": h.value_at_quantile(0.5),
                    "p90_us": h.value_at_quantile(0.9),
                    "p99_us": h.value_at_quantile(0.99),
                    "p999_us": h.value_at_quantile(0.999),
                    "max_us": h.max(),
                }),
            );
        }
        serde_json::Value::Object(stages)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_add_up_to_the_end_to_end_latency() {
        let mut e = ForceEstimate::EMPTY;
        e.frame_publish_ns = 1_000_000;
        e.receive_ns = 1_040_000;
        e.publish_ns = 1_100_000;
        let s = samples(&e, 1_130_000, 1_150_000);
        assert_eq!(s, [40, 60, 30, 150]);
        let mut l = StageLatency::default();
        l.record(&e, 1_130_000, 1_150_000);
        l.record(&e, 1_130_000, 1_150_000);
        assert_eq!(l.totals()[3].len(), 2);
        l.reset_interval();
        assert!(l.interval()[0].is_empty() && l.totals()[0].len() == 2);
        assert_eq!(l.to_json()["end_to_end"]["p50_us"], 150);
        assert!(l.table("at exit").lines().count() == 6);
        // A clock that went back (another host's stamp) counts as 1 µs, never wraps.
        assert_eq!(samples(&e, 0, 0)[2], 1);
    }
}
