//! Exploration: a CUSUM over per-sample log-likelihood ratios (low or very low against dry
//! or wet) instead of the sliding window. Prints, for thresholds h, the alert delay on the
//! switching runs and the largest statistic in 10 minutes of dry and wet running.
//! `cargo run --release -p lab --bin cusum -- [k=25] [seconds=600]`, with
//! `SEEDS`, `CLAMPS`, `DRIFTS` (comma separated) and `PERWS` (per-wheelset statistics).
use adhesion_monitor::*;
use estimator::Tuning;
use estimator::table3::simulate_and_estimate;
use vehicle_model::*;

struct Run {
    name: String,
    llr: Vec<(f64, [Option<f64>; 4])>,
    truth_low: Vec<bool>,
}

fn run(name: &str, track: TrackLevel, dur: f64, seed: u64, k: f64) -> Run {
    let p = VehicleParams::ward2011();
    let mut s = Scenario::preset(name).unwrap();
    s.seed = seed;
    s.track.level = track;
    let r = simulate_and_estimate(&p, &p, &s, dur, &Tuning::tuned_default()).unwrap();
    let c = AdhesionClassifier::new(&p, lab::baseline(), 1000.0);
    let mut llr = Vec::new();
    let mut truth_low = Vec::new();
    for (e, smp) in r.estimates.iter().zip(&r.samples) {
        let inp = lab::input_of(e);
        let l = c.sample_losses(&inp);
        let v = l.map(|o| o.map(|r| (r[0].min(r[1]) - r[2].min(r[3])) / k));
        llr.push((e.t, v));
        truth_low.push(smp.truth.adhesion[0].mu0 < 0.549);
    }
    Run {
        name: format!("{name}/{track:?}/{seed}"),
        llr,
        truth_low,
    }
}

/// One CUSUM step: pooled (`s`) or, with PERWS set, per wheelset (`sw`, drift / 4 each).
/// Returns the statistic compared with h.
fn step(sw: &mut [f64; 4], s: &mut f64, v: &[Option<f64>; 4], clamp: f64, drift: f64) -> f64 {
    if std::env::var("PERWS").is_ok() {
        for (x, o) in sw.iter_mut().zip(v) {
            *x = (*x + o.map_or(0.0, |l| l.clamp(-clamp, clamp)) - drift / 4.0).max(0.0);
        }
        sw.iter().copied().fold(0.0, f64::max)
    } else {
        let inc: f64 = v.iter().flatten().map(|x| x.clamp(-clamp, clamp)).sum();
        *s = (*s + inc - drift).max(0.0);
        *s
    }
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let k: f64 = a.get(1).map(|s| s.parse().unwrap()).unwrap_or(25.0);
    let dur: f64 = a.get(2).map(|s| s.parse().unwrap()).unwrap_or(600.0);
    let seeds: Vec<u64> = std::env::var("SEEDS")
        .map(|v| v.split(',').map(|x| x.parse().unwrap()).collect())
        .unwrap_or(vec![1, 2, 3]);
    let mut runs = Vec::new();
    for seed in &seeds {
        runs.push(run("switching", TrackLevel::Low, 40.0, *seed, k));
        runs.push(run("switching", TrackLevel::High, 40.0, *seed, k));
    }
    for seed in seeds {
        runs.push(run("dry", TrackLevel::Low, dur, seed, k));
        runs.push(run("wet", TrackLevel::Low, dur, seed, k));
    }
    let env_list = |name: &str, default: &[f64]| -> Vec<f64> {
        std::env::var(name)
            .map(|v| v.split(',').map(|x| x.parse().unwrap()).collect())
            .unwrap_or(default.to_vec())
    };
    for clamp in env_list("CLAMPS", &[1.0]) {
        for drift in env_list("DRIFTS", &[0.006, 0.008, 0.01, 0.012]) {
            // Largest CUSUM reached in dry and wet running (no reset): the margin below h.
            let mut max_dry = 0.0f64;
            for r in runs.iter().filter(|r| !r.name.starts_with("switching")) {
                let mut s = 0.0f64;
                let mut sw = [0.0f64; 4];
                for (_, v) in &r.llr {
                    let stat = step(&mut sw, &mut s, v, clamp, drift);
                    max_dry = max_dry.max(stat);
                }
            }
            print!("clamp {clamp} drift {drift}: max in dry/wet {max_dry:.2};");
            for r in runs.iter().filter(|r| r.name.starts_with("switching")) {
                let enter_i = r.truth_low.iter().position(|x| *x).unwrap();
                let enter = r.llr[enter_i].0;
                let mut s = 0.0f64;
                let mut sw = [0.0f64; 4];
                let mut max_before = 0.0f64;
                // Delay to reach each h after entering.
                let hs = [4.0, 6.0, 8.0, 10.0, 12.0];
                let mut reach = [None; 5];
                for (t, v) in &r.llr {
                    let stat = step(&mut sw, &mut s, v, clamp, drift);
                    if *t < enter {
                        max_before = max_before.max(stat);
                    } else {
                        for (i, h) in hs.iter().enumerate() {
                            if reach[i].is_none() && stat > *h {
                                reach[i] = Some(((t - enter) * 100.0).round() / 100.0);
                            }
                        }
                    }
                }
                print!(
                    " {} before {max_before:.1} reach(4,6,8,10,12) {:?};",
                    &r.name[10..],
                    reach.map(|x| x.unwrap_or(f64::NAN))
                );
            }
            println!();
        }
    }
}
