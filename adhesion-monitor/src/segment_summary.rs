//! Per-segment summaries of the judgements on a route, for the fleet's map: for every segment
//! of route (`segment_m`, 100 m) that the vehicle's wheelsets passed over, the level judged
//! in most wheelset-windows, its mean confidence and μ with its band, and how many
//! wheelset-windows were judged and how many were `unknown`. A segment's summary is made once
//! the last wheelset has left it (so it holds every wheelset's windows on it), or at the end
//! of the run.
//!
//! Each window's wheelset judgement counts on the segment under that wheelset's contact: the
//! body centre's position plus the wheelset's offset ahead of it.

use std::collections::{BTreeMap, VecDeque};

use shm_types::{AdhesionLevel, AdhesionSummary, TravelDirection, WIRE_VERSION};
use vehicle_model::N_WHEELSETS;

use crate::judgement::VehicleJudgement;

/// One segment's summary (the wire's [`AdhesionSummary`] without its numbering and clock).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentSummary {
    /// Start of the segment (m).
    pub start_m: f64,
    /// End (m).
    pub end_m: f64,
    /// The level judged in most wheelset-windows (ties: the lower adhesion); `unknown` when
    /// none was judged.
    pub level: AdhesionLevel,
    /// Mean confidence of the windows at `level`; NaN when unknown.
    pub confidence: f64,
    /// Mean μ of those windows; NaN when unknown.
    pub mu: f64,
    /// Lowest lower end of their μ bands; NaN when unknown.
    pub mu_low: f64,
    /// Highest upper end of their μ bands; NaN when none has one.
    pub mu_high: f64,
    /// Wheelset-windows judged.
    pub judged: u32,
    /// Wheelset-windows `unknown`.
    pub unknown: u32,
    /// Wheelset-windows at `level`.
    pub at_level: u32,
    /// Direction of travel at the last window.
    pub direction: TravelDirection,
    /// Time of the first and last window on it (s).
    pub t_first: f64,
    /// See `t_first`.
    pub t_last: f64,
}

impl SegmentSummary {
    /// On the wire, numbered `seq`, made at `decision_ns`, on the route of `route_checksum`.
    pub fn to_wire(&self, seq: u64, decision_ns: u64, route_checksum: u64) -> AdhesionSummary {
        AdhesionSummary {
            version: WIRE_VERSION,
            level: self.level.to_wire(),
            seq,
            start_m: self.start_m,
            end_m: self.end_m,
            confidence: self.confidence,
            mu: self.mu,
            mu_low: self.mu_low,
            mu_high: self.mu_high,
            judged: self.judged,
            unknown: self.unknown,
            at_level: self.at_level,
            direction: self.direction.to_wire(),
            t_first: self.t_first,
            t_last: self.t_last,
            decision_ns,
            route_checksum,
        }
    }
}

/// Sums per level: windows, confidence, μ, the band's ends.
#[derive(Clone, Copy, Debug)]
struct LevelSums {
    windows: u32,
    confidence: f64,
    mu: f64,
    mu_low: f64,
    mu_high: f64,
}

impl Default for LevelSums {
    fn default() -> Self {
        LevelSums {
            windows: 0,
            confidence: 0.0,
            mu: 0.0,
            mu_low: f64::INFINITY,
            mu_high: f64::NEG_INFINITY,
        }
    }
}

/// Levels a wheelset can be judged at.
const LEVELS: usize = AdhesionLevel::ALL.len();

/// What an open segment has so far.
#[derive(Clone, Debug)]
struct Open {
    /// Per level, in [`AdhesionLevel::ALL`] order.
    levels: [LevelSums; LEVELS],
    unknown: u32,
    t_first: f64,
    t_last: f64,
    direction: TravelDirection,
}

impl Open {
    fn new(t: f64) -> Self {
        Open {
            levels: [LevelSums::default(); LEVELS],
            unknown: 0,
            t_first: t,
            t_last: t,
            direction: TravelDirection::Unknown,
        }
    }

