//! Alert logic: `LOW_ADHESION` raised when the condition is low or very low for a minimum
//! time, cleared with hysteresis.

use serde::{Deserialize, Serialize};
pub use shm_types::AlertState;
use shm_types::{
    AdhesionAlert, AlertKind, JudgementSource, TravelDirection, UnknownReason, WIRE_VERSION,
    WheelsetMask,
};
use vehicle_model::AdhesionLevel;
use vehicle_model::body::{N_WHEELSETS, Wheelset};

use crate::classifier::{WindowDecision, low_wheelsets};

/// Settings of the alert logic.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AlertConfig {
    /// The condition must be low or very low this long before the alert is raised (s).
    pub raise_after_s: f64,
    /// The condition must be dry or wet this long before the alert is cleared (s).
    pub clear_after_s: f64,
    /// While the alert is active, a new level (low ↔ very low) must hold this long before the
    /// alert is updated to it (s), so that a condition near the boundary does not flap.
    pub update_after_s: f64,
    /// Probability of low or very low adhesion above which a decision counts as low, and
    /// 1 − this, below which it counts as not low (dry or wet); in between it counts neither
    /// way. Dry and wet are hard to tell apart, so the alert asks the binary question.
    pub min_confidence: f64,
    /// One wheelset alone counts as low when its own probability of low adhesion reaches this
    /// (the leading wheelset meets a low-adhesion patch first).
    pub single_wheelset_confidence: f64,
    /// Accumulated low-adhesion evidence (the classifier's CUSUM, tempered log-likelihood
    /// units) that raises the alert at once, and that holds off clearing while above.
    pub evidence_threshold: f64,
}

impl AlertConfig {
    /// The shipped settings for estimates smoothed over `lag` frames (evidence threshold 7),
    /// or for the filter's own estimates when `lag` is 0 (8, [`AlertConfig::default`]).
    pub fn for_smoothing_lag(lag: usize) -> Self {
        AlertConfig {
            evidence_threshold: if lag == 0 { 8.0 } else { 7.0 },
            ..Self::default()
        }
    }
}

/// Settings for the filter's own estimates (no smoothing).
impl Default for AlertConfig {
    fn default() -> Self {
        AlertConfig {
            raise_after_s: 0.2,
            clear_after_s: 1.5,
            update_after_s: 0.1,
            min_confidence: 0.8,
            single_wheelset_confidence: 0.99,
            evidence_threshold: 8.0,
        }
    }
}

/// One alert event, as written to JSON lines and published.
#[derive(Clone, Debug, PartialEq)]
pub struct AlertEvent {
    /// Alert kind: [`AlertKind::LowAdhesion`].
    pub kind: AlertKind,
    /// Raised, updated or cleared.
    pub state: AlertState,
    /// Monotonic number of the event within this monitor's run.
    pub id: u64,
    /// The episode: the id of the raise that opened it; numbered with the ids, by
    /// [`Episodes`] (0 until then).
    pub episode: u64,
    /// Which way the vehicle ran at the decision.
    pub direction: TravelDirection,
    /// Adhesion level (low, very low; for `cleared` the level now in force).
    pub level: shm_types::AdhesionLevel,
    /// Probability of low adhesion (raised, updated) or of not-low adhesion (cleared), 0–1.
    pub confidence: f64,
    /// Wheelsets that point to low adhesion: their own window fit is low or very low, or
    /// their own evidence holds at least a quarter of the evidence threshold.
    pub wheelsets: WheelsetMask,
    /// Time of the triggering estimate (s).
    pub t_s: f64,
    /// Along-track position of the body centre (m).
    pub position_m: f64,
    /// The track span the decision window covered under the named wheelsets (m): from the
    /// rearmost named wheelset's position a window earlier to the foremost one's now. NaN
    /// when no wheelset is named or the position is unknown.
    pub span_m: (f64, f64),
    /// The reported level's adhesion coefficient μ0 (Table 1), NaN when cleared.
    pub mu: f64,
    /// The band of μ: the range of μ0 of the levels the evidence holds, its lower end raised
    /// to the adhesion in use; NaN when not estimated (the paper's tangent runs).
    pub mu_band: (f64, f64),
    /// Each wheelset's level at the decision; `unknown` where not judged. On the paper's
    /// tangent runs, which alert on the vehicle as a whole, each wheelset's own best level of
    /// the window (`unknown` with too few informative samples).
    pub wheelset_levels: [shm_types::AdhesionLevel; N_WHEELSETS],
    /// Why each `unknown` wheelset is unknown.
    pub wheelset_reasons: [UnknownReason; N_WHEELSETS],
    /// The evidence each wheelset's level rests on: its own, or its bogie's.
    pub wheelset_sources: [JudgementSource; N_WHEELSETS],
    /// Seq of the estimate that triggered the event.
    pub seq: u64,
    /// Standard deviation of the positions (m); NaN when unknown.
    pub position_sd_m: f64,
}

