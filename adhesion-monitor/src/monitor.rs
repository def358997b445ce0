//! The monitor: classifier and alert logic fed one estimate at a time, as the estimator
//! publishes it. Each estimate of frame k carries the smoothed estimate of frame k − lag
//! beside the filter's own; the monitor classifies the smoothed one, with the settings for
//! that lag, and the filter's own when the estimator smooths nothing (lag 0, or inertial
//! sensors). It never rebuilds the estimator's filter: what the estimator did travels with
//! every estimate.

use shm_types::{EstimateHealth, ForceEstimate};
use vehicle_model::VehicleParams;
use vehicle_model::body::{N_WHEELSETS, Wheelset};

use crate::alerts::{AlertConfig, AlertEvent, AlertLogic};
use crate::classifier::{AdhesionClassifier, ClassifierConfig, EstimateInput, WindowDecision};
use crate::judgement::{
    Conditions, Fusion, FusionConfig, LateralView, VehicleJudgement, WheelsetJudgement,
};
use crate::longitudinal::{
    CurvingObserver, LongitudinalConfig, LongitudinalEvidence, LongitudinalSample, curvature_under,
};
use crate::patch_alerts::{PatchAlertConfig, PatchAlertLogic};
use crate::segment_summary::{SegmentSummaries, SegmentSummary};
use shm_types::UnknownReason;
use vehicle_model::{CreepLaw, Route};

/// What the monitor is set up with; the classifier's settings follow the smoothing lag of
/// the estimates ([`ClassifierConfig::for_smoothing_lag`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MonitorSettings {
    /// The alert logic's timing and confidences; its evidence threshold is replaced by the
    /// lag's ([`AlertConfig::for_smoothing_lag`]) unless `evidence_threshold` is given.
    pub alert: AlertConfig,
    /// An evidence threshold that holds whatever the lag.
    pub evidence_threshold: Option<f64>,
}

impl MonitorSettings {
    /// The shipped settings.
    pub fn shipped() -> Self {
        MonitorSettings {
            alert: AlertConfig::for_smoothing_lag(0),
            evidence_threshold: None,
        }
    }

    /// The alert logic for estimates smoothed over `lag` frames.
    pub fn alert_config(&self, lag: usize) -> AlertConfig {
        AlertConfig {
            evidence_threshold: self
                .evidence_threshold
                .unwrap_or(AlertConfig::for_smoothing_lag(lag).evidence_threshold),
            ..self.alert
        }
    }
}

/// What happened to the estimates pushed so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct MonitorCounts {
    /// Estimates whose smoothed frame k − lag was classified.
    pub smoothed: u64,
    /// Estimates of a smoothing estimator whose frame k − lag came out unsmoothed (a start,
    /// a gap, a reset, a gain not yet steady) or not yet: not classified.
    pub not_smoothed: u64,
    /// Estimates whose creepage the sensor set does not measure (inertial): adhesion is not
    /// judged from them.
    pub unassessable: u64,
    /// Estimates smoothed over another lag than the first ones (an estimator restarted with
    /// another setting): not classified.
    pub other_lag: u64,
    /// On a route: estimates made with another route, or none (their route checksum is not
    /// the installed route's): every wheelset judged `unknown` (flagged).
    pub other_route: u64,
    /// On a route: judgement windows.
    pub windows: u64,
    /// On a route: wheelset-windows judged (not `unknown`).
    pub wheelsets_judged: u64,
    /// On a route: wheelset-windows `unknown` because the estimate or axle was flagged.
    pub wheelsets_flagged: u64,
    /// On a route: wheelset-windows where the lateral and longitudinal evidence disagreed
    /// (the longitudinal kept).
    pub conflicts: u64,
}

/// What one estimate gave the monitor.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MonitorStep {
    /// The lateral classifier's window decision (every hop).
    pub decision: Option<WindowDecision>,
    /// On a route: the judgement per wheelset (every longitudinal window).
    pub judgement: Option<VehicleJudgement>,
    /// The alert event it caused.
    pub alert: Option<AlertEvent>,
    /// On a route: a segment's summary the judgements completed (for the fleet).
    pub summary: Option<SegmentSummary>,
}

/// Length of the route segments summarised for the fleet (m).
pub const SUMMARY_SEGMENT_M: f64 = 100.0;

