//! Evaluation of the judgements and alerts of a route run against its simulated truth
//! (issue #22, item 4): per adhesion section, the level reported and the alert's delay; the
//! time-weighted confusion of levels per wheelset (pairs and `unknown` apart, a pair right
//! when it holds the truth), over all running and over braked or traction time; false alerts.

use std::collections::BTreeMap;

use serde::Serialize;
use shm_types::{AdhesionLevel, AlertState};
use vehicle_model::AdhesionLevel as Level;
use vehicle_model::body::N_WHEELSETS;

use crate::alerts::AlertEvent;
use crate::evaluate::{TruthAdhesion, alert_active_at, per_hour, span_s, steady_level};
use crate::judgement::VehicleJudgement;

/// The truth of a route run, per sample: the adhesion at each wheelset (with the sample
/// times), and what a route adds.
#[derive(Clone, Debug, Default)]
pub struct RouteTruth {
    /// Times, μ0 and B at each wheelset.
    pub adhesion: TruthAdhesion,
    /// Route position of the body centre (m).
    pub position: Vec<f64>,
    /// Speed (m/s).
    pub speed: Vec<f64>,
    /// Longitudinal creep force of each axle (N).
    pub fx: Vec<[f64; N_WHEELSETS]>,
}

impl RouteTruth {
    fn index_at(&self, t: f64) -> usize {
        self.adhesion.index_at(t)
    }

    fn t(&self, i: usize) -> f64 {
        self.adhesion.t[i]
    }

    /// Wheelset `w`'s steady level at sample `i` (`None` in a transition).
    fn level(&self, i: usize, w: usize) -> Option<Level> {
        let a = &self.adhesion;
        steady_level(a.mu0[i][w], a.b[i][w])
    }

    /// Whether any wheelset is on low or very low rail (or a transition to it) at sample `i`.
    fn any_low(&self, i: usize) -> bool {
        let wet = Level::Wet.params().mu0;
        self.adhesion.mu0[i].iter().any(|&m| m < wet - 1e-12)
    }
}

/// Settings of the evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RouteEvaluationConfig {
    /// An axle brakes or drives when its true |F_x| reaches this (N).
    pub excited_force: f64,
    /// ... above this speed (m/s).
    pub excited_speed: f64,
    /// A raise is false when no wheelset was on low rail within this long before it (s).
    pub grace_s: f64,
    /// A low section's alert may come this long after the last wheelset left it (s).
    pub late_s: f64,
}

impl Default for RouteEvaluationConfig {
    /// 1 kN above 5 m/s (the longitudinal evidence's own gates); 3 s; 2 s.
    fn default() -> Self {
        RouteEvaluationConfig {
            excited_force: 1000.0,
            excited_speed: 5.0,
            grace_s: 3.0,
            late_s: 2.0,
        }
    }
}

/// One adhesion section of the run: a stretch of one steady level under the leading wheelset.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SectionResult {
    /// Route position where the leading wheelset entered it (m).
    pub start_m: f64,
    /// ... and left it (m).
    pub end_m: f64,
    /// The true level.
    pub level: String,
    /// The level reported most (by wheelset-seconds) of the wheelsets on it; `unknown` when
    /// none was judged.
    pub reported: String,
    /// Wheelset-seconds judged (not `unknown`) on it.
    pub judged_s: f64,
    /// Wheelset-seconds on it.
    pub on_s: f64,
    /// When the leading wheelset entered it (s).
    pub entered_s: f64,
    /// When a wheelset first braked on it (true F_x at most −`excited_force`, above the
    /// speed) (s); null if none did.
    pub first_braked_s: Option<f64>,
    /// Low and very low: from the leading wheelset's entry to `LOW_ADHESION` active (0 when
    /// already active); null when none came, or for dry and wet.
    pub alert_delay_s: Option<f64>,
    /// The same from `first_braked_s`.
    pub alert_delay_braked_s: Option<f64>,
    /// Low or very low with no alert while on it (or `late_s` after).
    pub missed: bool,
}

