//! A route run through the product in process: the simulated vehicle's frames into the
//! estimator stage (as `estimator offline` builds it) and its records into the route monitor
//! (as `adhesion-monitor offline --route` builds it), with the truth the evaluation needs.
//! Bit-identical to the files route (the libraries are deterministic), without the CSV.

use adhesion_monitor::law_calibration::{CarriedRejection, CreepageOffset};
use adhesion_monitor::route_evaluation::{
    RouteEvaluation, RouteEvaluationConfig, RouteTruth, evaluate_route,
};
use adhesion_monitor::segment_summary::SegmentSummary;
use adhesion_monitor::{AlertEvent, Monitor, MonitorSettings, VehicleJudgement};
use estimator::calibration::RadiusRatio;
use estimator::stage::{EstimatorStage, StageSettings};
use vehicle_model::route_simulation::{RouteRun, RouteSimulation};
use vehicle_model::{CreepLaw, Route, SensorSet, VehicleParams};

/// What one run gave.
pub struct RouteRunResult {
    /// Every judgement window.
    pub judgements: Vec<VehicleJudgement>,
    /// Every alert event.
    pub alerts: Vec<AlertEvent>,
    /// Every segment summary, in the order made (the last ones at the end of the run).
    pub summaries: Vec<SegmentSummary>,
    /// The truth, every `truth_every`-th frame.
    pub truth: RouteTruth,
    /// The monitor's counts at the end.
    pub counts: adhesion_monitor::MonitorCounts,
    /// The judgement windows' length (s).
    pub window_s: f64,
    /// Each wheelset's position ahead of the body centre (m).
    pub wheelset_x: [f64; vehicle_model::N_WHEELSETS],
    /// Each axle's radius offset learnt against the creep law at the end, and the truth's,
    /// r0 / (r_w (1 + k)) − 1 (NaN without the onboard sensors' radar).
    pub law_offsets: [Option<CreepageOffset>; vehicle_model::N_WHEELSETS],
    /// The truth's offsets.
    pub true_offsets: [f64; vehicle_model::N_WHEELSETS],
    /// Each axle's radius calibrated by the estimator at the end.
    pub radii: [Option<RadiusRatio>; vehicle_model::N_WHEELSETS],
    /// The radius ratios the monitor's offsets were learnt beside, at the end.
    pub law_wheels: [f64; vehicle_model::N_WHEELSETS],
    /// The carried offsets the monitor dropped, and why.
    pub carried_rejected: [Option<CarriedRejection>; vehicle_model::N_WHEELSETS],
}

impl RouteRunResult {
    /// The calibration at the run's end, to carry into the vehicle's next run.
    pub fn calibration(&self) -> CarriedCalibration {
        CarriedCalibration {
            radii: self.radii,
            law_offsets: self.law_offsets,
            law_wheels: self.law_wheels,
        }
    }

    /// The run evaluated against its truth.
    pub fn evaluate(&self, config: RouteEvaluationConfig) -> RouteEvaluation {
        evaluate_route(
            &self.truth,
            &self.judgements,
            &self.alerts,
            self.window_s,
            self.wheelset_x,
            config,
        )
    }
}

/// The monitor's judgement settings of a run: the shipped ones by default, others for
/// experiments.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JudgementSettings {
    /// How the lateral and longitudinal evidence are fused.
    pub fusion: adhesion_monitor::judgement::FusionConfig,
    /// The longitudinal evidence.
    pub longitudinal: adhesion_monitor::longitudinal::LongitudinalConfig,
    /// The calibration carried from an earlier run of the vehicle (none by default).
    pub carried: CarriedCalibration,
}

/// What a run learnt of the vehicle's axles, carried into its next run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CarriedCalibration {
    /// The estimator's radii ([`estimator::calibration::RadiusCalibration::carry`]).
    pub radii: [Option<RadiusRatio>; vehicle_model::N_WHEELSETS],
    /// The monitor's offsets against the creep law
    /// ([`adhesion_monitor::law_calibration::LawCalibration::carry`]).
    pub law_offsets: [Option<CreepageOffset>; vehicle_model::N_WHEELSETS],
    /// The wheels' radius ratios they were learnt beside (NaN: none).
    pub law_wheels: [f64; vehicle_model::N_WHEELSETS],
}