/// Half the span of track under the vehicle whose curvature gates the longitudinal evidence
/// (m), beside three σ of the position estimate: the vehicle's half length and a margin.
pub const VEHICLE_HALF_SPAN: f64 = 12.0;

/// The judgement on a route: longitudinal evidence, its fusion with the lateral, the alerts.
struct RouteJudge {
    route: Route,
    checksum: u64,
    evidence: LongitudinalEvidence,
    /// The curving creepages where the sensor set measures them.
    curving: CurvingObserver,
    fusion: Fusion,
    alerts: PatchAlertLogic,
    summaries: SegmentSummaries,
    /// The classifier's latest decision, when the sensor set observes the creepage.
    lateral: Option<WindowDecision>,
    /// An estimate of the current window had another route's checksum.
    other_route_in_window: bool,
    /// The track under the vehicle curved (or was unknown) during the current window.
    curve_in_window: bool,
}

/// Classifier and alert logic for one smoothing lag.
struct Chain {
    lag: usize,
    classifier: AdhesionClassifier,
    alerts: AlertLogic,
}

/// Classifier and alert state machine, fed the estimator's records.
pub struct Monitor {
    params: VehicleParams,
    rate: f64,
    settings: MonitorSettings,
    chain: Option<Chain>,
    counts: MonitorCounts,
    /// Each wheelset's position ahead of the body centre (m).
    wheelset_x: [f64; N_WHEELSETS],
    route: Option<RouteJudge>,
    /// The creep law of the lateral bank's levels.
    law: CreepLaw,
}

impl Monitor {
    /// A monitor for estimates arriving at `rate` (Hz).
    pub fn new(params: &VehicleParams, rate: f64, settings: MonitorSettings) -> Self {
        Monitor {
            params: params.clone(),
            rate,
            settings,
            chain: None,
            counts: MonitorCounts::default(),
            wheelset_x: params.wheelset_x(),
            route: None,
            law: CreepLaw::Table1,
        }
    }

    /// A monitor for estimates made on `route` (the estimator's installed route: the
    /// estimates must carry its checksum), its adhesion levels under the creep law `law`
    /// (the route's own, or another to replay a run simulated under it). The alerts come
    /// from the judgement per wheelset ([`crate::judgement`], [`crate::patch_alerts`]), which
    /// uses the lateral classifier where the sensor set observes the creepage.
    pub fn on_route(
        params: &VehicleParams,
        rate: f64,
        settings: MonitorSettings,
        route: Route,
        law: CreepLaw,
    ) -> Self {
        let mut m = Monitor::new(params, rate, settings);
        m.law = law;
        let evidence = LongitudinalEvidence::new(params, law, LongitudinalConfig::default());
        let window_s = evidence.config().window_s;
        m.route = Some(RouteJudge {
            checksum: u64::from(route.checksum()),
            fusion: Fusion::new(law, FusionConfig::for_alerts(&settings.alert)),
            alerts: PatchAlertLogic::new(PatchAlertConfig::default(), window_s, m.wheelset_x),
            summaries: SegmentSummaries::new(SUMMARY_SEGMENT_M, m.wheelset_x),
            evidence,
            curving: CurvingObserver::new(params),
            route,
            lateral: None,
            other_route_in_window: false,
            curve_in_window: false,
        });
        m
    }

    /// The monitor with another fusion of the lateral and longitudinal evidence (on a route;
    /// for experiments).
    pub fn with_fusion(mut self, config: FusionConfig) -> Self {
        if let Some(r) = self.route.as_mut() {
            r.fusion = Fusion::new(self.law, config);
        }
        self
    }

    /// The monitor with other settings of the longitudinal evidence (on a route; for
    /// experiments). Call it before the first estimate: the evidence starts afresh.
    pub fn with_longitudinal(mut self, config: LongitudinalConfig) -> Self {
        if let Some(r) = self.route.as_mut() {
            r.evidence = LongitudinalEvidence::new(&self.params, self.law, config);
        }
        self
    }

