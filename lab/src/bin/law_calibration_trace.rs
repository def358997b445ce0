//! Trace (issue #22): the windows in which the product's longitudinal evidence judges an axle
//! a level or pair not holding the schedule's constant level (`SCHEDULE`, default dry), with
//! the axle's mean force, the law offsets then and their σ (`TRACE_T`: every window within
//! 2 s of it). `CREEP_LAW=table1 SCHEDULE=dry
//! cargo run --release -p lab --bin law_calibration_trace -- line 5`.

use adhesion_monitor::law_calibration::describe;
use adhesion_monitor::longitudinal::{
    LongitudinalConfig, LongitudinalEvidence, LongitudinalSample, Verdict, curvature_under,
};
use estimator::stage::{EstimatorStage, StageSettings};
use vehicle_model::adhesion::AdhesionSchedule;
use vehicle_model::polach::AdhesionLevel;
use vehicle_model::route_simulation::{RouteRun, RouteSimulation};
use vehicle_model::*;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (route, seeds) = lab::route_and_seeds(&args);
    let route = lab::route_with_env_creep_law(route);
    let level = AdhesionLevel::from_name(&std::env::var("SCHEDULE").unwrap_or("dry".into()))
        .expect("a level");
    let params = VehicleParams::ward2011();
    // TRACE_T: every window within 2 s of this time, right or wrong.
    let trace_t = lab::env_number("TRACE_T", f64::NAN);
    for seed in seeds {
        let simulated = route
            .with_adhesion(AdhesionSchedule::constant(level))
            .unwrap();
        let run = RouteRun {
            seed,
            sensors: SensorSet::Onboard,
            driver: lab::env_driver(),
            ..RouteRun::standard(simulated)
        };
        let sim = RouteSimulation::new(&params, &run).unwrap();
        let mut stage = EstimatorStage::new(StageSettings {
            route: Some(route.clone()),
            ..StageSettings::shipped()
        });
        let mut evidence =
            LongitudinalEvidence::new(&params, route.creep_law(), LongitudinalConfig::default());
        let mut force = [0.0; N_WHEELSETS];
        let mut n = 0.0;
        for s in sim {
            let rec = stage.estimate(&s.frame(), SensorSet::Onboard).unwrap();
            let curvature = if rec.position.is_finite() {
                curvature_under(&route, rec.position, 15.0 + 3.0 * rec.position_sd.max(0.0))
            } else {
                f64::NAN
            };
            let sample = LongitudinalSample::from_record(&rec, curvature);
            for (f, x) in force.iter_mut().zip(sample.force) {
                *f += x;
            }
            n += 1.0;
            if let Some(j) = evidence.push(&sample) {
                for (i, a) in j.iter().enumerate() {
                    let wrong = matches!(a.verdict, Verdict::Level(_) | Verdict::Pair(_))
                        && !a.verdict.holds(level);
                    if wrong || (s.t - trace_t).abs() <= 2.0 {
                        println!(
                            "seed {seed} t {:.1} {} {} (confidence {:.3}) mean F_x {:.0} N, speed {:.1}; offsets: {}",
                            s.t,
                            Wheelset::ALL[i].name(),
                            a.verdict.name(),
                            a.confidence,
                            force[i] / n,
                            sample.speed,
                            describe(&std::array::from_fn(|k| evidence.calibration().offset(k)))
                        );
                    }
                }
                force = [0.0; N_WHEELSETS];
                n = 0.0;
            }
        }
        println!(
            "seed {seed}: end offsets {}",
            describe(&std::array::from_fn(|k| evidence.calibration().offset(k)))
        );
    }
}
