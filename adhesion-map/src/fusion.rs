//! The level of each route segment at a time, fused from the fleet's reports by their own
//! time (a report that arrives late, after a vehicle's queue drains, counts at the time it
//! was made, not when it came).
//!
//! - A raise or update of `LOW_ADHESION` at a reportable level (`low`, `very_low`,
//!   `low_or_very_low`) is a **low report** on every segment its span touches. A clear at a
//!   level that is not low (`dry`, `wet`, `dry_or_wet`) is a **good report** there.
//! - A segment's reports are those made in the `horizon` before the time asked, up to it.
//!   Its **score** is the sum, over the low reports made after its latest good report, of
//!   confidence × exp(−age / τ). So three trains in ten minutes (score ≈ 2.5 with τ = 30
//!   min) outrank one report an hour old (≈ 0.13), and a later good report clears the
//!   segment.
//! - Its **level** is the low level with the largest share of the score; a segment whose
//!   latest report is good is `good`. Segments whose score has decayed below `min_score`
//!   and that have no good report are left out.

use std::collections::BTreeMap;

use fleet_protocol::{AlertMessage, SummaryMessage};
use shm_types::{AdhesionLevel, AlertKind, AlertState};

/// The fusion's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FusionSettings {
    /// Segment length (m).
    pub segment_m: f64,
    /// Decay time constant τ (ms).
    pub tau_ms: f64,
    /// Reports older than this are not used (ms).
    pub horizon_ms: i64,
    /// A segment with less score and no good report is left out.
    pub min_score: f64,
}

impl Default for FusionSettings {
    fn default() -> Self {
        FusionSettings {
            segment_m: 100.0,
            tau_ms: 30.0 * 60_000.0,
            horizon_ms: 3 * 3_600_000,
            min_score: 0.05,
        }
    }
}

/// What a segment's fused reports say.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SegmentLevel {
    /// The latest report is of good adhesion (a clear).
    Good,
    /// Low reports since the latest good one: the level with most of the score.
    Low,
    /// As [`SegmentLevel::Low`], very low.
    VeryLow,
    /// As [`SegmentLevel::Low`], low or very low.
    LowOrVeryLow,
}

/// One segment of the map.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Segment {
    /// Start (m).
    pub start_m: f64,
    /// End (m).
    pub end_m: f64,
    /// The fused level.
    pub level: SegmentLevel,
    /// The decayed score of the low reports since the latest good one.
    pub score: f64,
    /// Low reports since the latest good one.
    pub reports: usize,
    /// Distinct vehicles among them.
    pub vehicles: usize,
    /// Time of the latest report (UTC ms).
    pub latest_utc_ms: i64,
    /// Time of the latest good report, if any (UTC ms).
    pub good_utc_ms: Option<i64>,
}

#[derive(Default)]
struct Acc {
    good: Option<i64>,
    lows: Vec<(i64, AdhesionLevel, f64, String)>,
    latest: i64,
}

/// One report on a span of route, from an alert event or a segment summary.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    /// The vehicle.
    pub vehicle: String,
    /// When it was made (UTC ms).
    pub utc_ms: i64,
    /// A low report (else a good one).
    pub low: bool,
    /// The level reported.
    pub level: AdhesionLevel,
    /// Its weight before decay (0–1).
    pub confidence: f64,
    /// The span (m, low end first).
    pub span: (f64, f64),
}

impl Report {
    /// An alert event's report: a raise or update at a low level is low, a clear at a level
    /// that is not low is good; anything else none.
    pub fn of_alert(m: &AlertMessage) -> Option<Report> {
        if m.kind != AlertKind::LowAdhesion {
            return None;
        }
        let low = match m.state {
            AlertState::Raised | AlertState::Updated if m.level.is_low() => true,
            AlertState::Cleared if m.level.is_not_low() => false,
            _ => return None,
        };
        Some(Report {
            vehicle: m.vehicle.clone(),
            utc_ms: m.utc_ms,
            low,
            level: m.level,
            confidence: m.confidence,
            span: m.span()?,
        })
    }

    /// A segment summary's report: low when its level is low, good when it is not low; its
    /// weight the mean confidence times the share of the judged windows at that level.
    /// Summaries with nothing judged, or a level that straddles low and not low, say
    /// nothing.
    pub fn of_summary(m: &SummaryMessage) -> Option<Report> {
        if m.judged == 0 {
            return None;
        }
        let low = if m.level.is_low() {
            true
        } else if m.level.is_not_low() {
            false
        } else {
            return None;
        };
        let share = f64::from(m.at_level) / f64::from(m.judged);
        Some(Report {
            vehicle: m.vehicle.clone(),
            utc_ms: m.utc_ms,
            low,
            level: m.level,
            confidence: m.confidence.unwrap_or(0.0) * share,
            span: (m.start_m.min(m.end_m), m.start_m.max(m.end_m)),
        })
    }
}

