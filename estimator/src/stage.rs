//! The estimator's work per frame, the same offline and in the pipeline: the filter for the
//! frame's sensor set (built on the first frame of a set), the fixed-lag smoother behind it,
//! and the wire record of both. Pure: time stamps are the caller's.

use shm_types::{AxleHealth, ForceEstimate};
use vehicle_model::quasi_static::CurvingInput;
use vehicle_model::sensors::Frame;
use vehicle_model::{NoiseSigmas, Route, SensorSet, VehicleParams, Wheelset};

use crate::calibration::{CalibrationSettings, RadiusCalibration, RadiusRatio};
use crate::estimate::{Estimate, EstimateHealth};
use crate::longitudinal::{LongitudinalEstimator, LongitudinalSettings};
use crate::route_input::RouteInputs;
use crate::smoother::{FixedLagSmoother, SmootherError};
use crate::wear::{WheelsetWear, wear_number};
use crate::wire::{Smoothing, to_wire};
use crate::{FilterDesign, KalmanFilter, Tuning};
use vehicle_model::contact::{ContactModel, WheelsetMotion};

/// The shipped smoothing lag (frames, 15 ms at 1 kHz): the smoothed force error is then
/// 49 N rms against the filter's 105 N (docs/estimator.md).
pub const SMOOTHING_LAG_FRAMES: usize = 15;

/// What the stage is built from.
#[derive(Clone, Debug)]
pub struct StageSettings {
    /// The filter model's vehicle parameters.
    pub params: VehicleParams,
    /// The tuning; `None`: [`Tuning::for_sensors`] of each frame's sensor set.
    pub tuning: Option<Tuning>,
    /// Nominal frame period (s), for the discretisation.
    pub frame_period_s: f64,
    /// Smoother lag (frames); 0: no smoothing.
    pub smoothing_lag: usize,
    /// The installed route: its curvature and cant under the vehicle's own position enter
    /// the filter as known inputs ([`crate::route_input`]); `None`: tangent track.
    pub route: Option<Route>,
}

impl StageSettings {
    /// The shipped settings: the `ward2011` vehicle, tuning by sensor set, 1 kHz, a 15-frame
    /// smoother.
    pub fn shipped() -> Self {
        StageSettings {
            params: VehicleParams::ward2011(),
            tuning: None,
            frame_period_s: 1e-3,
            smoothing_lag: SMOOTHING_LAG_FRAMES,
            route: None,
        }
    }
}

/// The smoother of `lag` frames behind a filter of `design`; `None` when `lag` is 0, and for
/// the inertial sensor sets (inertial, onboard): their filter has no steady state to smooth
/// from, and their creepage is not judged anyway.
pub fn smoother_for(
    design: &FilterDesign,
    lag: usize,
) -> Result<Option<FixedLagSmoother>, SmootherError> {
    if lag == 0 || design.sensors.is_inertial() {
        return Ok(None);
    }
    FixedLagSmoother::new(design, lag).map(Some)
}

/// The record of one filter estimate: the estimate and what the smoother (if any) makes of
/// it, on the wire.
pub fn record(smoother: Option<&mut FixedLagSmoother>, e: &Estimate) -> ForceEstimate {
    record_on(smoother, e, None)
}

/// [`record`] of an estimate made on a route with the known `input`.
pub fn record_on(
    smoother: Option<&mut FixedLagSmoother>,
    e: &Estimate,
    input: Option<&CurvingInput>,
) -> ForceEstimate {
    let smoothing = match smoother {
        None => Smoothing::Off,
        Some(s) => match s.push_on(e, input) {
            None => Smoothing::Filling { lag: s.lag() },
            Some(estimate) => Smoothing::Output {
                lag: s.lag(),
                estimate,
            },
        },
    };
    to_wire(e, &smoothing)
}

