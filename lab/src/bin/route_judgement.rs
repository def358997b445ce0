//! Experiment and evaluation (issue #22): the product's route judgement and alerts over many
//! runs, as `adhesion-monitor evaluate --route` reports one. Each run is simulated, estimated
//! and judged in process (`bench::route_run`); the table gives per sensor set, creep law and
//! adhesion schedule: minutes run, false alerts, low sections alerted within 1.0 s of the
//! first braked or driven wheelset on them (and of the leading wheelset's entry), the low
//! sections left `unknown`, the wheelset-seconds of a wrong level, and per true level the
//! share of braked or traction time reported right (a pair holding it) and exactly.
//!
//! `cargo run --release -p lab --bin route_judgement -- line 2,3,4,5,6`; environment:
//! `SETS` (default `onboard,full-state-onboard`), `LAWS` (default `table1,polach2005`),
//! `SCHEDULES` (`route`, `dry`, `wet`; default `route`), `DRIVER`, `JSON=path` (every run's
//! evaluation), and the fusion's `LATERAL_IN_CURVES` (`all`, `trailing`, `none`),
//! `LATERAL_MIN_SPEED` and `LATERAL_LOW_CONFIDENCE`, the longitudinal evidence's
//! `MAX_CURVATURE` (1/m) and `CURVING_SD` (the σ of an observed curving creepage), `MARGIN` (the
//! loss margin of the levels held) and `RELATIVE_ERROR` (the force's model allowance), `OFFSETS=1` (each
//! motored axle's law offset carried and learnt, against the truth's, to stderr), `WRONG=1`
//! (each wheelset-window of a wrong level, on a `dry` or `wet` schedule, to stderr), and `CARRY` (`dry`, `wet`, `route`): each run starts from the
//! calibration of the same vehicle's earlier run on that schedule (seed + 1000, the vehicle's
//! seed the run's: the same wheels and sensor errors, other noise and track); with
//! `CARRY_SHIFT=RF:2e-3` one axle's carried law offset is moved by that much, as if that
//! wheelset alone had been changed since; with
//! `CARRY_OTHER=1` the earlier run's vehicle is another (seed + 500: other wheels, as after a
//! wheel lathe, and other sensor errors), whose calibration must be refused.

use std::collections::BTreeMap;

use adhesion_monitor::judgement::{FusionConfig, LateralInCurves};
use adhesion_monitor::longitudinal::LongitudinalConfig;
use adhesion_monitor::route_evaluation::RouteEvaluationConfig;
use rayon::prelude::*;
use vehicle_model::adhesion::AdhesionSchedule;
use vehicle_model::route_simulation::RouteRun;
use vehicle_model::*;

fn list(name: &str, default: &str) -> Vec<String> {
    std::env::var(name)
        .unwrap_or_else(|_| default.into())
        .split(',')
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect()
}

