//! The lab: research programs apart from the product (`cargo run --release -p lab --bin
//! NAME`). Each example's doc comment says what it measures; `docs/experiments/` reports the
//! figures with the commands. The product crates never depend on this one.
//!
//! - [`knobs`]: classifier settings read from environment variables, shared by `sweep` and
//!   `falsecheck`;
//! - [`baseline`], [`input_of`], [`LabMonitor`]: the settings and plumbing the experiments
//!   start from, kept here so that the product's types carry only shipped settings.

pub mod creepage_delay;
pub mod knobs;

/// The route preset (first argument, default `line`) and the comma-separated seeds (second,
/// default 2–6, the held-out ones) of a route experiment's command line.
pub fn route_and_seeds(args: &[String]) -> (vehicle_model::Route, Vec<u64>) {
    let route = args.get(1).map_or("line", String::as_str);
    let seeds = args
        .get(2)
        .map_or("2,3,4,5,6", String::as_str)
        .split(',')
        .map(|s| s.trim().parse().expect("seeds: comma-separated integers"))
        .collect();
    (
        vehicle_model::Route::preset(route).expect("a route preset"),
        seeds,
    )
}

pub use creepage_delay::CreepageDelay;

/// The `ward2011` vehicle on `route` with the onboard sensors and `seed`, as
/// [`vehicle_model::route_simulation::RouteRun::standard`] runs it, with the driver the
/// environment variable `DRIVER` names (`tracking`, the default, or `coasting`).
pub fn onboard_simulation(
    route: &vehicle_model::Route,
    seed: u64,
) -> vehicle_model::route_simulation::RouteSimulation {
    use vehicle_model::route_simulation::{RouteRun, RouteSimulation};
    let run = RouteRun {
        seed,
        sensors: vehicle_model::SensorSet::Onboard,
        driver: env_driver(),
        ..RouteRun::standard(route.clone())
    };
    RouteSimulation::new(&vehicle_model::VehicleParams::ward2011(), &run)
        .expect("a preset route runs")
}

/// The driver the environment variable `DRIVER` names (`tracking`, the default, or
/// `coasting`).
pub fn env_driver() -> vehicle_model::route_simulation::DriverStyle {
    use vehicle_model::route_simulation::DriverStyle;
    std::env::var("DRIVER")
        .map_or(Ok(DriverStyle::Tracking), |d| DriverStyle::from_name(&d))
        .expect("DRIVER: tracking or coasting")
}

/// `route` under the creep law the environment variable `CREEP_LAW` names (MODEL.md §12),
/// else as it is.
pub fn route_with_env_creep_law(route: vehicle_model::Route) -> vehicle_model::Route {
    match std::env::var("CREEP_LAW") {
        Ok(law) => route
            .with_creep_law(vehicle_model::CreepLaw::from_name(&law).expect("a creep law preset"))
            .expect("the route takes it"),
        Err(_) => route,
    }
}

/// The route and seeds of the command line with the environment's `CREEP_LAW` and
/// `SCHEDULE`, and the four levels' Polach parameters under its creep law.
pub fn env_route_and_levels(
    args: &[String],
) -> (
    vehicle_model::Route,
    Vec<u64>,
    [vehicle_model::PolachParams; 4],
) {
    let (route, seeds) = route_and_seeds(args);
    let route = route_with_env_schedule(route_with_env_creep_law(route));
    let law = route.creep_law();
    let levels = vehicle_model::AdhesionLevel::ALL.map(|l| law.params(l));
    (route, seeds, levels)
}

/// `route` with the constant adhesion level the environment variable `SCHEDULE` names
/// (`dry`, `wet`, `low`, `very_low`), else its own schedule.
pub fn route_with_env_schedule(route: vehicle_model::Route) -> vehicle_model::Route {
    match std::env::var("SCHEDULE") {
        Ok(level) => route
            .with_adhesion(vehicle_model::adhesion::AdhesionSchedule::constant(
                vehicle_model::AdhesionLevel::from_name(&level).expect("SCHEDULE: a level"),
            ))
            .expect("a constant schedule"),
        Err(_) => route,
    }
}

/// Each axle's true rolling radius in the radar's units, r_w (1 + k) (m): what the radius
/// calibration learns.
pub fn radius_in_radar_units(
    sim: &vehicle_model::route_simulation::RouteSimulation,
) -> [f64; vehicle_model::N_WHEELSETS] {
    let scale = 1.0
        + sim
            .sensor_errors()
            .expect("the onboard sensors")
            .radar_scale;
    sim.dynamics().radius().map(|r| r * scale)
}

/// The number in the environment variable `name`, `None` when it is unset; panics naming the
/// variable when it is set but not a number (an experiment's setting mistyped).
pub fn env_option(name: &str) -> Option<f64> {
    std::env::var(name).ok().map(|v| {
        v.parse()
            .unwrap_or_else(|_| panic!("{name}: a number, not {v:?}"))
    })
}

/// The number in the environment variable `name`, else `default`.
pub fn env_number(name: &str, default: f64) -> f64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

use adhesion_monitor::{
    AdhesionClassifier, AlertConfig, AlertEvent, AlertLogic, ClassifierConfig, EstimateInput,
    WindowDecision,
};
use estimator::Estimate;
use shm_types::ForceEstimate;
use vehicle_model::VehicleParams;

