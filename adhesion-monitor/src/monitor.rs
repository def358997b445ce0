//! The monitor: smoother, classifier and alert logic in one, fed one estimate at a time; and
//! the mapping from an estimates-file row to its estimate.

use estimator::estimate::health::CREEPAGE_UNMEASURED;
use estimator::estimate::{Counters, Estimate};
use estimator::smoother::{FixedLagSmoother, SmootherError};
use estimator::{FilterDesign, Tuning};
use vehicle_model::body::{N_MECH, Wheelset, mechanical_state_names};
use vehicle_model::{NoiseSigmas, SensorSet, VehicleParams};

use crate::alerts::{AlertConfig, AlertEvent, AlertLogic};
use crate::classifier::{
    AdhesionClassifier, ClassifierConfig, EstimateInput, NOT_SMOOTHED, WindowDecision,
};

/// The shipped smoothing lag (frames, 15 ms at 1 kHz): the smoothed force error is then
/// 49 N rms against the filter's 105 N (README, "The estimator").
pub const SMOOTHING_LAG_FRAMES: usize = 15;

/// Smoother (optional), classifier and alert state machine.
pub struct Monitor {
    smoother: Option<FixedLagSmoother>,
    classifier: AdhesionClassifier,
    alerts: AlertLogic,
    /// Smoothed and not smoothed, counted here; `off_gain` is the smoother's own count.
    counts: SmoothingCounts,
}

/// What the smoother did with the estimates pushed so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SmoothingCounts {
    /// Estimates whose frame k − N came out smoothed and was classified.
    pub smoothed: u64,
    /// Estimates for which frame k − N came out unsmoothed (a start, a gap, a reset, a gain
    /// not yet steady, or estimates of another filter design), or the smoother's window was
    /// still filling: not classified.
    pub not_smoothed: u64,
    /// Frames whose correction the configured filter design cannot have made
    /// ([`FixedLagSmoother::off_gain_frames`]): a few after a start or a gap; nearly all
    /// when the estimator runs another design (tuning, parameters, rate).
    pub off_gain: u64,
}

/// The smoother of `lag` frames for the estimator's filter: the design is built as the
/// estimator builds it (parameters, tuning, sensor set, the default sensor noise, the frame
/// period `1/rate`), so the two must be given the same. `None` when `lag` is 0, and for the
/// inertial sensor set: its filter has no steady state to smooth from, and its creepage is
/// not judged anyway.
pub fn smoother_for(
    params: &VehicleParams,
    tuning: &Tuning,
    sensors: SensorSet,
    rate: f64,
    lag: usize,
) -> Result<Option<FixedLagSmoother>, SmootherError> {
    if lag == 0 || sensors == SensorSet::Inertial {
        return Ok(None);
    }
    let design = FilterDesign::new(params, tuning, sensors, &NoiseSigmas::default(), 1.0 / rate);
    FixedLagSmoother::new(&design, lag).map(Some)
}

impl Monitor {
    /// A monitor for estimates arriving at `rate` (Hz), classified as they come.
    pub fn new(
        params: &VehicleParams,
        classifier: ClassifierConfig,
        alerts: AlertConfig,
        rate: f64,
    ) -> Self {
        Monitor {
            smoother: None,
            classifier: AdhesionClassifier::new(params, classifier, rate),
            alerts: AlertLogic::new(alerts),
            counts: SmoothingCounts::default(),
        }
    }

    /// The same, with `smoother` in front of the classifier in
    /// [`push_estimate`](Self::push_estimate).
    pub fn with_smoother(mut self, smoother: Option<FixedLagSmoother>) -> Self {
        self.smoother = smoother;
        self
    }

    /// Take one estimate of the filter. Without a smoother it is classified as it is. With
    /// one of N frames, the classifier sees at frame k the smoothed force, moment and
    /// creepage of frame k − N, the first moment they are known, with frame k's seq, time,
    /// speed, position and health: decisions and alerts are stamped with the frame at which
    /// they were made, so their delays include the N frames. When frame k − N comes out
    /// unsmoothed, or not yet, the input is marked [`NOT_SMOOTHED`] and not used (it still
    /// moves the window on). An estimate whose creepage is not measured (inertial sensors)
    /// is not judged at all, and goes to the classifier as it is, uncounted.
    pub fn push_estimate(&mut self, e: &Estimate) -> (Option<WindowDecision>, Option<AlertEvent>) {
        let mut input = EstimateInput::from(e);
        let judged = e.health & CREEPAGE_UNMEASURED == 0;
        if let Some(smoother) = self.smoother.as_mut().filter(|_| judged) {
            match smoother.push(e) {
                Some(o) if o.smoothed => {
                    input.force = o.force;
                    input.moment = o.moment;
                    input.creepage = o.creepage;
                    self.counts.smoothed += 1;
                }
                _ => {
                    input.health |= NOT_SMOOTHED;
                    self.counts.not_smoothed += 1;
                }
            }
        }
        self.push(&input)
    }