#[derive(Default)]
struct Row {
    runs: usize,
    minutes: f64,
    false_alerts: usize,
    low_sections: usize,
    alerted_1s_braked: usize,
    alerted_1s_entry: usize,
    braked_sections: usize,
    unknown_sections: usize,
    missed_judged: usize,
    worst_delay_braked: f64,
    wrong_s: f64,
    /// Per true level: excited seconds, right, exact.
    excited: BTreeMap<String, [f64; 3]>,
    /// Why the excited time was unknown: reason → seconds.
    unknown_excited: BTreeMap<String, f64>,
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (route, seeds) = lab::route_and_seeds(&args);
    let sets = list("SETS", "onboard,full-state-onboard");
    let laws = list("LAWS", "table1,polach2005");
    let schedules = list("SCHEDULES", "route");
    let driver = lab::env_driver();
    // LATERAL_IN_CURVES=all|trailing|none, LATERAL_MIN_SPEED: the fusion's settings.
    let d = FusionConfig::default();
    let fusion = FusionConfig {
        lateral_min_speed: lab::env_number("LATERAL_MIN_SPEED", d.lateral_min_speed),
        lateral_low_confidence: lab::env_number("LATERAL_LOW_CONFIDENCE", d.lateral_low_confidence),
        lateral_in_curves: match std::env::var("LATERAL_IN_CURVES").as_deref() {
            Ok("all") => LateralInCurves::All,
            Ok("none") => LateralInCurves::None,
            Ok("trailing") | Err(_) => LateralInCurves::Trailing,
            Ok(other) => panic!("LATERAL_IN_CURVES: all, trailing or none, not {other}"),
        },
        ..d
    };
    // MAX_CURVATURE: the longitudinal evidence's curvature gate (1/m).
    let l = LongitudinalConfig::default();
    let settings = bench::route_run::JudgementSettings {
        fusion,
        longitudinal: LongitudinalConfig {
            max_curvature: lab::env_number("MAX_CURVATURE", l.max_curvature),
            margin: lab::env_number("MARGIN", l.margin),
            relative_error: lab::env_number("RELATIVE_ERROR", l.relative_error),
            curving_sd: lab::env_number("CURVING_SD", l.curving_sd),
            ..l
        },
        carried: Default::default(),
    };
    let carry = std::env::var("CARRY").ok();
    let other_vehicle = std::env::var("CARRY_OTHER").is_ok_and(|v| v == "1");
    // CARRY_SHIFT=RF:2e-3: that axle's carried offset moved by that much, as if its wheelset
    // alone had been changed since the earlier run (the file still describing the old one).
    let carry_shift: Option<(Wheelset, f64)> = std::env::var("CARRY_SHIFT").ok().map(|v| {
        let (name, shift) = v.split_once(':').expect("CARRY_SHIFT=WHEELSET:SHIFT");
        let w = Wheelset::ALL
            .into_iter()
            .find(|w| w.name() == name)
            .expect("FF, FR, RF or RR");
        (w, shift.parse().expect("a number"))
    });
    let conflicts = std::sync::atomic::AtomicU64::new(0);
    let mut jobs = Vec::new();
    for set in &sets {
        for law in &laws {
            for schedule in &schedules {
                for &seed in &seeds {
                    jobs.push((set.clone(), law.clone(), schedule.clone(), seed));
                }
            }
        }
    }
    println!(
        "route `{}`, driver {}, seeds {seeds:?}: {} runs",
        route.id(),
        driver.name(),
        jobs.len()
    );
    let results: Vec<_> = jobs
        .par_iter()
        .map(|(set, law, schedule, seed)| {
            let law_v = CreepLaw::from_name(law).expect("a creep law");
            let simulated = |schedule: &str| {
                let simulated = route.with_creep_law(law_v).expect("the route takes it");
                if schedule == "route" {
                    return simulated;
                }
                let level = AdhesionLevel::from_name(schedule).expect("dry, wet or route");
                simulated
                    .with_adhesion(AdhesionSchedule::constant(level))
                    .expect("a constant schedule")
            };
            let run = RouteRun {
                seed: *seed,
                sensors: SensorSet::from_name(set).expect("a sensor set"),
                driver,
                ..RouteRun::standard(simulated(schedule))
            };
            let mut settings = settings;
            if let Some(before) = &carry {
                let earlier = RouteRun {
                    route: simulated(before),
                    seed: seed + 1000,
                    vehicle: Some(if other_vehicle { seed + 500 } else { *seed }),
                    ..run.clone()
                };
                settings.carried = bench::route_run::calibration_after(&earlier, &route, law_v);
                if let Some((w, shift)) = carry_shift
                    && let Some(o) = settings.carried.law_offsets[w.index()].as_mut()
                {
                    o.offset += shift;
                }
            }
            let r = bench::route_run::run_route(&run, &route, law_v, 10, settings);
            let e = r.evaluate(RouteEvaluationConfig::default());
            if std::env::var("OFFSETS").is_ok_and(|v| v == "1") {
                for w in Wheelset::ALL {
                    let i = w.index();
                    let show = |o: Option<adhesion_monitor::law_calibration::CreepageOffset>| {
                        o.map_or("none".to_string(), |o| {
                            format!(
                                "{:+.2e} (σ {:.1e}, off by {:+.2e})",
                                o.offset,
                                o.sd,
                                o.offset - r.true_offsets[i]
                            )
                        })
                    };
                    if settings.carried.law_offsets[i].is_some() || r.law_offsets[i].is_some() {
                        eprintln!(
                            "offset: {set} {law} {schedule} seed {seed} {w:?}: carried {}, at the end {}",
                            show(settings.carried.law_offsets[i]),
                            show(r.law_offsets[i])
                        );
                    }
                }
            }
            if std::env::var("WRONG").is_ok_and(|v| v == "1") && schedule != "route" {
                let truth = shm_types::AdhesionLevel::from_name(schedule).expect("dry or wet");
                for j in &r.judgements {
                    for (w, wj) in Wheelset::ALL.iter().zip(&j.wheelsets) {
                        if wj.level != shm_types::AdhesionLevel::Unknown && !wj.level.holds(truth) {
                            eprintln!(
                                "wrong: {set} {law} {schedule} seed {seed} t {:.1} s at {:.0} m, {w:?} read {} from {}, confidence {:.2}",
                                j.t,
                                j.position,
                                wj.level.name(),
                                wj.source.name(),
                                wj.confidence
                            );
                        }
                    }
                }
            }
            for w in Wheelset::ALL {
                if let Some(why) = r.carried_rejected[w.index()] {
                    eprintln!(
                        "carried offset dropped: {set} {law} {schedule} seed {seed} {w:?}: {}",
                        why.describe()
                    );
                }
            }
            conflicts.fetch_add(r.counts.conflicts, std::sync::atomic::Ordering::Relaxed);
            eprintln!(
                "{set} {law} {schedule} seed {seed}: {:.1} min, {} false alerts, {:.1} wrong wheelset-s, {} low sections",
                e.duration_s / 60.0,
                e.false_alerts,
                e.wrong_s,
                e.sections
                    .iter()
                    .filter(|s| matches!(s.level.as_str(), "low" | "very_low"))
                    .count()
            );
            ((set.clone(), law.clone(), schedule.clone()), *seed, e)
        })
        .collect();
    let mut rows: BTreeMap<(String, String, String), Row> = BTreeMap::new();
    let mut json = Vec::new();
    for (key, seed, e) in &results {
        let row = rows.entry(key.clone()).or_default();
        row.runs += 1;
        row.minutes += e.duration_s / 60.0;
        row.false_alerts += e.false_alerts;
        row.wrong_s += e.wrong_s;
        for s in e
            .sections
            .iter()
            .filter(|s| matches!(s.level.as_str(), "low" | "very_low"))
        {
            row.low_sections += 1;
            if s.alert_delay_s.is_some_and(|d| d <= 1.0) {
                row.alerted_1s_entry += 1;
            }
            if s.first_braked_s.is_some() {
                row.braked_sections += 1;
                if let Some(d) = s.alert_delay_braked_s {
                    row.worst_delay_braked = row.worst_delay_braked.max(d);
                    if d <= 1.0 {
                        row.alerted_1s_braked += 1;
                    }
                }
            }
            if s.reported == "unknown" {
                row.unknown_sections += 1;
            } else if s.missed {
                row.missed_judged += 1;
            }
        }
        for (level, total) in &e.confusion_excited {
            let secs: f64 = total.values().sum();
            let entry = row.excited.entry(level.clone()).or_default();
            entry[0] += secs;
            entry[1] += secs * e.right_excited.get(level).copied().unwrap_or(0.0);
            entry[2] += secs * e.exact_excited.get(level).copied().unwrap_or(0.0);
        }
        for (reason, secs) in &e.unknown_excited {
            *row.unknown_excited.entry(reason.clone()).or_default() += secs;
        }
        json.push(serde_json::json!({
            "set": key.0, "law": key.1, "schedule": key.2, "seed": seed, "evaluation": e,
        }));
    }
    println!(
        "\n| set | law | schedule | runs | min | false alerts | low sections: alerted ≤ 1.0 s from braked entry (of braked) | ≤ 1.0 s from entry | left unknown | judged but not alerted | worst delay from braked entry | wrong wheelset-s | braked/traction time right (exact) per true level |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for ((set, law, schedule), r) in &rows {
        let shares: Vec<String> = r
            .excited
            .iter()
            .map(|(level, [total, right, exact])| {
                format!(
                    "{level} {:.1} % ({:.1} %)",
                    100.0 * right / total.max(1e-9),
                    100.0 * exact / total.max(1e-9)
                )
            })
            .collect();
        println!(
            "| {set} | {law} | {schedule} | {} | {:.0} | {} | {} of {} | {} of {} | {} | {} | {:.2} s | {:.1} | {} |",
            r.runs,
            r.minutes,
            r.false_alerts,
            r.alerted_1s_braked,
            r.braked_sections,
            r.alerted_1s_entry,
            r.low_sections,
            r.unknown_sections,
            r.missed_judged,
            r.worst_delay_braked,
            r.wrong_s,
            shares.join(", ")
        );
    }
    println!("\nWhy braked or traction time was unknown, wheelset-seconds:\n");
    for ((set, law, schedule), r) in &rows {
        let total: f64 = r.excited.values().map(|e| e[0]).sum();
        let why: Vec<String> = r
            .unknown_excited
            .iter()
            .map(|(k, v)| format!("{k} {v:.0} s ({:.0} %)", 100.0 * v / total.max(1e-9)))
            .collect();
        println!(
            "- {set}, {law}, {schedule}: of {total:.0} s, {}",
            why.join(", ")
        );
    }
    println!(
        "\nwheelset-windows where the lateral and longitudinal evidence disagreed, all runs: {}",
        conflicts.load(std::sync::atomic::Ordering::Relaxed)
    );
    if let Ok(path) = std::env::var("JSON") {
        std::fs::write(&path, serde_json::Value::Array(json).to_string())
            .expect("JSON: a writable path");
        println!("\nevery run's evaluation: {path}");
    }
}
