use adhesion_monitor::*;
use estimator::Tuning;
use estimator::table3::simulate_and_estimate;
use vehicle_model::*;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let name = a.get(1).map(|s| s.as_str()).unwrap_or("switching");
    let track = a.get(2).map(|s| s.as_str()).unwrap_or("low");
    let dur: f64 = a.get(3).map(|s| s.parse().unwrap()).unwrap_or(40.0);
    let seed: u64 = a.get(4).map(|s| s.parse().unwrap()).unwrap_or(1);
    let p = VehicleParams::ward2011();
    let mut s = Scenario::preset(name).unwrap();
    s.seed = seed;
    s.track.level = if track == "high" {
        TrackLevel::High
    } else {
        TrackLevel::Low
    };
    let run = simulate_and_estimate(&p, &p, &s, dur, &Tuning::tuned_default()).unwrap();
    let mut cfg = lab::baseline();
    if let Some(v) = a.get(5) {
        cfg.min_creepage = v.parse().unwrap();
    }
    if let Some(v) = a.get(6) {
        cfg.window_s = v.parse().unwrap();
    }
    if let Ok(v) = std::env::var("K") {
        cfg.samples_per_independent = v.parse().unwrap();
    }
    if let Ok(v) = std::env::var("REL") {
        cfg.relative_error = v.parse().unwrap();
    }
    if let Ok(v) = std::env::var("SF") {
        cfg.sigma_force = v.parse().unwrap();
    }
    let mut c = AdhesionClassifier::new(&p, cfg, 1000.0);
    let mut acfg = AlertConfig::default();
    if let Ok(v) = std::env::var("SW") {
        acfg.single_wheelset_confidence = v.parse().unwrap();
    }
    let mut al = AlertLogic::new(acfg);
    let mut hist = std::collections::BTreeMap::new();
    for (e, smp) in run.estimates.iter().zip(&run.samples) {
        let mut inp = lab::input_of(e);
        if std::env::var("USE_TRUTH").is_ok() {
            inp.force = smp.truth.force;
            inp.moment = smp.truth.moment;
            inp.creepage = smp.truth.creepage_y;
        }
        if std::env::var("USE_CREEP_ONLY").is_ok() {
            inp.force = smp.truth.contacts.map(|c| c.creep_force);
            inp.moment = smp.truth.contacts.map(|c| c.creep_moment);
            inp.creepage = smp.truth.creepage_y;
        }
        if let Some(d) = c.push(&inp) {
            let truth = AdhesionLevel::nearest(smp.truth.adhesion[0].mu0);
            *hist
                .entry((truth.name(), d.level.map(|l| l.name()).unwrap_or("none")))
                .or_insert(0) += 1;
            if std::env::var("TRACE").is_ok() && d.t > 9.0 && d.t < 13.0 {
                println!(
                    "t {:.2} truth {:?} -> {:?} conf {:.2} inf {} p {:?} ws {:?}",
                    d.t,
                    truth,
                    d.level,
                    d.confidence,
                    d.informative,
                    d.probabilities.map(|v| (v * 100.0).round() / 100.0),
                    d.per_wheelset
                );
            }
            if let Some(ev) = al.push(&d) {
                println!("ALERT {}", serde_json::to_string(&ev).unwrap());
            }
        }
    }
    println!("{hist:?}");
}