impl AlertEvent {
    /// The wire form, decided at `decision_ns` (CLOCK_MONOTONIC), about the route of
    /// `route_checksum` (0 without a route).
    pub fn to_wire(&self, decision_ns: u64, route_checksum: u64) -> AdhesionAlert {
        AdhesionAlert {
            version: WIRE_VERSION,
            kind: self.kind.to_wire(),
            state: self.state.to_wire(),
            level: self.level.to_wire(),
            id: self.id,
            seq: self.seq,
            t: self.t_s,
            position: self.position_m,
            span_start_m: self.span_m.0,
            span_end_m: self.span_m.1,
            position_sd_m: self.position_sd_m,
            confidence: self.confidence,
            mu: self.mu,
            mu_low: self.mu_band.0,
            mu_high: self.mu_band.1,
            wheelsets: self.wheelsets.bits(),
            direction: self.direction.to_wire(),
            wheelset_levels: self.wheelset_levels.map(|l| l.to_wire()),
            wheelset_reasons: self.wheelset_reasons.map(|r| r.to_wire()),
            decision_ns,
            route_checksum,
            episode: self.episode,
            wheelset_sources: self.wheelset_sources.map(|s| s.to_wire()),
        }
    }

    /// The named wheelsets, eq 55 order.
    pub fn wheelset_names(&self) -> Vec<&'static str> {
        self.wheelsets.names()
    }
}

/// The JSON line: `alert`, `state`, `id`, `episode`, `direction`, `level`, `category` (the driver's: `good`,
/// `expected`, `reportable`, or null), `confidence`, `wheelsets` (names), `t_s`,
/// `position_m`, `span_start_m`, `span_end_m`, `mu`, `mu_low`, `mu_high` (null when
/// unknown), `wheelset_levels` (name → level, or `unknown (reason)`), `wheelset_sources` (name →
/// the evidence the level rests on: `longitudinal`, `bogie`, `lateral`, `both` or `none`), `seq`.
impl Serialize for AlertEvent {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Line<'a> {
            alert: &'a str,
            state: &'a str,
            id: u64,
            episode: u64,
            direction: &'a str,
            level: &'a str,
            category: Option<&'a str>,
            confidence: f64,
            wheelsets: Vec<&'static str>,
            t_s: f64,
            position_m: f64,
            span_start_m: f64,
            span_end_m: f64,
            position_sd_m: f64,
            mu: f64,
            mu_low: f64,
            mu_high: f64,
            wheelset_levels: std::collections::BTreeMap<&'static str, String>,
            wheelset_sources: std::collections::BTreeMap<&'static str, &'static str>,
            seq: u64,
        }
        Line {
            alert: self.kind.name(),
            state: self.state.name(),
            id: self.id,
            episode: self.episode,
            direction: self.direction.name(),
            level: self.level.name(),
            category: self.level.driver_category().map(|c| c.name()),
            confidence: self.confidence,
            wheelsets: self.wheelset_names(),
            t_s: self.t_s,
            position_m: self.position_m,
            span_start_m: self.span_m.0,
            span_end_m: self.span_m.1,
            position_sd_m: self.position_sd_m,
            mu: self.mu,
            mu_low: self.mu_band.0,
            mu_high: self.mu_band.1,
            wheelset_levels: Wheelset::ALL
                .iter()
                .map(|w| {
                    let (l, r) = (
                        self.wheelset_levels[w.index()],
                        self.wheelset_reasons[w.index()],
                    );
                    let text = if r == UnknownReason::None {
                        l.name().to_string()
                    } else {
                        format!("{} ({})", l.name(), r.name())
                    };
                    (w.name(), text)
                })
                .collect(),
            wheelset_sources: Wheelset::ALL
                .iter()
                .map(|w| (w.name(), self.wheelset_sources[w.index()].name()))
                .collect(),
            seq: self.seq,
        }
        .serialize(s)
    }
}

/// The alert state machine.
#[derive(Clone, Debug)]
pub struct AlertLogic {
    config: AlertConfig,
    active: Option<AdhesionLevel>,
    low_since: Option<f64>,
    ok_since: Option<f64>,
    /// Since when the level has differed from the active one (the other of low and very
    /// low), without a break.
    new_level_since: Option<f64>,
    next_id: u64,
}