    /// Take one input as it is (no smoothing): the window decision (every hop) and the alert
    /// event it caused.
    pub fn push(&mut self, e: &EstimateInput) -> (Option<WindowDecision>, Option<AlertEvent>) {
        match self.classifier.push(e) {
            Some(d) => {
                let ev = self.alerts.push(&d);
                (Some(d), ev)
            }
            None => (None, None),
        }
    }

    /// The classifier settings.
    pub fn classifier_config(&self) -> &ClassifierConfig {
        self.classifier.config()
    }

    /// What the smoother did so far (all zero without one).
    pub fn smoothing_counts(&self) -> SmoothingCounts {
        SmoothingCounts {
            off_gain: self
                .smoother
                .as_ref()
                .map_or(0, FixedLagSmoother::off_gain_frames),
            ..self.counts
        }
    }

    /// The smoother's lag (frames); 0 without one.
    pub fn smoothing_lag(&self) -> usize {
        self.smoother.as_ref().map_or(0, FixedLagSmoother::lag)
    }
}

/// Where the monitor's inputs are in an estimates file.
#[derive(Clone, Debug)]
pub struct EstimateColumns {
    t: usize,
    seq: usize,
    force: [usize; 4],
    moment: [usize; 4],
    creepage: [usize; 4],
    speed: Option<usize>,
    position: Option<usize>,
    health: Option<usize>,
    /// The 28 mechanical states, when the file has them all.
    states: Option<[usize; N_MECH]>,
}

impl EstimateColumns {
    /// Locate the columns; the error names the first missing one.
    pub fn from_header(columns: &[String]) -> Result<Self, String> {
        let find = |name: &str| columns.iter().position(|c| c == name);
        let need = |name: String| find(&name).ok_or_else(|| format!("missing column `{name}`"));
        let per = |prefix: &str| -> Result<[usize; 4], String> {
            let v: Vec<usize> = Wheelset::ALL
                .iter()
                .map(|w| need(format!("{prefix}_{}", w.name())))
                .collect::<Result<_, _>>()?;
            Ok([v[0], v[1], v[2], v[3]])
        };
        Ok(EstimateColumns {
            t: need("t".into())?,
            seq: need("seq".into())?,
            force: per("F")?,
            moment: per("M")?,
            creepage: per("xi_y")?,
            speed: find("speed"),
            position: find("position"),
            health: find("health"),
            states: mechanical_state_names()
                .iter()
                .map(|n| find(n))
                .collect::<Option<Vec<usize>>>()
                .map(|v| std::array::from_fn(|i| v[i])),
        })
    }

    /// The first mechanical-state column the file lacks (smoothing needs them all).
    pub fn missing_state(&self, columns: &[String]) -> Option<String> {
        self.states.is_none().then(|| {
            mechanical_state_names()
                .into_iter()
                .find(|n| !columns.contains(n))
                .unwrap_or_default()
        })
    }

    /// The estimate of one row (its standard deviations and counters are not read); the
    /// mechanical states are NaN when the file has none. `nominal_speed` (m/s) when the file
    /// has no speed.
    pub fn estimate(&self, row: &[f64], nominal_speed: f64) -> Estimate {
        let i = self.input(row, nominal_speed);
        Estimate {
            seq: i.seq,
            t: i.t,
            speed: i.speed,
            position: i.position,
            force: i.force,
            moment: i.moment,
            force_sd: [f64::NAN; 4],
            moment_sd: [f64::NAN; 4],
            creepage: i.creepage,
            states: self
                .states
                .map_or([f64::NAN; N_MECH], |c| c.map(|j| row[j])),
            health: i.health,
            counters: Counters::default(),
        }
    }

    /// The input of one row; `nominal_speed` (m/s) when the file has no speed.
    pub fn input(&self, row: &[f64], nominal_speed: f64) -> EstimateInput {
        EstimateInput {
            seq: row[self.seq] as u64,
            t: row[self.t],
            speed: self
                .speed
                .map(|i| row[i])
                .filter(|v| v.is_finite() && *v > 0.5)
                .unwrap_or(nominal_speed),
            position: self.position.map_or(f64::NAN, |i| row[i]),
            force: self.force.map(|i| row[i]),
            moment: self.moment.map(|i| row[i]),
            creepage: self.creepage.map(|i| row[i]),
            creepage_x: None,
            health: self.health.map_or(0, |i| row[i] as u32),
        }
    }
}
