//! The monitor: classifier and alert logic fed one estimate at a time, as the estimator
//! publishes it. Each estimate of frame k carries the smoothed estimate of frame k − lag
//! beside the filter's own; the monitor classifies the smoothed one, with the settings for
//! that lag, and the filter's own when the estimator smooths nothing (lag 0, or inertial
//! sensors). It never rebuilds the estimator's filter: what the estimator did travels with
//! every estimate.

use shm_types::{EstimateHealth, ForceEstimate};
use vehicle_model::VehicleParams;
use vehicle_model::body::{N_WHEELSETS, Wheelset, body_x};

use crate::alerts::{AlertConfig, AlertEvent, AlertLogic};
use crate::classifier::{AdhesionClassifier, ClassifierConfig, EstimateInput, WindowDecision};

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
}

impl Monitor {
    /// A monitor for estimates arriving at `rate` (Hz).
    pub fn new(params: &VehicleParams, rate: f64, settings: MonitorSettings) -> Self {
        let g = &params.geometry;
        Monitor {
            params: params.clone(),
            rate,
            settings,
            chain: None,
            counts: MonitorCounts::default(),
            wheelset_x: Wheelset::ALL
                .map(|w| body_x(w.body(), g.bogie_semi_spacing, g.semi_wheelbase)),
        }
    }

    /// Take one record of the estimator: the window decision (every hop) and the alert event
    /// it caused. The classifier sees [`EstimateInput::from_record`]: at frame k the smoothed
    /// estimate of frame k − lag, the first moment it is known, stamped with frame k, so
    /// decisions and alerts carry the frame at which they were made and their delays include
    /// the lag. An input marked not smoothed is not used (it still moves the window on).
    pub fn push_estimate(
        &mut self,
        e: &ForceEstimate,
    ) -> (Option<WindowDecision>, Option<AlertEvent>) {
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
        let (params, rate, settings) = (&self.params, self.rate, &self.settings);
        let chain = self.chain.get_or_insert_with(|| Chain {
            lag,
            classifier: AdhesionClassifier::new(
                params,
                ClassifierConfig::for_smoothing_lag(lag),
                rate,
            ),
            alerts: AlertLogic::new(settings.alert_config(lag)),
        });
        let Some(d) = chain.classifier.push(&input) else {
            return (None, None);
        };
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

    /// What happened to the estimates so far.
    pub fn counts(&self) -> MonitorCounts {
        self.counts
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
