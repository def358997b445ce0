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
        // Never low. Dry and wet under table1 are one curve below saturation, `dry_or_wet`;
        // a single level comes only where a motored axle's traction nears saturation, and
        // is rarely the wrong one (0.6 s of `wet` on dry rail in 50 minutes, seed 3).
        for row in e.confusion.values() {
            for reported in ["low", "very_low", "low_or_very_low", "wet_or_low"] {
                assert!(!row.contains_key(reported), "{what}: {:?}", e.confusion);
            }
        }
        assert!(e.wrong_s <= 1.0, "{what}: {:?}", e.confusion);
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

#[test]
#[ignore = "long suite: 20 minutes of `line` running"]
fn the_motored_axles_radius_is_learnt_against_the_creep_law_within_three_sd() {
    let _run = tests::shared();
    let route = Route::preset("line").unwrap();
    let jobs = [(CreepLaw::Table1, 3u64), (CreepLaw::Polach2005, 2)];
    let results: Vec<_> = jobs
        .par_iter()
        .map(|&(law, seed)| {
            let simulated = route.with_creep_law(law).unwrap();
            let run = RouteRun {
                seed,
                sensors: SensorSet::Onboard,
                ..RouteRun::standard(simulated)
            };
            let r = bench::route_run::run_route(&run, &route, law, 10, Default::default());
            (law, seed, r.law_offsets, r.true_offsets)
        })
        .collect();
    for (law, seed, learnt, truth) in &results {
        let what = format!("{} seed {seed}", law.name());
        // The trailer axles roll free and are the estimator's; the motored ones never do.
        assert!(
            learnt[0].is_none() && learnt[1].is_none(),
            "{what}: {learnt:?}"
        );
        for i in [2, 3] {
            let o = learnt[i].unwrap_or_else(|| panic!("{what}: axle {i} not learnt"));
            let error = o.offset - truth[i];
            assert!(
                error.abs() <= 3.0 * o.sd && o.sd < 1e-4 && o.windows > 300,
                "{what}: axle {i} {o:?} against {}",
                truth[i]
            );
        }
    }
}

/// `line` runs of `sensors` on constant `levels` under `polach2005`, seeds `seeds`, each
/// starting from what the same vehicle (its wheels and sensor errors) learnt on an earlier
/// dry run (seed + 1000), judged and evaluated.
fn evaluate_carried(
    sensors: SensorSet,
    levels: &[AdhesionLevel],
    seeds: &[u64],
) -> Vec<(AdhesionLevel, u64, RouteEvaluation)> {
    let route = Route::preset("line").unwrap();
    let law = CreepLaw::Polach2005;
    let on = |level: AdhesionLevel| {
        route
            .with_creep_law(law)
            .unwrap()
            .with_adhesion(AdhesionSchedule::constant(level))
            .unwrap()
    };
    let mut jobs = Vec::new();
    for &level in levels {
        for &seed in seeds {
            jobs.push((level, seed));
        }
    }
    jobs.par_iter()
        .map(|&(level, seed)| {
            let run = RouteRun {
                seed,
                sensors,
                ..RouteRun::standard(on(level))
            };
            let earlier = RouteRun {
                route: on(AdhesionLevel::Dry),
                seed: seed + 1000,
                vehicle: Some(seed),
                ..run.clone()
            };
            let settings = bench::route_run::JudgementSettings {
                carried: bench::route_run::calibration_after(&earlier, &route, law),
                ..Default::default()
            };
            let r = bench::route_run::run_route(&run, &route, law, 10, settings);
            (level, seed, r.evaluate(RouteEvaluationConfig::default()))
        })
        .collect()
}

/// Exactly right, of the braked and traction time above 5 m/s, per level (dry, wet) over
/// the runs; each run without a false alert and with at most 1 s of a wrong level.
fn exact_share(results: &[(AdhesionLevel, u64, RouteEvaluation)]) -> [f64; 2] {
    let mut exact = [[0.0; 2]; 2];
    for (level, seed, e) in results {
        let what = format!("{} rail, seed {seed}", level.name());
        assert_eq!(e.false_alerts, 0, "{what}");
        assert!(e.wrong_s <= 1.0, "{what}: {} wrong wheelset-s", e.wrong_s);
        let secs: f64 = e.confusion_excited[level.name()].values().sum();
        let k = usize::from(*level == AdhesionLevel::Wet);
        exact[k][0] += secs * e.exact_excited[level.name()];
        exact[k][1] += secs;
    }
    exact.map(|[right, all]| right / all)
}

#[test]
#[ignore = "long suite: 80 minutes of `line` running"]
fn with_the_calibration_carried_from_a_dry_run_dry_is_told_from_wet_on_90_percent_of_the_braked_time()
 {
    let _run = tests::shared();
    let results = evaluate_carried(
        SensorSet::Onboard,
        &[AdhesionLevel::Dry, AdhesionLevel::Wet],
        &[2, 3],
    );
    let [dry, wet] = exact_share(&results);
    // Measured: 92.4 % dry, 46.9 % wet (without the carried calibration 80.8 % and 37.3 %
    // over seeds 2–6).
    assert!(dry >= 0.90 && wet >= 0.40, "dry {dry}, wet {wet}");
}

#[test]
#[ignore = "long suite: 40 minutes of `line` running"]
fn with_the_full_state_set_wet_rail_in_curves_is_judged_wet_from_the_observed_curving_creepages() {
    // The full-state set measures each wheelset's y and ψ relative to the track, so a curve
    // sample is scored against the curve its curving creepages shift, and wet rail in the
    // curves reads `wet` instead of `dry_or_wet` or `in_curve` (docs/monitor.md, *In curves
    // with the full-state set*).
    let _run = tests::shared();
    let results = evaluate_carried(SensorSet::FullStateOnboard, &[AdhesionLevel::Wet], &[2, 3]);
    let [_, wet] = exact_share(&results);
    // Measured: 72.8 % over seeds 2 and 3 (76.3 % over seeds 2–6; 57.2 % before the curves
    // were scored so).
    assert!(wet >= 0.65, "wet {wet}");
}