/// The records the estimator would publish for a run of the filter's estimates of `design`,
/// smoothed over `lag` frames ([`smoother_for`]): one per estimate, as [`EstimatorStage`]
/// makes them frame by frame.
pub fn records(
    design: &FilterDesign,
    estimates: &[Estimate],
    lag: usize,
) -> Result<Vec<ForceEstimate>, SmootherError> {
    let mut smoother = smoother_for(design, lag)?;
    Ok(estimates
        .iter()
        .map(|e| record(smoother.as_mut(), e))
        .collect())
}

/// A frame with the longitudinal channels `offset` channels after the onboard set's
/// ([`SensorSet::longitudinal_offset`]: full-state-onboard) in the onboard set's layout, for
/// the longitudinal estimation: those channels moved back, and the body's gyro reading made
/// from its yaw rate relative to the track and the route's `curvature` there (1/m; the
/// calibration's straight-track gate; left invalid without a route).
fn onboard_view(frame: &Frame, offset: usize, curvature: Option<f64>) -> Frame {
    let mut view = Frame {
        values: [0.0; vehicle_model::sensors::MAX_CHANNELS],
        valid: 0,
        ..*frame
    };
    let first = vehicle_model::onboard::omega_channel(Wheelset::FF);
    for c in first..vehicle_model::onboard::N_ONBOARD_CHANNELS {
        view.values[c] = frame.values[c + offset];
        if frame.is_valid(c + offset) {
            view.valid |= 1 << c;
        }
    }
    let gyro = vehicle_model::sensors::gyro_channel(vehicle_model::Body::V);
    let yaw_rate = frame.channel(vehicle_model::Body::V.state_psidot());
    if let (Some(r), Some(k)) = (yaw_rate, curvature) {
        view.values[gyro] = r + frame.speed * k;
        view.valid |= 1 << gyro;
    }
    view
}

/// The filter and smoother for the current sensor set.
struct Chain {
    sensors: SensorSet,
    filter: KalmanFilter,
    smoother: Option<FixedLagSmoother>,
}

/// Filter, smoother and wire record, frame by frame.
pub struct EstimatorStage {
    settings: StageSettings,
    chain: Option<Chain>,
    off_gain_before: u64,
    route: Option<RouteInputs>,
    off_route_frames: u64,
    /// The onboard set's radius calibration, from its first frame on.
    calibration: Option<RadiusCalibration>,
    /// The onboard set's longitudinal estimation, from its first frame on.
    longitudinal: Option<LongitudinalEstimator>,
    /// The contact's kinematic constants, for Tγ.
    contact: Option<ContactModel>,
}

impl EstimatorStage {
    /// A stage that builds its filter on the first frame.
    pub fn new(settings: StageSettings) -> Self {
        let route = settings
            .route
            .clone()
            .map(|r| RouteInputs::new(r, &settings.params));
        EstimatorStage {
            settings,
            chain: None,
            off_gain_before: 0,
            route,
            off_route_frames: 0,
            calibration: None,
            longitudinal: None,
            contact: None,
        }
    }

    /// The stage with each axle's radius carried from an earlier run of this vehicle
    /// ([`RadiusCalibration::ratio`] at its end, or a calibration file): the onboard set's
    /// creepage from the first frame instead of after a minute of free rolling
    /// ([`RadiusCalibration::carry`]). Call it before the first frame.
    pub fn with_carried_radii(
        mut self,
        radii: &[Option<RadiusRatio>; vehicle_model::N_WHEELSETS],
    ) -> Self {
        let calibration = self
            .calibration
            .get_or_insert_with(|| RadiusCalibration::new(CalibrationSettings::default()));
        for w in Wheelset::ALL {
            if let Some(q) = radii[w.index()] {
                calibration.carry(w, q.radius, q.sd);
            }
        }
        self
    }

