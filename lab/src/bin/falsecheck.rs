//! Exploration: false alerts in 10 minutes of dry and wet running and alert delays on the
//! switching scenario, over several seeds, with classifier settings from the environment
//! (one number each, the variables of `lab::knobs::CLASSIFIER_KNOBS`: DRIFT, SIGF, SIGX, REL,
//! BOGIE, ALONG, MIN_FORCE, MIN_CREEPAGE, …), the alert threshold THRESH, and INERTIAL for
//! the inertial sensor set, with JUDGE_UNMEASURED to judge its creepage anyway). The dry and wet runs are on the low-level track; `DRYWET=high`
//! or `both` runs them on the high-level track or on both. The monitor is the shipped one:
//! it smooths over 15 frames with the settings for smoothed estimates; `SMOOTH=<N>` smooths
//! over N frames instead, `SMOOTH=0` classifies the filter's own estimates with the settings
//! for those (the monitor before smoothing). Run with
//! `cargo run --release -p lab --bin falsecheck -- 1,2,3,4,5,6`.

use adhesion_monitor::*;
use estimator::Tuning;
use estimator::table3::simulate_and_estimate;
use rayon::prelude::*;
use vehicle_model::*;

fn env(name: &str) -> Option<f64> {
    std::env::var(name)
        .ok()
        .map(|v| v.parse().expect("a number"))
}

fn main() {
    let seeds: Vec<u64> = std::env::args()
        .nth(1)
        .unwrap_or("1,2,3".into())
        .split(',')
        .map(|s| s.parse().expect("seed"))
        .collect();
    let dur = env("DURATION").unwrap_or(600.0);
    let mut cases = Vec::new();
    // The track levels of the dry and wet runs: `DRYWET=low` (default), `high` or `both`.
    let dry_wet_tracks = match std::env::var("DRYWET").as_deref() {
        Ok("high") => vec![TrackLevel::High],
        Ok("both") => vec![TrackLevel::Low, TrackLevel::High],
        Ok("low") | Err(_) => vec![TrackLevel::Low],
        Ok(other) => panic!("DRYWET: low, high or both, not {other}"),
    };
    for &seed in &seeds {
        for &track in &dry_wet_tracks {
            cases.push(("dry", track, seed));
            cases.push(("wet", track, seed));
        }
        cases.push(("switching", TrackLevel::Low, seed));
        cases.push(("switching", TrackLevel::High, seed));
    }
    let lines: Vec<String> = cases
        .par_iter()
        .map(|&(name, track, seed)| one(name, track, seed, dur))
        .collect();
    for l in lines {
        println!("{l}");
    }
}

fn one(name: &str, track: TrackLevel, seed: u64, dur: f64) -> String {
    let p = VehicleParams::ward2011();
    let mut s = Scenario::preset(name).unwrap();
    s.seed = seed;
    s.track.level = track;
    let dur = if name == "switching" { 40.0 } else { dur };
    if std::env::var("INERTIAL").is_ok() {
        s.sensors.set = SensorSet::Inertial;
    }
    let tuning = Tuning::for_sensors(s.sensors.set);
    let r = simulate_and_estimate(&p, &p, &s, dur, &tuning).unwrap();
    let lag = env("SMOOTH").map_or(15, |v| v as usize);
    let mut knobs = lab::knobs::Settings::of(ClassifierConfig::for_smoothing_lag(lag));
    for (var, set) in lab::knobs::CLASSIFIER_KNOBS {
        if let Some(v) = env(var) {
            set(&mut knobs, v);
        }
    }
    let lag = if s.sensors.set == SensorSet::FullState {
        lag
    } else {
        0
    };
    let mut a = AlertConfig::for_smoothing_lag(lag);
    if let Some(v) = env("THRESH") {
        a.evidence_threshold = v;
    }
    let records = estimator::stage::records(&r.design, &r.estimates, lag).expect("smoother");
    let mut m = lab::LabMonitor::new(&p, knobs.classifier, a, 1000.0)
        .with_force_lag(knobs.force_lag_samples(1000.0));
    let (mut not_smoothed, mut off) = (0u64, 0u64);
    let mut raised = Vec::new();
    let mut max_evidence = 0.0f64;
    let mut enter = None;
    for (e, smp) in records.iter().zip(&r.samples) {
        if name == "switching" && enter.is_none() && smp.truth.adhesion[0].mu0 < 0.549 {
            enter = Some(e.t);
        }
        let mut e = *e;
        if std::env::var("JUDGE_UNMEASURED").is_ok() {
            // What the classifier would do with the inertial creepage if it were used.
            e.health &= !shm_types::EstimateHealth::CREEPAGE_UNMEASURED.bits();
        }
        let input = EstimateInput::from_record(&e);
        not_smoothed += u64::from(input.not_smoothed);
        off += u64::from(e.smoothed.status() == shm_types::SmoothingStatus::Unsmoothed);
        let (d, ev) = m.push(&input);
        if let Some(d) = d
            && enter.is_none()
        {
            max_evidence = max_evidence.max(d.low_evidence);
        }
        if let Some(ev) = ev
            && ev.state == AlertState::Raised
        {
            raised.push((ev.t_s, ev.confidence));
        }
    }
    let smoothing = format!(
        "{not_smoothed} estimates not smoothed ({off} passed on unsmoothed by the smoother)"
    );
    match enter {
        Some(t0) => {
            let first = raised.iter().find(|(t, _)| *t >= t0).map(|(t, _)| t - t0);
            let early = raised.iter().filter(|(t, _)| *t < t0).count();
            format!(
                "{name} {track:?} seed {seed}: low alerted after {first:.3?} s, {early} before; max evidence before {max_evidence:.2}; {smoothing}"
            )
        }
        None => format!(
            "{name} {track:?} seed {seed}: {} raised {:?}; max evidence {max_evidence:.2}; {smoothing}",
            raised.len(),
            raised
                .iter()
                .map(|(t, c)| (t.round(), (c * 1000.0).round() / 1000.0))
                .collect::<Vec<_>>()
        ),
    }
}
