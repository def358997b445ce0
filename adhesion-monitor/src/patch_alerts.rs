//! `LOW_ADHESION` on a route, from the judgement per wheelset ([`crate::judgement`]): raised
//! when a wheelset is judged low or very low, updated as the patch's level or wheelsets
//! change, cleared when the wheelsets are judged dry or wet again, or expired once the train
//! has run a distance past the patch without any judgement at all (an alert is about a stretch
//! of track, and the train has left it).
//!
//! The states and their semantics are those of the paper's runs ([`crate::alerts`]); what
//! differs is the evidence: windows of per-wheelset judgements, where most windows of a
//! route have no judgement at all (`unknown` neither raises nor clears).

use shm_types::{AdhesionLevel, AlertKind, AlertState, TravelDirection, WheelsetMask};
use vehicle_model::body::{N_WHEELSETS, Wheelset};

use crate::alerts::AlertEvent;
use crate::judgement::VehicleJudgement;

/// Settings of the route alerts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PatchAlertConfig {
    /// Windows with a wheelset judged low must span this long before the alert is raised
    /// (s, from the first such window's end).
    pub raise_after_s: f64,
    /// A run of low windows is broken by a window judged not low, or by this long without
    /// any low window (s).
    pub raise_gap_s: f64,
    /// Windows with every judged wheelset dry or wet (and none low) this long clear it (s).
    pub clear_after_s: f64,
    /// With no low window over this distance (m), the alert expires: cleared, level
    /// `unknown`.
    pub expire_m: f64,
    /// A new level of the active alert must hold this many windows in a row before the
    /// alert is updated to it (so that a level near a boundary does not flap).
    pub update_windows: u32,
}

impl Default for PatchAlertConfig {
    /// Two low windows of 0.2 s raise; 1 s of dry/wet clears; 500 m without one expire; a
    /// new level updates after two windows.
    fn default() -> Self {
        PatchAlertConfig {
            raise_after_s: 0.2,
            raise_gap_s: 1.0,
            clear_after_s: 1.0,
            expire_m: 500.0,
            update_windows: 2,
        }
    }
}

/// The alert episode in progress.
#[derive(Clone, Copy, Debug)]
struct Episode {
    level: AdhesionLevel,
    wheelsets: WheelsetMask,
    span: (f64, f64),
    last_low_position: f64,
    /// A level other than `level` and the windows in a row it has held.
    new_level: Option<(AdhesionLevel, u32)>,
}

/// The route alert state machine.
#[derive(Clone, Debug)]
pub struct PatchAlertLogic {
    config: PatchAlertConfig,
    wheelset_x: [f64; N_WHEELSETS],
    window_s: f64,
    active: Option<Episode>,
    /// The end time of the first low window of the current run, and of the last one.
    low_run: Option<(f64, f64)>,
    /// The span seen during the run of low windows before the raise.
    pending_span: (f64, f64),
    ok_since: Option<f64>,
    next_id: u64,
}

/// The most severe of the low levels of the named wheelsets: very low above the pair above low.
fn severity(level: AdhesionLevel) -> u8 {
    match level {
        AdhesionLevel::VeryLow => 3,
        AdhesionLevel::LowOrVeryLow => 2,
        AdhesionLevel::Low => 1,
        _ => 0,
    }
}

impl PatchAlertLogic {
    /// A new state machine for judgement windows of `window_s` seconds; `wheelset_x`: each
    /// wheelset's position ahead of the body centre (m).
    pub fn new(config: PatchAlertConfig, window_s: f64, wheelset_x: [f64; N_WHEELSETS]) -> Self {
        PatchAlertLogic {
            config,
            wheelset_x,
            window_s,
            active: None,
            low_run: None,
            pending_span: (f64::INFINITY, f64::NEG_INFINITY),
            ok_since: None,
            next_id: 1,
        }
    }

    /// The level of the active alert, if any.
    pub fn active(&self) -> Option<AdhesionLevel> {
        self.active.map(|e| e.level)
    }