    fn close(&self, index: i64, segment_m: f64) -> SegmentSummary {
        // Most windows; ties to the lower adhesion (the larger lowest member).
        let lowest = |l: AdhesionLevel| 8 - l.members().leading_zeros();
        let best = AdhesionLevel::ALL
            .iter()
            .zip(&self.levels)
            .filter(|(l, s)| **l != AdhesionLevel::Unknown && s.windows > 0)
            .max_by_key(|(l, s)| (s.windows, lowest(**l)));
        let judged = self
            .levels
            .iter()
            .zip(AdhesionLevel::ALL)
            .filter(|(_, l)| **l != AdhesionLevel::Unknown)
            .map(|(s, _)| s.windows)
            .sum();
        let finite = |x: f64| if x.is_finite() { x } else { f64::NAN };
        let (level, s) = match best {
            Some((l, s)) => (*l, *s),
            None => (AdhesionLevel::Unknown, LevelSums::default()),
        };
        let n = f64::from(s.windows);
        SegmentSummary {
            start_m: index as f64 * segment_m,
            end_m: (index + 1) as f64 * segment_m,
            level,
            confidence: if n > 0.0 { s.confidence / n } else { f64::NAN },
            mu: if n > 0.0 { s.mu / n } else { f64::NAN },
            mu_low: finite(s.mu_low),
            mu_high: finite(s.mu_high),
            judged,
            unknown: self.unknown,
            at_level: s.windows,
            direction: self.direction,
            t_first: self.t_first,
            t_last: self.t_last,
        }
    }
}

/// The summaries of a run, segment by segment.
#[derive(Clone, Debug)]
pub struct SegmentSummaries {
    segment_m: f64,
    wheelset_x: [f64; N_WHEELSETS],
    open: BTreeMap<i64, Open>,
    ready: VecDeque<SegmentSummary>,
}

impl SegmentSummaries {
    /// Segments of `segment_m` from the route's 0; `wheelset_x`: each wheelset's offset
    /// ahead of the body centre (m).
    pub fn new(segment_m: f64, wheelset_x: [f64; N_WHEELSETS]) -> Self {
        SegmentSummaries {
            segment_m,
            wheelset_x,
            open: BTreeMap::new(),
            ready: VecDeque::new(),
        }
    }

