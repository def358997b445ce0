//! The route targets of issue #22 on held-out seeds of `line`, each run simulated, estimated
//! and judged in process by the shipped libraries (`bench::route_run`, bit-identical to the
//! files and the shared-memory pipeline). The long suite holds them; the 200-minute
//! evaluation behind the figures is `cargo run --release -p lab --bin route_judgement`
//! (docs/monitor.md).

use adhesion_monitor::route_evaluation::{RouteEvaluation, RouteEvaluationConfig};
use rayon::prelude::*;
use vehicle_model::adhesion::AdhesionSchedule;
use vehicle_model::route_simulation::RouteRun;
use vehicle_model::*;

/// `line` run with `sensors` under `schedule` (None: the route's own), judged and evaluated.
fn evaluate_line(
    sensors: SensorSet,
    schedule: Option<AdhesionLevel>,
    seed: u64,
) -> RouteEvaluation {
    let route = Route::preset("line").unwrap();
    let simulated = match schedule {
        Some(level) => route
            .with_adhesion(AdhesionSchedule::constant(level))
            .unwrap(),
        None => route.clone(),
    };
    let run = RouteRun {
        seed,
        sensors,
        ..RouteRun::standard(simulated)
    };
    bench::route_run::run_route(&run, &route, route.creep_law(), 10, Default::default())
        .evaluate(RouteEvaluationConfig::default())
}

#[test]
#[ignore = "long suite: 80 minutes of `line` running"]
fn no_low_adhesion_alert_on_dry_or_wet_line_with_either_sensor_set() {
    let _run = tests::shared();
    let mut jobs = Vec::new();
    for sensors in [SensorSet::Onboard, SensorSet::FullStateOnboard] {
        for level in [AdhesionLevel::Dry, AdhesionLevel::Wet] {
            for seed in [2, 3] {
                jobs.push((sensors, level, seed));
            }
        }
    }
    let results: Vec<_> = jobs
        .par_iter()
        .map(|&(sensors, level, seed)| {
            (
                sensors,
                level,
                seed,
                evaluate_line(sensors, Some(level), seed),
            )
        })
        .collect();
    for (sensors, level, seed, e) in &results {
        let what = format!("{} on {} rail, seed {seed}", sensors.name(), level.name());
        assert!(e.duration_s > 590.0, "{what}: {} s", e.duration_s);
        assert_eq!(e.false_alerts, 0, "{what}");
        // Dry and wet under table1 are one pair: never a single level, never low.
        for row in e.confusion.values() {
            for reported in ["dry", "wet", "low", "very_low", "low_or_very_low"] {
                assert!(!row.contains_key(reported), "{what}: {:?}", e.confusion);
            }
        }
    }
}

#[test]
#[ignore = "long suite: 50 minutes of `line` running"]
fn the_braking_zones_low_patch_is_alerted_within_a_second_with_the_onboard_sensors() {
    let _run = tests::shared();
    let results: Vec<_> = [2u64, 3, 4, 5, 6]
        .par_iter()
        .map(|&seed| (seed, evaluate_line(SensorSet::Onboard, None, seed)))
        .collect();
    for (seed, e) in &results {
        assert_eq!(e.false_alerts, 0, "seed {seed}");
        assert_eq!(e.wrong_s, 0.0, "seed {seed}: {:?}", e.confusion);
        // The low patch before the 3600 m stop: braked onto, alerted within 1.0 s.
        let patch = e
            .sections
            .iter()
            .find(|s| s.level == "low")
            .expect("the low patch");
        let delay = patch.alert_delay_braked_s.expect("alerted");
        assert!(delay <= 1.0, "seed {seed}: {delay} s, {patch:?}");
        // The very-low patch lies on the 600 m curve, coasting: the onboard sensors do not
        // observe its creepage, and the judgement there is `unknown`, not a level.
        let curve = e
            .sections
            .iter()
            .find(|s| s.level == "very_low")
            .expect("the very-low patch");
        assert_eq!(curve.reported, "unknown", "seed {seed}: {curve:?}");
    }
}