impl AlertLogic {
    /// A new state machine, no alert active.
    pub fn new(config: AlertConfig) -> Self {
        AlertLogic {
            config,
            active: None,
            low_since: None,
            ok_since: None,
            new_level_since: None,
            next_id: 1,
        }
    }

    /// Whether `LOW_ADHESION` is active, and at which level.
    pub fn active(&self) -> Option<AdhesionLevel> {
        self.active
    }

    fn event(
        &mut self,
        state: AlertState,
        level: AdhesionLevel,
        confidence: f64,
        d: &WindowDecision,
    ) -> AlertEvent {
        let id = self.next_id;
        self.next_id += 1;
        AlertEvent {
            kind: AlertKind::LowAdhesion,
            state,
            id,
            episode: 0,
            direction: TravelDirection::Unknown,
            level: level.into(),
            confidence,
            wheelsets: low_wheelsets(d, self.config.evidence_threshold / N_WHEELSETS as f64),
            t_s: d.t,
            position_m: d.position,
            span_m: (f64::NAN, f64::NAN),
            mu: if state == AlertState::Cleared {
                f64::NAN
            } else {
                level.params().mu0
            },
            mu_band: (f64::NAN, f64::NAN),
            wheelset_levels: d
                .per_wheelset
                .map(|l| l.map_or(shm_types::AdhesionLevel::Unknown, Into::into)),
            wheelset_reasons: [UnknownReason::None; N_WHEELSETS],
            wheelset_sources: d
                .per_wheelset
                .map(|l| l.map_or(JudgementSource::None, |_| JudgementSource::Lateral)),
            seq: d.seq,
            position_sd_m: f64::NAN,
        }
    }

    /// Take one window decision; returns the alert event it causes, if any.
    pub fn push(&mut self, d: &WindowDecision) -> Option<AlertEvent> {
        // The accumulated evidence raises at once, even when the window has too few
        // informative samples to decide.
        let evidence = d.low_evidence >= self.config.evidence_threshold;
        if d.level.is_none() && !evidence {
            return None;
        }
        // Kept only by a decision that still differs from the active level.
        let new_level_since = self.new_level_since.take();
        let p = &d.probabilities;
        let p_low = p[2] + p[3];
        let one_wheelset = d.per_wheelset_p_low.iter().copied().fold(0.0, f64::max);
        let window_low = d.level.is_some()
            && (p_low >= self.config.min_confidence
                || one_wheelset >= self.config.single_wheelset_confidence);
        if window_low || evidence {
            let level = if p[3] > p[2] {
                AdhesionLevel::VeryLow
            } else {
                AdhesionLevel::Low
            };
            // The evidence as a probability: a log-likelihood ratio S gives odds e^S.
            let confidence = p_low.max(1.0 / (1.0 + (-d.low_evidence).exp()));
            self.ok_since = None;
            let since = *self.low_since.get_or_insert(d.t);
            match self.active {
                None if evidence || d.t - since >= self.config.raise_after_s - 1e-9 => {
                    self.active = Some(level);
                    Some(self.event(AlertState::Raised, level, confidence, d))
                }
                Some(active) if active != level => {
                    let since = *self.new_level_since.insert(new_level_since.unwrap_or(d.t));
                    if d.t - since >= self.config.update_after_s - 1e-9 {
                        self.active = Some(level);
                        self.new_level_since = None;
                        Some(self.event(AlertState::Updated, level, confidence, d))
                    } else {
                        None
                    }
                }
                _ => None,
            }
        } else if p_low <= 1.0 - self.config.min_confidence {
            let level = if p[1] > p[0] {
                AdhesionLevel::Wet
            } else {
                AdhesionLevel::Dry
            };
            self.low_since = None;
            let since = *self.ok_since.get_or_insert(d.t);
            if self.active.is_some() && d.t - since >= self.config.clear_after_s - 1e-9 {
                self.active = None;
                Some(self.event(AlertState::Cleared, level, 1.0 - p_low, d))
            } else {
                None
            }
        } else {
            None
        }
    }
}

/// The episode of each alert event: the id of the raise that opened it. One open episode
/// per alert kind; an update or clear with none open (its raise came before a restart)
/// is its own episode.
#[derive(Clone, Debug, Default)]
pub struct Episodes {
    open: Vec<(AlertKind, u64)>,
}