    /// The filter design for `sensors` under these settings.
    pub fn design(&self, sensors: SensorSet) -> FilterDesign {
        let tuning = self
            .settings
            .tuning
            .clone()
            .unwrap_or_else(|| Tuning::for_sensors(sensors));
        FilterDesign::new(
            &self.settings.params,
            &tuning,
            sensors,
            &NoiseSigmas::default(),
            self.settings.frame_period_s,
        )
    }

    /// Estimate one frame of `sensors`: the filter's estimate of it and the smoother's of
    /// frame k − lag, as the wire record (time stamps, flags and epoch 0). A frame of another
    /// sensor set than the last rebuilds filter and smoother.
    pub fn estimate(
        &mut self,
        frame: &Frame,
        sensors: SensorSet,
    ) -> Result<ForceEstimate, SmootherError> {
        if self.chain.as_ref().is_none_or(|c| c.sensors != sensors) {
            self.off_gain_before = self.off_gain_frames();
            let design = self.design(sensors);
            self.chain = Some(Chain {
                sensors,
                filter: KalmanFilter::new(&design),
                smoother: smoother_for(&design, self.settings.smoothing_lag)?,
            });
        }
        let Some(chain) = self.chain.as_mut() else {
            unreachable!("built above")
        };
        // No route: None. A route: where the frame was taken and the inputs there, None when
        // off it.
        let states = chain.filter.state_si();
        let located = self.route.as_mut().map(|r| {
            r.locate(frame, sensors)
                .map(|at| (at, r.input(&at, &states)))
        });
        let known = located.as_ref().and_then(|l| l.as_ref().map(|(_, u)| u));
        let mut e = chain.filter.step_on(frame, known);
        if matches!(located, Some(None)) {
            e.health |= EstimateHealth::OFF_ROUTE;
            self.off_route_frames += 1;
        }
        if let Some(Some((at, _))) = &located {
            e.position = at.position;
        }
        let mut rec = record_on(chain.smoother.as_mut(), &e, known);
        if let Some(r) = &self.route {
            rec.route_checksum = u64::from(r.route().checksum());
        }
        if let Some(Some((at, _))) = &located {
            rec.position_sd = at.position_sd;
        }
        if let Some(offset) = sensors.longitudinal_offset() {
            let at = located.as_ref().and_then(|l| l.as_ref().map(|(at, _)| *at));
            let gradient = at.map(|at| at.gradient);
            if offset == 0 {
                self.estimate_longitudinal(frame, gradient, &mut rec);
            } else {
                let curvature = match (&self.route, at) {
                    (Some(r), Some(at)) => Some(r.route().alignment_at(at.distance).curvature),
                    _ => None,
                };
                let view = onboard_view(frame, offset, curvature);
                self.estimate_longitudinal(&view, gradient, &mut rec);
            }
            if !sensors.is_inertial() {
                self.estimate_wear(at.map(|at| at.distance), &mut rec);
            }
        }
        Ok(rec)
    }

    /// The longitudinal estimate of `frame` (in the onboard layout) into `rec`: each axle's radius
    /// calibration, then F_x and ξ̄_x ([`crate::longitudinal`]) with the route's `gradient`
    /// under the vehicle when known. Tγ stays NaN: the onboard set does not observe the
    /// lateral creepage.
    fn estimate_longitudinal(
        &mut self,
        frame: &Frame,
        gradient: Option<f64>,
        rec: &mut ForceEstimate,
    ) {
        let params = &self.settings.params;
        let calibration = self
            .calibration
            .get_or_insert_with(|| RadiusCalibration::new(CalibrationSettings::default()));
        calibration.update(frame);
        let ratios = Wheelset::ALL.map(|w| calibration.ratio(w));
        let longitudinal = self.longitudinal.get_or_insert_with(|| {
            LongitudinalEstimator::new(
                params,
                LongitudinalSettings {
                    frame_period_s: self.settings.frame_period_s,
                    ..LongitudinalSettings::default()
                },
            )
        });
        let axles = longitudinal.update(frame, &ratios, gradient);
        let r0 = params.geometry.rolling_radius;
        let l = &mut rec.longitudinal;
        for w in Wheelset::ALL {
            let i = w.index();
            if let Some(q) = ratios[i] {
                l.radius_ratio[i] = q.radius / r0;
                if q.is_calibrated() {
                    l.calibrated |= 1 << i;
                }
            }
            let a = &axles[i];
            l.force[i] = a.force;
            l.force_sd[i] = a.force_sd;
            l.creepage[i] = a.creepage;
            l.creepage_sd[i] = a.creepage_sd;
            let mut health = a.health;
            if calibration.carried_unchecked(w) {
                health |= AxleHealth::RADIUS_CARRIED;
            }
            l.axle_health[i] = health.bits();
        }
        l.bogie_force_sd = longitudinal.bogie_force_sd();
        l.speed_scale = longitudinal.speed_scale().map_or(f64::NAN, |s| s.scale);
        rec.health &= !EstimateHealth::LONGITUDINAL_UNOBSERVED.bits();
    }

