//! Evaluation against a simulated truth: per-level accuracy outside transitions, detection
//! delay after each change, false alerts.

use serde::Serialize;
use vehicle_model::AdhesionLevel;
use vehicle_model::body::N_WHEELSETS;

use crate::alerts::{AlertEvent, AlertState};
use crate::classifier::WindowDecision;

/// The truth adhesion along a run: time and the Polach μ0 and B at each wheelset.
#[derive(Clone, Debug, Default)]
pub struct TruthAdhesion {
    /// Sample times (s).
    pub t: Vec<f64>,
    /// μ0 at each wheelset, per sample.
    pub mu0: Vec<[f64; N_WHEELSETS]>,
    /// B at each wheelset, per sample (s/m).
    pub b: Vec<[f64; N_WHEELSETS]>,
}

/// The preset level whose parameters match exactly, or `None` inside a transition.
pub(crate) fn steady_level(mu0: f64, b: f64) -> Option<AdhesionLevel> {
    AdhesionLevel::ALL
        .into_iter()
        .find(|l| (l.params().mu0 - mu0).abs() < 1e-12 && (l.params().b - b).abs() < 1e-12)
}

impl TruthAdhesion {
    /// The level under the whole vehicle at sample i: `Some` when every wheelset is on the
    /// same preset level, `None` in a transition.
    pub fn vehicle_level(&self, i: usize) -> Option<AdhesionLevel> {
        let first = steady_level(self.mu0[i][0], self.b[i][0])?;
        (1..N_WHEELSETS)
            .all(|w| steady_level(self.mu0[i][w], self.b[i][w]) == Some(first))
            .then_some(first)
    }

    /// The first sample at or after `t` (the last one past the end).
    pub(crate) fn index_at(&self, t: f64) -> usize {
        self.t
            .partition_point(|&x| x < t)
            .min(self.t.len().saturating_sub(1))
    }
}

/// One change of adhesion level and how fast the alerts followed it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TransitionResult {
    /// When the leading wheelset entered the transition (s).
    pub t_s: f64,
    /// Level before.
    pub from: String,
    /// Level after.
    pub to: String,
    /// To low/very low: time to the alert raised or updated at that level. To dry/wet: time
    /// to the alert cleared (null if no alert was active). Null when it never came.
    pub alert_delay_s: Option<f64>,
    /// To low/very low: time until `LOW_ADHESION` is active at any low level (raised, or
    /// already active); null for dry/wet or when it never came.
    pub raised_delay_s: Option<f64>,
}

/// The evaluation report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Evaluation {
    /// Fraction of decisions outside transitions equal to the truth level, per level present.
    pub accuracy: std::collections::BTreeMap<String, f64>,
    /// Decisions counted per level.
    pub decisions: std::collections::BTreeMap<String, usize>,
    /// Every change of level.
    pub transitions: Vec<TransitionResult>,
    /// `LOW_ADHESION` raised while the vehicle was on dry or wet rail, with no low adhesion in
    /// the preceding `grace_s`.
    pub false_alerts: usize,
    /// False alerts per hour of running.
    pub false_alerts_per_hour: f64,
    /// Duration evaluated (s).
    pub duration_s: f64,
}

fn is_low(l: AdhesionLevel) -> bool {
    matches!(l, AdhesionLevel::Low | AdhesionLevel::VeryLow)
}