impl Episodes {
    /// The episode of the event `id` of `kind` in `state`.
    pub fn of(&mut self, kind: AlertKind, state: AlertState, id: u64) -> u64 {
        let at = self.open.iter().position(|(k, _)| *k == kind);
        match (state, at) {
            (AlertState::Raised, Some(i)) => {
                self.open[i].1 = id;
                id
            }
            (AlertState::Raised, None) => {
                self.open.push((kind, id));
                id
            }
            (AlertState::Updated, Some(i)) => self.open[i].1,
            (AlertState::Cleared, Some(i)) => self.open.swap_remove(i).1,
            (AlertState::Updated | AlertState::Cleared, None) => id,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::classifier::argmax;

    /// A decision at `t` with probabilities (dry, wet, low, very low), no evidence.
    fn decision(t: f64, p: [f64; 4]) -> WindowDecision {
        let k = argmax(&p);
        WindowDecision {
            seq: (t * 1000.0).round() as u64,
            t,
            position: 20.0 * t,
            level: Some(AdhesionLevel::ALL[k]),
            confidence: p[k],
            probabilities: p,
            per_wheelset: [None; N_WHEELSETS],
            per_wheelset_p_low: [0.0; N_WHEELSETS],
            informative: 100,
            low_evidence: 0.0,
            wheelset_evidence: [0.0; N_WHEELSETS],
        }
    }

    const LOW: [f64; 4] = [0.0, 0.0, 0.9, 0.1];
    const VERY_LOW: [f64; 4] = [0.0, 0.0, 0.1, 0.9];

    #[test]
    fn a_level_flapping_faster_than_update_after_does_not_update_and_one_that_holds_does() {
        let mut logic = AlertLogic::new(AlertConfig::default());
        let mut events = Vec::new();
        let mut t = 0.0;
        let mut step = |logic: &mut AlertLogic, p| {
            t += 0.01;
            events.extend(logic.push(&decision(t, p)));
        };
        for _ in 0..30 {
            step(&mut logic, LOW);
        }
        // Very low for 50 ms, low for 50 ms, five times over: shorter than update_after_s.
        for _ in 0..5 {
            for _ in 0..5 {
                step(&mut logic, VERY_LOW);
            }
            for _ in 0..5 {
                step(&mut logic, LOW);
            }
        }
        for _ in 0..30 {
            step(&mut logic, VERY_LOW);
        }
        let states: Vec<_> = events.iter().map(|e| (e.state, e.level.name())).collect();
        assert_eq!(
            states,
            [
                (AlertState::Raised, "low"),
                (AlertState::Updated, "very_low")
            ]
        );
        // The update comes once very low has held for update_after_s (0.1 s) after the
        // flapping ended at 0.8 s.
        let updated = events[1].t_s;
        assert!((updated - 0.9).abs() < 0.015, "updated at {updated} s");
    }

    #[test]
    fn an_alert_raised_by_evidence_alone_names_the_wheelsets_it_came_from() {
        let mut logic = AlertLogic::new(AlertConfig::default());
        // The window reads dry, but the pooled evidence has crossed the threshold, mostly
        // from the front bogie's rear wheelset (FR).
        let mut d = decision(1.0, [0.9, 0.1, 0.0, 0.0]);
        d.low_evidence = 9.0;
        d.wheelset_evidence = [1.0, 3.5, 0.0, 0.0];
        let e = logic.push(&d).expect("raised by the evidence");
        assert_eq!(e.state, AlertState::Raised);
        assert_eq!(e.wheelset_names(), ["FR"]);
        // The wire's names are the model's.
        assert_eq!(Wheelset::ALL.map(|w| w.name()), WheelsetMask::NAMES);
        // A wheelset whose own window reads low is named as well.
        let mut logic = AlertLogic::new(AlertConfig::default());
        d.per_wheelset[0] = Some(AdhesionLevel::VeryLow);
        assert_eq!(
            logic.push(&d).expect("raised").wheelsets,
            WheelsetMask::FF | WheelsetMask::FR
        );
    }

    #[test]
    fn an_episode_is_the_id_of_its_raise_per_kind() {
        use AlertKind::{EstimatorStale, LowAdhesion};
        use AlertState::{Cleared, Raised, Updated};
        let mut e = Episodes::default();
        // An update whose raise came before a restart is its own episode.
        assert_eq!(e.of(LowAdhesion, Updated, 3), 3);
        assert_eq!(e.of(LowAdhesion, Raised, 4), 4);
        assert_eq!(e.of(EstimatorStale, Raised, 5), 5);
        assert_eq!(e.of(LowAdhesion, Updated, 6), 4);
        assert_eq!(e.of(EstimatorStale, Cleared, 7), 5);
        assert_eq!(e.of(LowAdhesion, Cleared, 8), 4);
        assert_eq!(
            e.of(LowAdhesion, Cleared, 9),
            9,
            "a second clear opens nothing"
        );
        assert_eq!(e.of(LowAdhesion, Raised, 10), 10);
    }
}