    /// The monitor with each axle's offset against the creep law carried from an earlier
    /// run of this vehicle ([`Monitor::law_offsets`] at its end, or a calibration file):
    /// judged from the first window instead of after 50 windows of braking at a held level
    /// ([`crate::law_calibration::LawCalibration::carry`]), with the radius ratios of the
    /// wheels they were learnt beside ([`Monitor::law_wheels`] then; NaN where none): on other
    /// wheels they are all dropped ([`crate::law_calibration::LawCalibration::carry_wheels`]).
    /// On a route; call it before the first estimate.
    pub fn with_carried_offsets(
        mut self,
        offsets: &[Option<crate::law_calibration::CreepageOffset>; N_WHEELSETS],
        wheels: &[f64; N_WHEELSETS],
    ) -> Self {
        if let Some(r) = self.route.as_mut() {
            r.evidence.carry_wheels(wheels);
            for (i, o) in offsets.iter().enumerate() {
                if let Some(o) = o {
                    r.evidence.carry_offset(i, o.offset, o.sd);
                }
            }
        }
        self
    }

    /// The installed route, if any.
    pub fn route(&self) -> Option<&Route> {
        self.route.as_ref().map(|r| &r.route)
    }

    /// Each wheelset's position ahead of the body centre (m), eq 55 order.
    pub fn wheelset_x(&self) -> [f64; N_WHEELSETS] {
        self.wheelset_x
    }

    /// On a route, the length of a judgement window (s).
    pub fn judgement_window_s(&self) -> Option<f64> {
        self.route.as_ref().map(|r| r.evidence.config().window_s)
    }

    /// The end of the run: the segment summaries not yet given (those still under the
    /// vehicle among them); none off a route.
    pub fn finish_summaries(&mut self) -> Vec<SegmentSummary> {
        self.route
            .as_mut()
            .map_or_else(Vec::new, |j| j.summaries.finish())
    }

    /// The installed route's checksum, 0 without a route (as on the wire).
    pub fn route_checksum(&self) -> u64 {
        self.route.as_ref().map_or(0, |r| r.checksum)
    }

    /// Take one record of the estimator: the window decision (every hop), on a route the
    /// judgement per wheelset (every longitudinal window), and the alert event they caused.
    /// The classifier sees [`EstimateInput::from_record`]: at frame k the smoothed
    /// estimate of frame k − lag, the first moment it is known, stamped with frame k, so
    /// decisions and alerts carry the frame at which they were made and their delays include
    /// the lag. An input marked not smoothed is not used (it still moves the window on).
    pub fn push_estimate(&mut self, e: &ForceEstimate) -> MonitorStep {
        let (decision, lateral_alert) = self.push_lateral(e);
        let Some(judge) = self.route.as_mut() else {
            return MonitorStep {
                decision,
                alert: lateral_alert,
                ..MonitorStep::default()
            };
        };
        // The latest decision (one of estimates whose creepage is unmeasured judges no
        // wheelset, so it gives no view).
        if decision.is_some() {
            judge.lateral = decision;
        }
        let other_route = e.route_checksum != judge.checksum;
        if other_route {
            self.counts.other_route += 1;
            judge.other_route_in_window = true;
        }
        let curvature = if e.position.is_finite() && !other_route {
            let half = VEHICLE_HALF_SPAN + 3.0 * e.position_sd.max(0.0);
            curvature_under(&judge.route, e.position, half)
        } else {
            f64::NAN
        };
        if curvature.is_nan() || curvature > judge.evidence.config().max_curvature {
            judge.curve_in_window = true;
        }
        let mut sample = LongitudinalSample::from_record(e, curvature);
        if curvature > judge.evidence.config().max_curvature {
            sample.curving =
                judge
                    .curving
                    .observe(e, &judge.route, judge.route.distance_at(e.position));
        }
        let Some(axles) = judge.evidence.push(&sample) else {
            return MonitorStep {
                decision,
                ..MonitorStep::default()
            };
        };
        let window_s = judge.evidence.config().window_s;
        // The lateral view counts when its window ended within this one.
        let lateral = judge.lateral.filter(|d| e.t - d.t < window_s);
        let flagged = std::mem::take(&mut judge.other_route_in_window);
        let at = Conditions {
            speed: e.speed,
            in_curve: std::mem::take(&mut judge.curve_in_window),
        };
        let wheelsets = Wheelset::ALL.map(|w| {
            if flagged {
                return WheelsetJudgement::unknown(UnknownReason::Flagged);
            }
            let view = lateral.as_ref().and_then(|d| LateralView::of(d, w));
            judge.fusion.fuse(w, &axles[w.index()], view, at)
        });
        let j = VehicleJudgement {
            t: e.t,
            seq: e.seq,
            position: e.position,
            position_sd: e.position_sd,
            speed: e.speed,
            wheelsets,
        };
        self.counts.windows += 1;
        for w in &wheelsets {
            if w.reason == UnknownReason::None {
                self.counts.wheelsets_judged += 1;
            } else if w.reason == UnknownReason::Flagged {
                self.counts.wheelsets_flagged += 1;
            }
        }
        let alert = judge.alerts.push(&j);
        let summary = judge.summaries.push(&j);
        MonitorStep {
            decision,
            judgement: Some(j),
            alert,
            summary,
        }
    }