/// Evaluate decisions and alerts. `window_s` is the classifier window: a decision counts for
/// accuracy only when its whole window lies on one steady level.
pub fn evaluate(
    truth: &TruthAdhesion,
    decisions: &[WindowDecision],
    alerts: &[AlertEvent],
    window_s: f64,
) -> Evaluation {
    use std::collections::BTreeMap;
    let n = truth.t.len();
    let levels: Vec<Option<AdhesionLevel>> = (0..n).map(|i| truth.vehicle_level(i)).collect();
    // Accuracy.
    let mut correct: BTreeMap<String, usize> = BTreeMap::new();
    let mut total: BTreeMap<String, usize> = BTreeMap::new();
    for d in decisions {
        let (a, b) = (truth.index_at(d.t - window_s), truth.index_at(d.t));
        let Some(level) = levels[a] else { continue };
        if (a..=b).any(|i| levels[i] != Some(level)) {
            continue;
        }
        *total.entry(level.name().into()).or_default() += 1;
        if d.level == Some(level) {
            *correct.entry(level.name().into()).or_default() += 1;
        }
    }
    let accuracy = total
        .iter()
        .map(|(k, &v)| (k.clone(), *correct.get(k).unwrap_or(&0) as f64 / v as f64))
        .collect();
    // Transitions: from one steady vehicle level to the next.
    let mut transitions = Vec::new();
    let mut i = 0;
    while i < n {
        let Some(from) = levels[i] else {
            i += 1;
            continue;
        };
        let mut j = i;
        while j < n && levels[j] == Some(from) {
            j += 1;
        }
        if j >= n {
            break;
        }
        let start = j;
        let mut k = j;
        while k < n && levels[k].is_none() {
            k += 1;
        }
        if k >= n {
            break;
        }
        let to = levels[k].expect("steady");
        let t0 = truth.t[start];
        let next_start = {
            let mut m = k;
            while m < n && levels[m] == Some(to) {
                m += 1;
            }
            if m < n { truth.t[m] } else { f64::INFINITY }
        };
        let active_before = alert_active_at(alerts, t0);
        let delay = alerts
            .iter()
            .filter(|a| a.t_s >= t0 && a.t_s < next_start)
            .find(|a| {
                if is_low(to) {
                    matches!(a.state, AlertState::Raised | AlertState::Updated)
                        && a.level == to.into()
                } else {
                    a.state == AlertState::Cleared
                }
            })
            .map(|a| a.t_s - t0)
            .filter(|_| is_low(to) || active_before);
        let raised = if !is_low(to) {
            None
        } else if active_before {
            Some(0.0)
        } else {
            alerts
                .iter()
                .filter(|a| a.t_s >= t0 && a.t_s < next_start)
                .find(|a| a.state == AlertState::Raised)
                .map(|a| a.t_s - t0)
        };
        transitions.push(TransitionResult {
            t_s: t0,
            from: from.name().into(),
            to: to.name().into(),
            alert_delay_s: delay,
            raised_delay_s: raised,
        });
        i = k;
    }
    // False alerts.
    let grace_s = 3.0;
    let false_alerts = alerts
        .iter()
        .filter(|a| a.state == AlertState::Raised)
        .filter(|a| {
            let (from, to) = (truth.index_at(a.t_s - grace_s), truth.index_at(a.t_s));
            (from..=to).all(|i| {
                (0..N_WHEELSETS).all(|w| {
                    AdhesionLevel::nearest(truth.mu0[i][w]).params().mu0
                        >= AdhesionLevel::Wet.params().mu0 - 1e-12
                })
            })
        })
        .count();
    let duration_s = span_s(&truth.t);
    Evaluation {
        accuracy,
        decisions: total,
        transitions,
        false_alerts,
        false_alerts_per_hour: per_hour(false_alerts, duration_s),
        duration_s,
    }
}

/// The time from the first to the last of `t` (s), 0 with fewer than two.
pub(crate) fn span_s(t: &[f64]) -> f64 {
    match (t.first(), t.last()) {
        (Some(a), Some(b)) if t.len() > 1 => b - a,
        _ => 0.0,
    }
}

/// `count` events in `duration_s` seconds, per hour (0 for no time).
pub(crate) fn per_hour(count: usize, duration_s: f64) -> f64 {
    if duration_s > 0.0 {
        count as f64 * 3600.0 / duration_s
    } else {
        0.0
    }
}

/// Whether `LOW_ADHESION` is active at `t`: the last event before it is not a clear.
pub(crate) fn alert_active_at(alerts: &[AlertEvent], t: f64) -> bool {
    let mut active = false;
    for a in alerts.iter().take_while(|a| a.t_s < t) {
        active = a.state != AlertState::Cleared;
    }
    active
}