/// The evaluation of a route run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RouteEvaluation {
    /// Every adhesion section, in order.
    pub sections: Vec<SectionResult>,
    /// True level → reported level → wheelset-seconds, outside transitions.
    pub confusion: BTreeMap<String, BTreeMap<String, f64>>,
    /// The same over the wheelset-windows whose axle brakes or drives (true force) above
    /// the speed.
    pub confusion_excited: BTreeMap<String, BTreeMap<String, f64>>,
    /// True level → share of its braked or traction time reported as a single level or
    /// pair holding it.
    pub right_excited: BTreeMap<String, f64>,
    /// True level → share of its braked or traction time reported as exactly that level.
    pub exact_excited: BTreeMap<String, f64>,
    /// Why the braked or traction time was `unknown`: reason → wheelset-seconds.
    pub unknown_excited: BTreeMap<String, f64>,
    /// Wheelset-seconds reported as a level or pair not holding the truth.
    pub wrong_s: f64,
    /// `LOW_ADHESION` raised with no wheelset on low rail within `grace_s` before.
    pub false_alerts: usize,
    /// False alerts per hour of running.
    pub false_alerts_per_hour: f64,
    /// Duration (s).
    pub duration_s: f64,
}

fn add(
    m: &mut BTreeMap<String, BTreeMap<String, f64>>,
    truth: Level,
    reported: AdhesionLevel,
    s: f64,
) {
    *m.entry(truth.name().into())
        .or_default()
        .entry(reported.name().into())
        .or_default() += s;
}

/// Each level's share of its excited seconds that `part` picks.
fn share(
    totals: &BTreeMap<String, (f64, f64, f64)>,
    part: impl Fn(&(f64, f64, f64)) -> f64,
) -> BTreeMap<String, f64> {
    totals
        .iter()
        .map(|(k, e)| (k.clone(), if e.0 > 0.0 { part(e) / e.0 } else { 0.0 }))
        .collect()
}