    /// The lateral classifier and, off a route, its alerts.
    fn push_lateral(&mut self, e: &ForceEstimate) -> (Option<WindowDecision>, Option<AlertEvent>) {
        let lag = e.smoothed.lag as usize;
        let input = EstimateInput::from_record(e);
        if input.health.contains(EstimateHealth::CREEPAGE_UNMEASURED) {
            self.counts.unassessable += 1;
        } else if input.not_smoothed {
            self.counts.not_smoothed += 1;
        } else if lag > 0 {
            self.counts.smoothed += 1;
        }
        if self.chain.as_ref().is_some_and(|c| c.lag != lag) {
            self.counts.other_lag += 1;
            return (None, None);
        }
        let (params, rate, settings, law) = (&self.params, self.rate, &self.settings, self.law);
        let chain = self.chain.get_or_insert_with(|| Chain {
            lag,
            classifier: AdhesionClassifier::new(
                params,
                ClassifierConfig::for_smoothing_lag(lag),
                rate,
            )
            .with_creep_law(law),
            alerts: AlertLogic::new(settings.alert_config(lag)),
        });
        let Some(d) = chain.classifier.push(&input) else {
            return (None, None);
        };
        if self.route.is_some() {
            // On a route the alerts come from the judgements.
            return (Some(d), None);
        }
        let window_m = chain.classifier.config().window_s * input.speed;
        let event = chain.alerts.push(&d).map(|mut a| {
            a.span_m = span(&self.wheelset_x, &a, window_m);
            a
        });
        (Some(d), event)
    }

    /// The classifier settings in use (those for lag 0 before the first estimate).
    pub fn classifier_config(&self) -> ClassifierConfig {
        self.chain.as_ref().map_or_else(
            || ClassifierConfig::for_smoothing_lag(0),
            |c| *c.classifier.config(),
        )
    }

    /// The smoothing lag of the estimates classified (0 before the first one).
    pub fn smoothing_lag(&self) -> usize {
        self.chain.as_ref().map_or(0, |c| c.lag)
    }

    /// Each axle's radius offset learnt against the creep law
    /// ([`crate::law_calibration`]): `None` for an axle not (yet) learnt that way, every one
    /// without a route.
    pub fn law_offsets(&self) -> [Option<crate::law_calibration::CreepageOffset>; N_WHEELSETS] {
        let c = self.route.as_ref().map(|r| r.evidence.calibration());
        std::array::from_fn(|i| c.and_then(|c| c.offset(i)))
    }

    /// The radius ratios of the axles the estimator has calibrated, as last seen (NaN for the
    /// others, and without a route): the wheels [`Monitor::law_offsets`] belong to.
    pub fn law_wheels(&self) -> [f64; N_WHEELSETS] {
        self.route.as_ref().map_or([f64::NAN; N_WHEELSETS], |r| {
            r.evidence.calibration().wheels()
        })
    }

    /// Which axles' carried offsets ([`Monitor::with_carried_offsets`]) this run dropped,
    /// and why.
    pub fn carried_offsets_rejected(
        &self,
    ) -> [Option<crate::law_calibration::CarriedRejection>; N_WHEELSETS] {
        let c = self.route.as_ref().map(|r| r.evidence.calibration());
        std::array::from_fn(|i| c.and_then(|c| c.carried_rejected(i)))
    }

    /// What happened to the estimates so far.
    pub fn counts(&self) -> MonitorCounts {
        MonitorCounts {
            conflicts: self.route.as_ref().map_or(0, |r| r.fusion.conflicts()),
            ..self.counts
        }
    }
}

