//! Resident memory of the pipeline's processes over a run, to show it flat after warm-up.

use serde_json::{Value, json};

/// Resident set size of process `pid` (KiB), from `/proc/<pid>/status` (`VmRSS`).
pub fn rss_kib(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))?
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()
}

/// RSS samples of named processes against run time.
#[derive(Debug, Default)]
pub struct RssTrack {
    names: Vec<&'static str>,
    /// (run time s, RSS KiB of each process; `None` once it has exited).
    samples: Vec<(f64, Vec<Option<u64>>)>,
}

impl RssTrack {
    /// A track of these processes.
    pub fn new(names: &[&'static str]) -> Self {
        RssTrack {
            names: names.to_vec(),
            samples: Vec::new(),
        }
    }

    /// Record one sample of every process at run time `t` (s).
    pub fn sample(&mut self, t: f64, pids: &[u32]) {
        self.samples
            .push((t, pids.iter().map(|p| rss_kib(*p)).collect()));
    }

    /// The samples as CSV: `t_s,<name>…` in KiB.
    pub fn csv(&self) -> String {
        let mut s = format!("t_s,{}\n", self.names.join(","));
        for (t, v) in &self.samples {
            let cols: Vec<String> = v
                .iter()
                .map(|x| x.map_or(String::new(), |k| k.to_string()))
                .collect();
            s.push_str(&format!("{t:.1},{}\n", cols.join(",")));
        }
        s
    }

    /// Per process: RSS at the end of warm-up (the first sample at or after `warmup_s`), the
    /// largest and the last sample after it, and the growth from warm-up to that largest (KiB).
    pub fn report(&self, warmup_s: f64) -> Value {
        let mut out = serde_json::Map::new();
        for (i, name) in self.names.iter().enumerate() {
            let after: Vec<(f64, u64)> = self
                .samples
                .iter()
                .filter(|(t, _)| *t >= warmup_s)
                .filter_map(|(t, v)| v[i].map(|k| (*t, k)))
                .collect();
            let entry = match (after.first(), after.last()) {
                (Some(&(t0, first)), Some(&(t1, last))) => {
                    let max = after.iter().map(|(_, k)| *k).max().unwrap_or(first);
                    json!({
                        "warmup_s": t0,
                        "at_warmup_kib": first,
                        "max_after_warmup_kib": max,
                        "last_kib": last,
                        "last_s": t1,
                        "growth_kib": max.saturating_sub(first),
                        "samples": after.len(),
                    })
                }
                _ => json!({ "samples": 0 }),
            };
            out.insert(name.to_string(), entry);
        }
        Value::Object(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn own_rss_is_read() {
        let kib = rss_kib(std::process::id()).expect("VmRSS of this process");
        assert!(kib > 100, "{kib}");
    }

    #[test]
    fn growth_is_measured_after_warmup() {
        let mut t = RssTrack::new(&["a"]);
        t.samples = vec![
            (0.0, vec![Some(100)]),
            (10.0, vec![Some(500)]),
            (20.0, vec![Some(520)]),
            (30.0, vec![Some(510)]),
            (31.0, vec![None]),
        ];
        let r = &t.report(10.0)["a"];
        assert_eq!(r["at_warmup_kib"], 500);
        assert_eq!(r["growth_kib"], 20);
        assert_eq!(r["last_kib"], 510);
        assert!(t.csv().ends_with("31.0,\n"));
    }
}