/// Evaluate the judgement windows (each `window_s` long) and alerts of a run. `wheelset_x`:
/// each wheelset ahead of the body centre (m).
pub fn evaluate_route(
    truth: &RouteTruth,
    judgements: &[VehicleJudgement],
    alerts: &[AlertEvent],
    window_s: f64,
    wheelset_x: [f64; N_WHEELSETS],
    config: RouteEvaluationConfig,
) -> RouteEvaluation {
    let n = truth.adhesion.t.len();
    // Confusion, per wheelset-window on one steady level.
    let mut confusion = BTreeMap::new();
    let mut confusion_excited = BTreeMap::new();
    let mut wrong_s = 0.0;
    let mut unknown_excited: BTreeMap<String, f64> = BTreeMap::new();
    // Per true level: excited seconds, of them right (held), of them exact.
    let mut excited_total: BTreeMap<String, (f64, f64, f64)> = BTreeMap::new();
    let mut on_level: Vec<[Option<Level>; N_WHEELSETS]> = Vec::with_capacity(judgements.len());
    for j in judgements {
        let (a, b) = (truth.index_at(j.t - window_s), truth.index_at(j.t));
        let levels: [Option<Level>; N_WHEELSETS] = std::array::from_fn(|w| {
            let l = truth.level(a, w)?;
            (truth.level(b, w) == Some(l)).then_some(l)
        });
        on_level.push(levels);
        for (w, level) in levels.iter().enumerate() {
            let Some(level) = *level else { continue };
            let reported = j.wheelsets[w].level;
            add(&mut confusion, level, reported, window_s);
            let holds = reported.holds(level.into());
            if reported != AdhesionLevel::Unknown && !holds {
                wrong_s += window_s;
            }
            let excited = truth.fx[b][w].abs() >= config.excited_force
                && truth.speed[b] >= config.excited_speed;
            if excited {
                add(&mut confusion_excited, level, reported, window_s);
                if reported == AdhesionLevel::Unknown {
                    *unknown_excited
                        .entry(j.wheelsets[w].reason.name().into())
                        .or_default() += window_s;
                }
                let e = excited_total.entry(level.name().into()).or_default();
                e.0 += window_s;
                if holds {
                    e.1 += window_s;
                }
                if reported == level.into() {
                    e.2 += window_s;
                }
            }
        }
    }
    // Sections: runs of one steady level under the leading wheelset (FF).
    let mut sections = Vec::new();
    let mut i = 0;
    while i < n {
        let Some(level) = truth.level(i, 0) else {
            i += 1;
            continue;
        };
        let start = i;
        while i < n && truth.level(i, 0) == Some(level) {
            i += 1;
        }
        let end = i - 1;
        // The section's track: from the leading wheelset's entry to its exit.
        let (start_m, end_m) = (
            truth.position[start] + wheelset_x[0],
            truth.position[end] + wheelset_x[0],
        );
        let entered_s = truth.t(start);
        // Until the last wheelset has left it.
        let last = wheelset_x[N_WHEELSETS - 1];
        let mut k = end;
        while k + 1 < n && truth.position[k] + last <= end_m {
            k += 1;
        }
        let left_s = truth.t(k);
        let in_section = |x: f64| x >= start_m - 1e-9 && x <= end_m + 1e-9;
        let first_braked_s = (start..=k)
            .find(|&m| {
                truth.speed[m] >= config.excited_speed
                    && (0..N_WHEELSETS).any(|w| {
                        in_section(truth.position[m] + wheelset_x[w])
                            && truth.fx[m][w] <= -config.excited_force
                    })
            })
            .map(|m| truth.t(m));
        let mut reported_s: BTreeMap<&'static str, f64> = BTreeMap::new();
        let (mut judged_s, mut on_s) = (0.0, 0.0);
        for (j, levels) in judgements.iter().zip(&on_level) {
            if j.t < entered_s || j.t > left_s + window_s {
                continue;
            }
            for w in 0..N_WHEELSETS {
                if levels[w] != Some(level) || !in_section(j.position + wheelset_x[w]) {
                    continue;
                }
                on_s += window_s;
                let r = j.wheelsets[w].level;
                if r != AdhesionLevel::Unknown {
                    judged_s += window_s;
                    *reported_s.entry(r.name()).or_default() += window_s;
                }
            }
        }
        let reported = reported_s
            .iter()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map_or("unknown", |(k, _)| *k);
        let low = matches!(level, Level::Low | Level::VeryLow);
        let delay_from = |t0: f64| -> Option<f64> {
            if !low {
                return None;
            }
            if alert_active_at(alerts, t0) {
                return Some(0.0);
            }
            alerts
                .iter()
                .filter(|a| a.t_s >= t0 && a.t_s <= left_s + config.late_s)
                .find(|a| a.state != AlertState::Cleared && a.level.is_low())
                .map(|a| a.t_s - t0)
        };
        let alert_delay_s = delay_from(entered_s);
        sections.push(SectionResult {
            start_m,
            end_m,
            level: level.name().into(),
            reported: reported.into(),
            judged_s,
            on_s,
            entered_s,
            first_braked_s,
            alert_delay_s,
            alert_delay_braked_s: first_braked_s.and_then(delay_from),
            missed: low && alert_delay_s.is_none(),
        });
    }
    let false_alerts = alerts
        .iter()
        .filter(|a| a.state == AlertState::Raised)
        .filter(|a| {
            let (from, to) = (
                truth.index_at(a.t_s - config.grace_s),
                truth.index_at(a.t_s),
            );
            !(from..=to).any(|i| truth.any_low(i))
        })
        .count();
    let duration_s = span_s(&truth.adhesion.t);
    RouteEvaluation {
        sections,
        confusion,
        confusion_excited,
        right_excited: share(&excited_total, |e| e.1),
        exact_excited: share(&excited_total, |e| e.2),
        unknown_excited,
        wrong_s,
        false_alerts,
        false_alerts_per_hour: per_hour(false_alerts, duration_s),
        duration_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::judgement::{VehicleJudgement, WheelsetJudgement};
    use shm_types::{AlertKind, UnknownReason, WheelsetMask};

    const X: [f64; N_WHEELSETS] = [10.0, 8.0, -8.0, -10.0];

    /// 20 m/s from position 0, dry rail to 200 m, low from 200 m (no blend); every axle
    /// braking at 2 kN.
    fn truth() -> RouteTruth {
        let mut t = RouteTruth::default();
        for k in 0..=400 {
            let time = k as f64 * 0.05;
            let position = 20.0 * time;
            t.adhesion.t.push(time);
            t.position.push(position);
            t.speed.push(20.0);
            let level = |w: usize| {
                if position + X[w] >= 200.0 {
                    Level::Low
                } else {
                    Level::Dry
                }
            };
            t.adhesion
                .mu0
                .push(std::array::from_fn(|w| level(w).params().mu0));
            t.adhesion
                .b
                .push(std::array::from_fn(|w| level(w).params().b));
            t.fx.push([-2000.0; N_WHEELSETS]);
        }
        t
    }

    fn judged(level: AdhesionLevel) -> WheelsetJudgement {
        WheelsetJudgement::judged(level, f64::NAN, (f64::NAN, f64::NAN))
    }

    fn alert(state: AlertState, t: f64) -> AlertEvent {
        AlertEvent {
            kind: AlertKind::LowAdhesion,
            state,
            id: 1,
            episode: 1,
            direction: shm_types::TravelDirection::Increasing,
            level: AdhesionLevel::Low,
            confidence: 0.99,
            wheelsets: WheelsetMask::FF,
            t_s: t,
            position_m: 20.0 * t,
            span_m: (f64::NAN, f64::NAN),
            mu: 0.06,
            mu_band: (0.06, 0.06),
            wheelset_levels: [AdhesionLevel::Unknown; N_WHEELSETS],
            wheelset_reasons: [UnknownReason::None; N_WHEELSETS],
            wheelset_sources: [shm_types::JudgementSource::None; N_WHEELSETS],
            seq: 0,
            position_sd_m: f64::NAN,
        }
    }

    #[test]
    fn sections_delays_confusion_and_false_alerts_are_counted_as_defined() {
        let truth = truth();
        // Judgements every 0.2 s: dry_or_wet where the truth is dry, low where it is low,
        // except the rear wheelset, unknown throughout; one window reads the front wheelset
        // very low on dry rail (wrong).
        let judgements: Vec<VehicleJudgement> = (1..=100)
            .map(|k| {
                let t = k as f64 * 0.2;
                let position = 20.0 * t;
                let wheelsets = std::array::from_fn(|w| {
                    if w == 3 {
                        return WheelsetJudgement::unknown(UnknownReason::NoExcitation);
                    }
                    if k == 5 && w == 0 {
                        return judged(AdhesionLevel::VeryLow);
                    }
                    let before = position + X[w] - 20.0 * 0.2;
                    if before >= 200.0 {
                        judged(AdhesionLevel::Low)
                    } else if position + X[w] < 200.0 {
                        judged(AdhesionLevel::DryOrWet)
                    } else {
                        // A window across the boundary: not counted (a transition).
                        judged(AdhesionLevel::Low)
                    }
                });
                VehicleJudgement {
                    t,
                    seq: k,
                    position,
                    position_sd: f64::NAN,
                    speed: 20.0,
                    wheelsets,
                }
            })
            .collect();
        // The patch entered by the front wheelset at 9.5 s; an alert at 10.1 s, and a false
        // one at 2.0 s.
        let alerts = [
            alert(AlertState::Raised, 2.0),
            alert(AlertState::Cleared, 3.0),
            alert(AlertState::Raised, 10.1),
        ];
        let e = evaluate_route(
            &truth,
            &judgements,
            &alerts,
            0.2,
            X,
            RouteEvaluationConfig::default(),
        );
        assert_eq!(e.sections.len(), 2, "{:?}", e.sections);
        let (dry, low) = (&e.sections[0], &e.sections[1]);
        assert_eq!(
            (dry.level.as_str(), dry.reported.as_str()),
            ("dry", "dry_or_wet")
        );
        assert_eq!((low.level.as_str(), low.reported.as_str()), ("low", "low"));
        assert!((low.start_m - 200.0).abs() <= 1.0, "{low:?}");
        let delay = low.alert_delay_s.unwrap();
        assert!((delay - 0.6).abs() < 0.06, "{delay}");
        assert_eq!(low.first_braked_s, Some(low.entered_s));
        assert!(!low.missed);
        assert_eq!(e.false_alerts, 1);
        assert!((e.false_alerts_per_hour - 3600.0 / 20.0).abs() < 1e-9);
        // The wrong window: 0.2 wheelset-s of very low on dry rail.
        assert!((e.wrong_s - 0.2).abs() < 1e-9, "{}", e.wrong_s);
        assert!((e.confusion["dry"]["very_low"] - 0.2).abs() < 1e-9);
        // The rear wheelset's unknown time is braked time, with its reason.
        assert!(e.unknown_excited["no_excitation"] > 15.0);
        // Dry: right as a pair, never exactly; low: right and exact.
        assert_eq!(e.exact_excited["dry"], 0.0);
        assert!(e.right_excited["dry"] > 0.6 && e.right_excited["dry"] < 0.8);
        assert!(e.exact_excited["low"] > 0.6);
    }
}