/// The segments at `at_ms` from alert events alone (any order; those after `at_ms` are
/// ignored).
pub fn segments(messages: &[AlertMessage], at_ms: i64, s: &FusionSettings) -> Vec<Segment> {
    let reports: Vec<Report> = messages.iter().filter_map(Report::of_alert).collect();
    fuse(&reports, at_ms, s)
}

/// The segments at `at_ms` from `reports` (any order; those after `at_ms` are ignored). A
/// span covers the segments from the one holding its low end to the one holding its high
/// end, a span ending exactly on a segment's start not reaching into it.
pub fn fuse(reports: &[Report], at_ms: i64, s: &FusionSettings) -> Vec<Segment> {
    let mut acc: BTreeMap<i64, Acc> = BTreeMap::new();
    for r in reports {
        if r.utc_ms > at_ms || r.utc_ms < at_ms - s.horizon_ms {
            continue;
        }
        let (lo, hi) = r.span;
        let first = (lo / s.segment_m).floor() as i64;
        let last = ((hi / s.segment_m).ceil() as i64 - 1).max(first);
        for i in first..=last {
            let a = acc.entry(i).or_default();
            a.latest = a.latest.max(r.utc_ms);
            if r.low {
                a.lows
                    .push((r.utc_ms, r.level, r.confidence, r.vehicle.clone()));
            } else {
                a.good = Some(a.good.map_or(r.utc_ms, |g| g.max(r.utc_ms)));
            }
        }
    }
    let mut out = Vec::new();
    for (i, a) in acc {
        let since = a.good.unwrap_or(i64::MIN);
        let lows: Vec<_> = a.lows.iter().filter(|l| l.0 > since).collect();
        let mut by_level: BTreeMap<u32, f64> = BTreeMap::new();
        let mut score = 0.0;
        for (t, level, confidence, _) in &lows {
            let w = confidence.clamp(0.0, 1.0) * (-((at_ms - t) as f64) / s.tau_ms).exp();
            score += w;
            *by_level.entry(level.to_wire()).or_default() += w;
        }
        let mut vehicles: Vec<&str> = lows.iter().map(|l| l.3.as_str()).collect();
        vehicles.sort_unstable();
        vehicles.dedup();
        let level = if lows.is_empty() {
            if a.good.is_none() {
                continue;
            }
            SegmentLevel::Good
        } else {
            if score < s.min_score {
                continue;
            }
            let top = by_level
                .iter()
                .max_by(|x, y| x.1.total_cmp(y.1))
                .and_then(|(l, _)| AdhesionLevel::from_wire(*l).ok());
            match top {
                Some(AdhesionLevel::VeryLow) => SegmentLevel::VeryLow,
                Some(AdhesionLevel::LowOrVeryLow) => SegmentLevel::LowOrVeryLow,
                _ => SegmentLevel::Low,
            }
        };
        out.push(Segment {
            start_m: i as f64 * s.segment_m,
            end_m: (i + 1) as f64 * s.segment_m,
            level,
            score,
            reports: lows.len(),
            vehicles: vehicles.len(),
            latest_utc_ms: a.latest,
            good_utc_ms: a.good,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use fleet_protocol::ALERT_SCHEMA;
    use shm_types::TravelDirection;

    const MIN: i64 = 60_000;

    fn report_at(
        vehicle: &str,
        state: AlertState,
        level: AdhesionLevel,
        at: i64,
        span: (f64, f64),
    ) -> AlertMessage {
        AlertMessage {
            schema: ALERT_SCHEMA.into(),
            vehicle: vehicle.into(),
            event: 1,
            oldest_queued: 1,
            episode: 1,
            alert_id: 1,
            kind: AlertKind::LowAdhesion,
            state,
            level,
            category: level.driver_category(),
            confidence: 0.99,
            mu: None,
            mu_low: None,
            mu_high: None,
            wheelsets: vec![],
            wheelset_judgements: None,
            route: Some("line".into()),
            route_checksum: "1".into(),
            direction: TravelDirection::Increasing,
            position_m: Some(span.1),
            span_start_m: Some(span.0),
            span_end_m: Some(span.1),
            position_sd_m: None,
            t_s: 0.0,
            monotonic_ns: 0,
            utc_ms: at,
            utc: String::new(),
        }
    }

    fn low(v: &str, at: i64, span: (f64, f64)) -> AlertMessage {
        report_at(v, AlertState::Raised, AdhesionLevel::Low, at, span)
    }

    #[test]
    fn three_recent_reports_outrank_one_an_hour_old() {
        let now = 600 * MIN;
        let m = vec![
            low("a", now - 10 * MIN, (1020.0, 1050.0)),
            low("b", now - 5 * MIN, (1030.0, 1060.0)),
            low("c", now, (1010.0, 1040.0)),
            low("d", now - 60 * MIN, (5020.0, 5040.0)),
        ];
        let s = segments(&m, now, &FusionSettings::default());
        assert_eq!(s.len(), 2);
        let (recent, old) = (&s[0], &s[1]);
        assert_eq!(
            (recent.start_m, recent.reports, recent.vehicles),
            (1000.0, 3, 3)
        );
        assert_eq!(old.start_m, 5000.0);
        assert!(
            (recent.score - 0.99 * ((-1.0f64 / 3.0).exp() + (-1.0f64 / 6.0).exp() + 1.0)).abs()
                < 1e-9
        );
        assert!((old.score - 0.99 * (-2.0f64).exp()).abs() < 1e-9);
        assert!(recent.score > 10.0 * old.score);
    }

    #[test]
    fn a_later_good_report_clears_and_an_earlier_one_does_not() {
        let now = 600 * MIN;
        let good = |at| {
            report_at(
                "z",
                AlertState::Cleared,
                AdhesionLevel::Wet,
                at,
                (1000.0, 1090.0),
            )
        };
        let before = segments(
            &[
                good(now - 20 * MIN),
                low("a", now - 10 * MIN, (1000.0, 1010.0)),
            ],
            now,
            &FusionSettings::default(),
        );
        assert_eq!(before[0].level, SegmentLevel::Low);
        let after = segments(
            &[
                low("a", now - 10 * MIN, (1000.0, 1010.0)),
                good(now - 5 * MIN),
            ],
            now,
            &FusionSettings::default(),
        );
        assert_eq!((after[0].level, after[0].reports), (SegmentLevel::Good, 0));
    }

    #[test]
    fn a_report_counts_at_its_own_time_and_spans_split_over_segments() {
        let now = 600 * MIN;
        let late = low("a", now + 5 * MIN, (1000.0, 1010.0));
        assert!(
            segments(std::slice::from_ref(&late), now, &FusionSettings::default()).is_empty(),
            "not yet made"
        );
        let wide = low("a", now, (1050.0, 1250.0));
        let s = segments(&[wide], now, &FusionSettings::default());
        assert_eq!(
            s.iter().map(|x| x.start_m).collect::<Vec<_>>(),
            [1000.0, 1100.0, 1200.0]
        );
        // Very low by the larger share.
        let v = vec![
            report_at(
                "a",
                AlertState::Raised,
                AdhesionLevel::VeryLow,
                now,
                (0.0, 1.0),
            ),
            report_at(
                "b",
                AlertState::Updated,
                AdhesionLevel::VeryLow,
                now,
                (0.0, 1.0),
            ),
            low("c", now, (0.0, 1.0)),
        ];
        assert_eq!(
            segments(&v, now, &FusionSettings::default())[0].level,
            SegmentLevel::VeryLow
        );
        // Decayed beyond the horizon: gone.
        assert!(segments(&[low("a", 0, (0.0, 1.0))], now, &FusionSettings::default()).is_empty());
    }

    fn summary_at(level: AdhesionLevel, at: i64, at_level: u32, judged: u32) -> SummaryMessage {
        SummaryMessage {
            at_level,
            judged,
            utc_ms: at,
            ..crate::store::tests::summary("s", 1, level)
        }
    }

    #[test]
    fn summaries_report_low_or_good_on_their_own_segment_and_a_later_good_one_clears() {
        let now = 600 * MIN;
        let s = FusionSettings::default();
        // A low summary on 1000–1100 m: that segment only (its end is the next one's start).
        let low = Report::of_summary(&summary_at(AdhesionLevel::Low, now, 30, 40)).unwrap();
        assert!((low.confidence - 0.9 * 0.75).abs() < 1e-12);
        let got = fuse(std::slice::from_ref(&low), now, &s);
        assert_eq!(got.len(), 1);
        assert_eq!((got[0].start_m, got[0].level), (1000.0, SegmentLevel::Low));
        // A train's low alert there, then a later train's dry summary: good.
        let alert = Report::of_alert(&low_alert(now - 10 * MIN)).unwrap();
        let dry =
            Report::of_summary(&summary_at(AdhesionLevel::Dry, now - 5 * MIN, 40, 40)).unwrap();
        let got = fuse(&[alert.clone(), dry.clone()], now, &s);
        assert_eq!((got[0].level, got[0].reports), (SegmentLevel::Good, 0));
        // The dry summary before the alert does not clear it.
        let early = Report {
            utc_ms: now - 20 * MIN,
            ..dry
        };
        assert_eq!(fuse(&[alert, early], now, &s)[0].level, SegmentLevel::Low);
        // Nothing judged, or a level straddling low and not low: no report.
        assert!(Report::of_summary(&summary_at(AdhesionLevel::Unknown, now, 0, 0)).is_none());
        assert!(Report::of_summary(&summary_at(AdhesionLevel::WetOrLow, now, 4, 4)).is_none());
    }

    fn low_alert(at: i64) -> AlertMessage {
        low("a", at, (1020.0, 1050.0))
    }
}