/// The track span under the wheelsets an alert names over the last window of `window_m`
/// metres: from the rearmost one a window earlier to the foremost one now (m); NaN when it
/// names none or the position is unknown. `wheelset_x`: each wheelset ahead of the body centre.
fn span(wheelset_x: &[f64; N_WHEELSETS], a: &AlertEvent, window_m: f64) -> (f64, f64) {
    let named = Wheelset::ALL
        .iter()
        .filter(|w| a.wheelsets.contains(shm_types::WheelsetMask::of(w.index())))
        .map(|w| wheelset_x[w.index()]);
    let (lo, hi) = named.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
        (lo.min(x), hi.max(x))
    });
    if lo > hi || !a.position_m.is_finite() || !window_m.is_finite() {
        return (f64::NAN, f64::NAN);
    }
    (a.position_m + lo - window_m, a.position_m + hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::{AdhesionLevel, AxleHealth, EstimateFlags};
    use vehicle_model::ContactPatch;

    /// An onboard estimate at frame `k` (1 kHz) of every axle braking on dry rail under
    /// `polach2005` at creepage 1e-3, 30 m/s, on `demo`'s first tangent.
    fn braking(k: u64, route_checksum: u64) -> ForceEstimate {
        let params = VehicleParams::ward2011();
        let law = CreepLaw::Polach2005;
        let f = -2.0
            * ContactPatch::new(&params).force(
                1e-3,
                0.0,
                30.0,
                &law.params(vehicle_model::AdhesionLevel::Dry),
            );
        let mut e = ForceEstimate::signal(EstimateFlags::empty(), k, k as f64 * 1e-3, 1);
        e.health = EstimateHealth::CREEPAGE_UNMEASURED.bits();
        e.speed = 30.0;
        e.position = 100.0 + 30.0 * e.t;
        e.position_sd = 1.0;
        e.route_checksum = route_checksum;
        let l = &mut e.longitudinal;
        l.force = [f; N_WHEELSETS];
        l.force_sd = [150.0; N_WHEELSETS];
        l.creepage = [-1e-3; N_WHEELSETS];
        l.creepage_sd = [8e-5; N_WHEELSETS];
        l.axle_health = [0; N_WHEELSETS];
        e
    }

    #[test]
    fn on_a_route_a_flagged_axle_and_another_routes_estimates_are_unknown_and_counted() {
        let route = Route::preset("demo").unwrap();
        let checksum = u64::from(route.checksum());
        let mut m = Monitor::on_route(
            &VehicleParams::ward2011(),
            1000.0,
            MonitorSettings::shipped(),
            route,
            CreepLaw::Polach2005,
        );
        let mut judged = Vec::new();
        for k in 0..1800 {
            let mut e = braking(k, if k < 1000 { checksum } else { 0xbad });
            if (500..1000).contains(&k) {
                e.longitudinal.axle_health[2] = AxleHealth::TACHOMETER_FAILED.bits();
            }
            let step = m.push_estimate(&e);
            assert!(step.alert.is_none(), "{step:?}");
            judged.extend(step.judgement.map(|j| (k, j)));
        }
        use AdhesionLevel::{Dry, Unknown};
        let levels = |k: u64| {
            let (_, j) = judged.iter().find(|(at, _)| *at >= k).unwrap();
            j.wheelsets.map(|w| (w.level, w.reason))
        };
        let dry = (Dry, UnknownReason::None);
        let flagged = (Unknown, UnknownReason::Flagged);
        // Braking on dry rail: every wheelset dry (polach2005 separates dry from wet).
        assert_eq!(levels(300), [dry; 4]);
        // A failed tachometer on RF: that wheelset alone is unknown.
        assert_eq!(levels(800), [dry, dry, flagged, dry]);
        // Estimates made with another route: every wheelset unknown, counted.
        assert_eq!(levels(1500), [flagged; 4]);
        let c = m.counts();
        assert_eq!(c.other_route, 800);
        assert_eq!(c.windows as usize, judged.len());
        assert!(c.wheelsets_flagged >= 4 * 3 + 2, "{c:?}");
        assert!(c.wheelsets_judged > 0);
        assert_eq!(c.conflicts, 0);
    }
}