/// The exploration baseline the sweeps start from: the settings for the filter's own
/// estimates without the flange rule (the shipped monitor before it was found), so that the
/// experiments' figures reproduce.
pub fn baseline() -> ClassifierConfig {
    ClassifierConfig {
        skip_force_along_creepage: false,
        ..ClassifierConfig::unsmoothed()
    }
}

/// The classifier's input from one of the filter's own estimates (no smoothing).
pub fn input_of(e: &Estimate) -> EstimateInput {
    EstimateInput {
        seq: e.seq,
        t: e.t,
        speed: e.speed,
        position: e.position,
        force: e.force,
        moment: e.moment,
        creepage: e.creepage,
        creepage_x: None,
        health: e.health,
        not_smoothed: false,
    }
}

/// The monitor with any classifier and alert settings: the product's
/// [`adhesion_monitor::Monitor`] chooses them by smoothing lag, an experiment sets them.
pub struct LabMonitor {
    classifier: AdhesionClassifier,
    alerts: AlertLogic,
    delay: CreepageDelay,
}

impl LabMonitor {
    /// A monitor at `rate` (Hz).
    pub fn new(
        params: &VehicleParams,
        classifier: ClassifierConfig,
        alerts: AlertConfig,
        rate: f64,
    ) -> Self {
        LabMonitor {
            classifier: AdhesionClassifier::new(params, classifier, rate),
            alerts: AlertLogic::new(alerts),
            delay: CreepageDelay::new(0),
        }
    }

    /// Pair each force with the creepage `samples` inputs earlier ([`CreepageDelay`]).
    pub fn with_force_lag(mut self, samples: usize) -> Self {
        self.delay = CreepageDelay::new(samples);
        self
    }

    /// Take one input.
    pub fn push(&mut self, e: &EstimateInput) -> (Option<WindowDecision>, Option<AlertEvent>) {
        let e = self.delay.push(e);
        match self.classifier.push(&e) {
            Some(d) => {
                let ev = self.alerts.push(&d);
                (Some(d), ev)
            }
            None => (None, None),
        }
    }

    /// Take one record of the estimator, as the product's monitor does
    /// ([`EstimateInput::from_record`]).
    pub fn push_record(
        &mut self,
        e: &ForceEstimate,
    ) -> (Option<WindowDecision>, Option<AlertEvent>) {
        self.push(&EstimateInput::from_record(e))
    }
}

/// The estimator's radius calibration and longitudinal estimation (onboard channels) over a
/// route run, frame by frame, as the estimator's stage runs them, with the truth's gradient.
pub struct OnboardEstimation {
    /// Each axle's radius from free rolling.
    pub calibration: estimator::calibration::RadiusCalibration,
    /// F_x and ξ̄_x per axle.
    pub longitudinal: estimator::longitudinal::LongitudinalEstimator,
}

impl OnboardEstimation {
    /// With the default settings for the vehicle `params`.
    pub fn new(params: &vehicle_model::VehicleParams) -> Self {
        OnboardEstimation {
            calibration: estimator::calibration::RadiusCalibration::new(
                estimator::calibration::CalibrationSettings::default(),
            ),
            longitudinal: estimator::longitudinal::LongitudinalEstimator::new(
                params,
                estimator::longitudinal::LongitudinalSettings::default(),
            ),
        }
    }

    /// One sample of a route run: its frame, the radii used, and each axle's estimate;
    /// `None` without the longitudinal truth (not a route run).
    pub fn step(
        &mut self,
        s: &vehicle_model::simulation::Sample,
    ) -> Option<(
        vehicle_model::sensors::Frame,
        [Option<estimator::calibration::RadiusRatio>; vehicle_model::N_WHEELSETS],
        [estimator::longitudinal::AxleEstimate; vehicle_model::N_WHEELSETS],
    )> {
        let frame = s.frame();
        self.calibration.update(&frame);
        let q = vehicle_model::Wheelset::ALL.map(|w| self.calibration.ratio(w));
        let lt = s.truth.longitudinal.as_ref()?;
        let out = self.longitudinal.update(&frame, &q, Some(lt.gradient));
        Some((frame, q, out))
    }
}

/// What the monitor's longitudinal evidence takes of sample `s` and its estimates `out` on
/// `route`: the curvature within 15 m of the position (the vehicle's half length and a few
/// metres of position error), healthy, without radius ratios on the wire.
pub fn longitudinal_sample(
    route: &vehicle_model::Route,
    s: &vehicle_model::simulation::Sample,
    out: &[estimator::longitudinal::AxleEstimate; vehicle_model::N_WHEELSETS],
    longitudinal: &estimator::longitudinal::LongitudinalEstimator,
) -> adhesion_monitor::longitudinal::LongitudinalSample {
    use vehicle_model::N_WHEELSETS;
    adhesion_monitor::longitudinal::LongitudinalSample {
        t: s.t,
        speed: s.speed,
        curvature: adhesion_monitor::longitudinal::curvature_under(route, s.position, 15.0),
        force: out.map(|a| a.force),
        force_sd: out.map(|a| a.force_sd),
        creepage: out.map(|a| a.creepage),
        creepage_sd: out.map(|a| a.creepage_sd),
        bogie_force_sd: longitudinal.bogie_force_sd(),
        axle_health: out.map(|a| a.health),
        health: shm_types::EstimateHealth::empty(),
        radius_ratio: [f64::NAN; N_WHEELSETS],
        radius_calibrated: [false; N_WHEELSETS],
        curving: [None; N_WHEELSETS],
    }
}