    /// The track under the named wheelsets over the window ending at `j` (m).
    fn window_span(&self, j: &VehicleJudgement, mask: WheelsetMask) -> (f64, f64) {
        let travel = j.speed.max(0.0) * self.window_s;
        Wheelset::ALL
            .iter()
            .filter(|w| mask.contains(WheelsetMask::of(w.index())))
            .map(|w| j.position + self.wheelset_x[w.index()])
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                (lo.min(x - travel), hi.max(x))
            })
    }

    fn event(
        &mut self,
        state: AlertState,
        level: AdhesionLevel,
        e: &Episode,
        j: &VehicleJudgement,
    ) -> AlertEvent {
        let id = self.next_id;
        self.next_id += 1;
        let named = |w: &Wheelset| e.wheelsets.contains(WheelsetMask::of(w.index()));
        let judged = Wheelset::ALL
            .iter()
            .filter(|w| named(w))
            .map(|w| j.wheelsets[w.index()])
            .filter(|w| w.level.is_low());
        let (mut mu, mut lo, mut hi, mut confidence) = (f64::NAN, f64::NAN, f64::NAN, 0.0f64);
        for w in judged {
            // The lowest μ of the named wheelsets, with the widest band.
            mu = if mu.is_nan() { w.mu } else { mu.min(w.mu) };
            lo = lo.min(w.mu_band.0);
            hi = hi.max(w.mu_band.1);
            confidence = confidence.max(w.confidence);
        }
        let cleared = state == AlertState::Cleared;
        if cleared {
            confidence = j
                .wheelsets
                .iter()
                .filter(|w| w.level.is_not_low())
                .map(|w| w.confidence)
                .fold(0.0, f64::max);
        }
        AlertEvent {
            kind: AlertKind::LowAdhesion,
            state,
            id,
            episode: 0,
            direction: TravelDirection::of_speed(j.speed),
            level,
            confidence,
            wheelsets: e.wheelsets,
            t_s: j.t,
            position_m: j.position,
            span_m: e.span,
            mu: if cleared { f64::NAN } else { mu },
            mu_band: if cleared {
                (f64::NAN, f64::NAN)
            } else {
                (lo, hi)
            },
            wheelset_levels: j.wheelsets.map(|w| w.level),
            wheelset_reasons: j.wheelsets.map(|w| w.reason),
            wheelset_sources: j.wheelsets.map(|w| w.source),
            seq: j.seq,
            position_sd_m: j.position_sd,
        }
    }

    /// Take one window's judgement; returns the alert event it causes, if any.
    pub fn push(&mut self, j: &VehicleJudgement) -> Option<AlertEvent> {
        let mut low = WheelsetMask::empty();
        let mut worst = AdhesionLevel::Unknown;
        let mut not_low = 0;
        for w in Wheelset::ALL {
            let level = j.wheelsets[w.index()].level;
            if level.is_low() {
                low |= WheelsetMask::of(w.index());
                if severity(level) > severity(worst) {
                    worst = level;
                }
            } else if level.is_not_low() {
                not_low += 1;
            }
        }
        if !low.is_empty() {
            self.ok_since = None;
            let span = self.window_span(j, low);
            let run = match self.low_run {
                Some((first, last)) if j.t - last <= self.config.raise_gap_s + 1e-9 => (first, j.t),
                _ => {
                    self.pending_span = (f64::INFINITY, f64::NEG_INFINITY);
                    (j.t, j.t)
                }
            };
            self.low_run = Some(run);
            self.pending_span = (
                self.pending_span.0.min(span.0),
                self.pending_span.1.max(span.1),
            );
            match self.active {
                None if run.1 - run.0 >= self.config.raise_after_s - 1e-9 => {
                    let e = Episode {
                        level: worst,
                        wheelsets: low,
                        span: self.pending_span,
                        last_low_position: j.position,
                        new_level: None,
                    };
                    self.active = Some(e);
                    Some(self.event(AlertState::Raised, worst, &e, j))
                }
                None => None,
                Some(mut e) => {
                    e.span = (e.span.0.min(span.0), e.span.1.max(span.1));
                    e.last_low_position = j.position;
                    let grown = !e.wheelsets.contains(low);
                    e.wheelsets |= low;
                    e.new_level = match e.new_level {
                        _ if worst == e.level => None,
                        Some((l, n)) if l == worst => Some((l, n + 1)),
                        _ => Some((worst, 1)),
                    };
                    let changed = e
                        .new_level
                        .is_some_and(|(_, n)| n >= self.config.update_windows);
                    if changed {
                        e.level = worst;
                        e.new_level = None;
                    }
                    self.active = Some(e);
                    (grown || changed).then(|| self.event(AlertState::Updated, e.level, &e, j))
                }
            }
        } else if not_low > 0 {
            self.low_run = None;
            let since = *self.ok_since.get_or_insert(j.t - self.window_s);
            let e = self.active?;
            if j.t - since < self.config.clear_after_s - 1e-9 {
                return None;
            }
            let level = j
                .wheelsets
                .iter()
                .map(|w| w.level)
                .filter(|l| l.is_not_low())
                .reduce(|a, b| if a == b { a } else { AdhesionLevel::DryOrWet })
                .unwrap_or(AdhesionLevel::DryOrWet);
            self.active = None;
            Some(self.event(AlertState::Cleared, level, &e, j))
        } else {
            self.ok_since = None;
            let e = self.active?;
            if (j.position - e.last_low_position).abs() < self.config.expire_m {
                return None;
            }
            self.active = None;
            Some(self.event(AlertState::Cleared, AdhesionLevel::Unknown, &e, j))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::judgement::WheelsetJudgement;
    use shm_types::UnknownReason;

    fn judged(level: AdhesionLevel) -> WheelsetJudgement {
        WheelsetJudgement::judged(level, 0.06, (0.04, 0.06))
    }

    fn window(t: f64, levels: [Option<AdhesionLevel>; N_WHEELSETS]) -> VehicleJudgement {
        VehicleJudgement {
            t,
            seq: (t * 1000.0) as u64,
            position: 20.0 * t,
            position_sd: f64::NAN,
            speed: 20.0,
            wheelsets: levels.map(|l| {
                l.map_or(
                    WheelsetJudgement::unknown(UnknownReason::NoExcitation),
                    judged,
                )
            }),
        }
    }

    #[test]
    fn a_patch_raises_on_its_second_window_updates_as_it_spreads_and_clears_on_good_rail() {
        use AdhesionLevel::*;
        let mut logic =
            PatchAlertLogic::new(PatchAlertConfig::default(), 0.2, [8.85, 6.35, -6.35, -8.85]);
        let mut events = Vec::new();
        let mut t = 0.0;
        let mut push = |logic: &mut PatchAlertLogic, levels| {
            t += 0.2;
            events.extend(logic.push(&window(t, levels)));
        };
        // Dry, then the front wheelset low once: not yet.
        push(&mut logic, [Some(Dry); 4]);
        push(&mut logic, [Some(Low), Some(Dry), Some(Dry), Some(Dry)]);
        assert!(logic.active().is_none());
        // Its second low window raises.
        push(&mut logic, [Some(Low), Some(Dry), Some(Dry), Some(Dry)]);
        // The rear bogie follows: updated (wheelsets grew), then very low: updated.
        push(&mut logic, [Some(Low), None, Some(Low), None]);
        // Very low once, low, then very low twice: updated on the second.
        push(&mut logic, [Some(VeryLow), None, Some(Low), None]);
        push(&mut logic, [Some(Low), None, Some(Low), None]);
        push(&mut logic, [Some(VeryLow), None, Some(Low), None]);
        assert_eq!(logic.active(), Some(Low));
        push(&mut logic, [Some(VeryLow), None, Some(Low), None]);
        // Unknown windows hold it.
        for _ in 0..20 {
            push(&mut logic, [None; 4]);
        }
        // Good rail for 1 s clears it.
        for _ in 0..5 {
            push(&mut logic, [Some(Wet), Some(DryOrWet), None, None]);
        }
        let states: Vec<_> = events.iter().map(|e| (e.state, e.level)).collect();
        assert_eq!(
            states,
            [
                (AlertState::Raised, Low),
                (AlertState::Updated, Low),
                (AlertState::Updated, VeryLow),
                (AlertState::Cleared, DryOrWet),
            ]
        );
        let raised = &events[0];
        assert_eq!(raised.wheelsets, WheelsetMask::FF);
        // The span runs from the front wheelset a window before the first low one to now.
        let (a, b) = raised.span_m;
        assert!((a - (20.0 * 0.4 + 8.85 - 4.0)).abs() < 1e-9, "{a}");
        assert!((b - (20.0 * 0.6 + 8.85)).abs() < 1e-9, "{b}");
        assert_eq!(events[1].wheelsets, WheelsetMask::FF | WheelsetMask::RF);
        assert_eq!(raised.mu, 0.06);
        // Five good windows span 1 s: the fifth clears.
        assert!((events[3].t_s - 6.6).abs() < 1e-9, "{}", events[3].t_s);
    }

    #[test]
    fn an_alert_says_on_the_wire_and_in_json_which_levels_came_from_a_bogie() {
        use shm_types::JudgementSource;
        let mut logic =
            PatchAlertLogic::new(PatchAlertConfig::default(), 0.2, [8.85, 6.35, -6.35, -8.85]);
        let mut w = window(
            0.2,
            [
                Some(AdhesionLevel::Low),
                Some(AdhesionLevel::Low),
                None,
                None,
            ],
        );
        w.wheelsets[1].source = JudgementSource::Bogie;
        assert!(logic.push(&w).is_none());
        w.t = 0.4;
        let raised = logic.push(&w).expect("the second low window raises");
        let unjudged = JudgementSource::None;
        assert_eq!(
            raised.wheelset_sources,
            [
                JudgementSource::Longitudinal,
                JudgementSource::Bogie,
                unjudged,
                unjudged
            ]
        );
        let wire = raised.to_wire(1, 2);
        assert_eq!(wire.wheelset_source(1), Ok(JudgementSource::Bogie));
        assert_eq!(wire.wheelset_source(2), Ok(unjudged));
        let json: serde_json::Value =
            serde_json::from_str(&serde_json::to_string(&raised).unwrap()).unwrap();
        assert_eq!(json["wheelset_sources"]["FR"], "bogie");
        assert_eq!(json["wheelset_sources"]["FF"], "longitudinal");
        assert_eq!(json["wheelset_levels"]["RF"], "unknown (no_excitation)");
    }

    #[test]
    fn one_low_window_raises_nothing_and_an_alert_left_behind_expires_as_unknown() {
        use AdhesionLevel::*;
        let mut logic = PatchAlertLogic::new(PatchAlertConfig::default(), 0.2, [0.0; 4]);
        // Isolated low windows, 2 s apart: never two in a run.
        let mut t = 0.0;
        for _ in 0..10 {
            t += 0.2;
            assert!(
                logic
                    .push(&window(t, [Some(Low), None, None, None]))
                    .is_none()
            );
            for _ in 0..9 {
                t += 0.2;
                assert!(logic.push(&window(t, [None; 4])).is_none());
            }
        }
        // A raise, then silence: expired after 500 m (25 s at 20 m/s).
        let mut events = Vec::new();
        for _ in 0..2 {
            t += 0.2;
            events.extend(logic.push(&window(t, [Some(VeryLow); 4])));
        }
        let raised_at = t;
        for _ in 0..200 {
            t += 0.2;
            events.extend(logic.push(&window(t, [None; 4])));
        }
        assert_eq!(events.len(), 2, "{events:?}");
        assert_eq!(events[1].state, AlertState::Cleared);
        assert_eq!(events[1].level, Unknown);
        let travelled = 20.0 * (events[1].t_s - raised_at);
        assert!((500.0..504.0).contains(&travelled), "{travelled}");
    }
}