    /// Tγ of each wheelset ([`crate::wear`]) into `rec`, from its lateral and longitudinal
    /// estimates, for a set that measures the lateral creepage (full-state-onboard), with the
    /// route's curvature under each wheelset at the body centre's `distance` (tangent track
    /// without one). NaN where ξ̄_x is (an axle not calibrated).
    fn estimate_wear(&mut self, distance: Option<f64>, rec: &mut ForceEstimate) {
        let params = &self.settings.params;
        let contact = self
            .contact
            .get_or_insert_with(|| ContactModel::new(params));
        let route = self.route.as_ref().map(RouteInputs::route);
        // The wheelsets lie a few metres apart, almost always on one piece of the route.
        let mut piece = usize::MAX;
        for w in Wheelset::ALL {
            let i = w.index();
            let curvature = match (route, distance) {
                (Some(r), Some(d)) => {
                    r.alignment_near(d + params.body_x(w.body()), &mut piece)
                        .curvature
                }
                _ => 0.0,
            };
            rec.longitudinal.wear_number[i] = wear_number(
                contact,
                &WheelsetWear {
                    motion: WheelsetMotion::of_state(&rec.states, w),
                    speed: rec.speed,
                    curvature,
                    force: rec.force[i],
                    moment: rec.moment[i],
                    longitudinal_force: rec.longitudinal.force[i],
                    // Not at a nominal radius: Tγ needs the true creepage.
                    mean_creepage: if rec
                        .longitudinal
                        .axle_health(i)
                        .contains(AxleHealth::NOT_CALIBRATED)
                    {
                        f64::NAN
                    } else {
                        rec.longitudinal.creepage[i]
                    },
                },
            );
        }
        rec.health &= !EstimateHealth::WEAR_NUMBER_UNOBSERVED.bits();
    }

    /// The onboard set's longitudinal estimation so far (`None` before an onboard frame).
    pub fn longitudinal(&self) -> Option<&LongitudinalEstimator> {
        self.longitudinal.as_ref()
    }

    /// The onboard set's radius calibration so far (`None` before an onboard frame).
    pub fn calibration(&self) -> Option<&RadiusCalibration> {
        self.calibration.as_ref()
    }

    /// Frames whose position was missing or off the installed route (flagged
    /// [`EstimateHealth::OFF_ROUTE`]).
    pub fn off_route_frames(&self) -> u64 {
        self.off_route_frames
    }

    /// Frames whose correction this stage's smoother found off its design's steady gain
    /// ([`FixedLagSmoother::off_gain_frames`]), over every sensor set seen.
    pub fn off_gain_frames(&self) -> u64 {
        self.off_gain_before
            + self
                .chain
                .as_ref()
                .and_then(|c| c.smoother.as_ref())
                .map_or(0, FixedLagSmoother::off_gain_frames)
    }

    /// The settings.
    pub fn settings(&self) -> &StageSettings {
        &self.settings
    }
}