    /// Take one judgement window; returns a segment's summary when one is complete (at most
    /// one per window: a segment is longer than a window's travel, and any other waits).
    pub fn push(&mut self, j: &VehicleJudgement) -> Option<SegmentSummary> {
        if j.position.is_finite() {
            let direction = TravelDirection::of_speed(j.speed);
            for (w, x) in j.wheelsets.iter().zip(self.wheelset_x) {
                let index = ((j.position + x) / self.segment_m).floor() as i64;
                let open = self.open.entry(index).or_insert_with(|| Open::new(j.t));
                open.t_last = j.t;
                if direction != TravelDirection::Unknown {
                    open.direction = direction;
                }
                if w.level == AdhesionLevel::Unknown {
                    open.unknown += 1;
                    continue;
                }
                let k = AdhesionLevel::ALL
                    .iter()
                    .position(|l| *l == w.level)
                    .unwrap_or(0);
                let s = &mut open.levels[k];
                s.windows += 1;
                s.confidence += if w.confidence.is_finite() {
                    w.confidence
                } else {
                    0.0
                };
                s.mu += if w.mu.is_finite() { w.mu } else { 0.0 };
                if w.mu_band.0.is_finite() {
                    s.mu_low = s.mu_low.min(w.mu_band.0);
                }
                if w.mu_band.1.is_finite() {
                    s.mu_high = s.mu_high.max(w.mu_band.1);
                }
            }
            // Segments wholly behind the rearmost wheelset are complete: the lowest keys
            // running up the route, the highest running down it.
            let (lo, hi) = self
                .wheelset_x
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                });
            let seg = self.segment_m;
            loop {
                let behind = match direction {
                    TravelDirection::Increasing => self
                        .open
                        .first_key_value()
                        .is_some_and(|(k, _)| (k + 1) as f64 * seg <= j.position + lo),
                    TravelDirection::Decreasing => self
                        .open
                        .last_key_value()
                        .is_some_and(|(k, _)| *k as f64 * seg > j.position + hi),
                    TravelDirection::Unknown => false,
                };
                let closed = match (behind, direction) {
                    (false, _) => None,
                    (true, TravelDirection::Increasing) => self.open.pop_first(),
                    (true, _) => self.open.pop_last(),
                };
                let Some((k, open)) = closed else { break };
                self.ready.push_back(open.close(k, seg));
            }
        }
        self.ready.pop_front()
    }

    /// The end of the run: every summary not yet given, the open segments among them.
    pub fn finish(&mut self) -> Vec<SegmentSummary> {
        let segment_m = self.segment_m;
        let mut out: Vec<SegmentSummary> = self.ready.drain(..).collect();
        out.extend(
            std::mem::take(&mut self.open)
                .into_iter()
                .map(|(k, open)| open.close(k, segment_m)),
        );
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::judgement::WheelsetJudgement;
    use shm_types::UnknownReason;

    /// Offsets of a 4-wheelset vehicle: bogies ±9 m, wheelbase 2.5 m.
    const X: [f64; 4] = [10.25, 7.75, -7.75, -10.25];

    fn window(t: f64, position: f64, speed: f64, levels: [AdhesionLevel; 4]) -> VehicleJudgement {
        VehicleJudgement {
            t,
            seq: (t * 1000.0) as u64,
            position,
            position_sd: f64::NAN,
            speed,
            wheelsets: levels.map(|l| {
                if l == AdhesionLevel::Unknown {
                    WheelsetJudgement::unknown(UnknownReason::NoExcitation)
                } else {
                    let mu = if l == AdhesionLevel::Low { 0.05 } else { 0.3 };
                    WheelsetJudgement::judged(l, mu, (mu - 0.01, mu + 0.01))
                }
            }),
        }
    }

    /// A run at `speed` from 0 to `end` m, windows 0.2 s apart, every wheelset judged by
    /// `level_at(contact position)`.
    fn run(
        speed: f64,
        end: f64,
        level_at: impl Fn(f64) -> AdhesionLevel,
    ) -> (Vec<(f64, SegmentSummary)>, Vec<SegmentSummary>, u32) {
        let mut s = SegmentSummaries::new(100.0, X);
        let mut got = Vec::new();
        let mut windows = 0;
        for k in 0.. {
            let t = f64::from(k) * 0.2;
            let p = 20.0 + speed * t;
            if p > end {
                break;
            }
            windows += 1;
            let levels = X.map(|x| level_at(p + x));
            if let Some(sum) = s.push(&window(t, p, speed, levels)) {
                got.push((p, sum));
            }
        }
        let rest = s.finish();
        (got, rest, windows)
    }

    #[test]
    fn each_segment_is_summarised_once_after_the_last_wheelset_left_it() {
        let (got, rest, windows) = run(20.0, 1000.0, |_| AdhesionLevel::Dry);
        // Segments 0–8 complete on the way (the rear wheelset at 1000 − 10.25 m has left
        // 800–900 but not 900–1000), in order, each once.
        let starts: Vec<f64> = got.iter().map(|(_, s)| s.start_m).collect();
        assert_eq!(starts, (0..9).map(|k| k as f64 * 100.0).collect::<Vec<_>>());
        for (p, s) in &got {
            assert!(p + X[3] >= s.end_m, "summary of {s:?} made at {p} m");
            assert_eq!(
                (s.level, s.direction),
                (AdhesionLevel::Dry, TravelDirection::Increasing)
            );
            assert!((s.confidence - 0.99).abs() < 1e-12);
            assert_eq!((s.mu_low, s.mu_high), (0.29, 0.31));
        }
        // Every wheelset-window counted on one segment: 4 per window.
        let total: u32 = got.iter().map(|(_, s)| s.judged).sum::<u32>()
            + rest.iter().map(|s| s.judged).sum::<u32>();
        assert_eq!(total, 4 * windows);
        // A middle segment: 100 m at 4 m per window, 25 windows of each of 4 wheelsets.
        assert_eq!(got[3].1.judged, 100);
        assert_eq!(rest.first().map(|s| s.start_m), Some(900.0));
    }

    #[test]
    fn a_low_patch_is_its_segments_level_and_unknown_windows_are_counted_apart() {
        let (got, _, _) = run(20.0, 1000.0, |x| match x {
            x if (300.0..400.0).contains(&x) => AdhesionLevel::Low,
            x if (500.0..600.0).contains(&x) => AdhesionLevel::Unknown,
            _ => AdhesionLevel::Wet,
        });
        let seg = |start: f64| {
            got.iter()
                .find(|(_, s)| s.start_m == start)
                .map(|(_, s)| *s)
        };
        let low = seg(300.0).expect("300–400");
        assert_eq!(
            (low.level, low.at_level, low.unknown),
            (AdhesionLevel::Low, 100, 0)
        );
        assert!((low.mu - 0.05).abs() < 1e-12, "{low:?}");
        let unknown = seg(500.0).expect("500–600");
        assert_eq!(
            (unknown.level, unknown.judged, unknown.unknown),
            (AdhesionLevel::Unknown, 0, 100)
        );
        assert!(unknown.confidence.is_nan() && unknown.mu.is_nan());
        assert_eq!(seg(200.0).map(|s| s.level), Some(AdhesionLevel::Wet));
    }

    #[test]
    fn a_tie_goes_to_the_lower_adhesion() {
        let mut s = SegmentSummaries::new(100.0, X);
        let a = [
            AdhesionLevel::Wet,
            AdhesionLevel::Wet,
            AdhesionLevel::Low,
            AdhesionLevel::Low,
        ];
        s.push(&window(0.0, 50.0, 1.0, a));
        let out = s.finish();
        // All four contacts within 39.75–60.25 m: one segment, 2 wet and 2 low.
        assert_eq!(out.len(), 1);
        assert_eq!(
            (out[0].level, out[0].at_level, out[0].judged),
            (AdhesionLevel::Low, 2, 4)
        );
    }

    #[test]
    fn running_backwards_completes_segments_behind_the_rear() {
        let mut s = SegmentSummaries::new(100.0, X);
        let mut got = Vec::new();
        let mut p = 985.0;
        let mut t = 0.0;
        while p > 20.0 {
            if let Some(sum) = s.push(&window(t, p, -20.0, [AdhesionLevel::Dry; 4])) {
                // The rear is now the wheelset with the largest offset.
                assert!(p + X[0] <= sum.start_m, "{sum:?} at {p} m");
                assert_eq!(sum.direction, TravelDirection::Decreasing);
                got.push(sum.start_m);
            }
            p -= 4.0;
            t += 0.2;
        }
        assert_eq!(got.first(), Some(&900.0));
        assert!(got.windows(2).all(|w| w[1] == w[0] - 100.0), "{got:?}");
    }

    #[test]
    fn standing_still_or_off_the_route_completes_nothing() {
        let mut s = SegmentSummaries::new(100.0, X);
        for k in 0..50 {
            assert!(
                s.push(&window(k as f64 * 0.2, 250.0, 0.0, [AdhesionLevel::Dry; 4]))
                    .is_none()
            );
            assert!(
                s.push(&window(
                    k as f64 * 0.2,
                    f64::NAN,
                    10.0,
                    [AdhesionLevel::Dry; 4]
                ))
                .is_none()
            );
        }
        let out = s.finish();
        assert_eq!(out.len(), 1, "{out:?}");
        assert_eq!(
            (out[0].start_m, out[0].judged, out[0].direction),
            (200.0, 200, TravelDirection::Unknown)
        );
    }
}