impl Default for CarriedCalibration {
    /// Nothing carried.
    fn default() -> Self {
        CarriedCalibration {
            radii: [None; vehicle_model::N_WHEELSETS],
            law_offsets: [None; vehicle_model::N_WHEELSETS],
            law_wheels: [f64::NAN; vehicle_model::N_WHEELSETS],
        }
    }
}

/// The calibration `run` leaves at its end ([`RouteRunResult::calibration`]), to carry into the
/// same vehicle's next run ([`JudgementSettings::carried`]).
pub fn calibration_after(run: &RouteRun, installed: &Route, law: CreepLaw) -> CarriedCalibration {
    run_route(run, installed, law, 1000, JudgementSettings::default()).calibration()
}

/// Run `run` (its route with the schedule and creep law simulated) with the estimator and
/// monitor installed on `installed` (the route as the vehicle knows it: the preset), the
/// monitor's levels under `law`, judged with `settings`.
pub fn run_route(
    run: &RouteRun,
    installed: &Route,
    law: CreepLaw,
    truth_every: u64,
    settings: JudgementSettings,
) -> RouteRunResult {
    let params = VehicleParams::ward2011();
    let sim = RouteSimulation::new(&params, run).expect("a preset route runs");
    let r0 = params.geometry.rolling_radius;
    let true_offsets = match sim.sensor_errors() {
        Some(e) => sim
            .dynamics()
            .radius()
            .map(|r| r0 / (r * (1.0 + e.radar_scale)) - 1.0),
        None => [f64::NAN; vehicle_model::N_WHEELSETS],
    };
    let mut stage = EstimatorStage::new(StageSettings {
        route: Some(installed.clone()),
        ..StageSettings::shipped()
    })
    .with_carried_radii(&settings.carried.radii);
    let mut monitor = Monitor::on_route(
        &params,
        run.rate,
        MonitorSettings::shipped(),
        installed.clone(),
        law,
    )
    .with_fusion(settings.fusion)
    .with_longitudinal(settings.longitudinal)
    .with_carried_offsets(&settings.carried.law_offsets, &settings.carried.law_wheels);
    let mut out = RouteRunResult {
        judgements: Vec::new(),
        alerts: Vec::new(),
        summaries: Vec::new(),
        truth: RouteTruth::default(),
        counts: Default::default(),
        window_s: monitor.judgement_window_s().expect("a route is installed"),
        wheelset_x: monitor.wheelset_x(),
        law_offsets: [None; vehicle_model::N_WHEELSETS],
        true_offsets,
        radii: [None; vehicle_model::N_WHEELSETS],
        law_wheels: [f64::NAN; vehicle_model::N_WHEELSETS],
        carried_rejected: [None; vehicle_model::N_WHEELSETS],
    };
    let set: SensorSet = run.sensors;
    for s in sim {
        let rec = stage
            .estimate(&s.frame(), set)
            .expect("the shipped smoother");
        let step = monitor.push_estimate(&rec);
        out.judgements.extend(step.judgement);
        out.alerts.extend(step.alert);
        out.summaries.extend(step.summary);
        if s.seq.is_multiple_of(truth_every.max(1)) {
            let t = &mut out.truth;
            let l = s.truth.longitudinal.expect("a route run's truth");
            t.adhesion.t.push(s.t);
            t.adhesion.mu0.push(s.truth.adhesion.map(|p| p.mu0));
            t.adhesion.b.push(s.truth.adhesion.map(|p| p.b));
            t.position.push(s.position);
            t.speed.push(s.speed);
            t.fx.push(l.longitudinal_force);
        }
    }
    out.summaries.extend(monitor.finish_summaries());
    out.counts = monitor.counts();
    out.law_offsets = monitor.law_offsets();
    out.law_wheels = monitor.law_wheels();
    out.carried_rejected = monitor.carried_offsets_rejected();
    out.radii = vehicle_model::Wheelset::ALL.map(|w| stage.calibration().and_then(|c| c.ratio(w)));
    out
}
