//! Exploration: how the full-state estimates' errors are timed. Prints, per wheelset, the rms
//! error of the force, moment and creepage estimates against the truth `lag` ms earlier, for
//! lags 0–7 ms: the lag that minimises an error is how far that estimate trails the truth.
//! `cargo run --release -p adhesion-monitor --example errstats -- [scenario = dry] [seed = 1]`.
use estimator::Tuning;
use estimator::table3::simulate_and_estimate;
use vehicle_model::*;

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    (sum / n as f64).sqrt()
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let name = a.get(1).map(|s| s.as_str()).unwrap_or("dry");
    let seed: u64 = a.get(2).map(|s| s.parse().expect("seed")).unwrap_or(1);
    let p = VehicleParams::ward2011();
    let mut s = Scenario::preset(name).expect("scenario");
    s.seed = seed;
    let run = simulate_and_estimate(&p, &p, &s, 60.0, &Tuning::tuned_default()).expect("run");
    // Skip the first 3 s (settling).
    let skip = 3000;
    let (est, truth) = (&run.estimates[skip..], &run.samples[skip..]);
    for w in 0..4 {
        println!("wheelset {w}: rms error against the truth `lag` ms earlier");
        for lag in 0..8 {
            let pairs = || est[lag..].iter().zip(truth);
            println!(
                "  lag {lag}: F {:6.1} N, M {:6.1} N m, creepage {:.3e}",
                rms(pairs().map(|(e, t)| e.force[w] - t.truth.force[w])),
                rms(pairs().map(|(e, t)| e.moment[w] - t.truth.moment[w])),
                rms(pairs().map(|(e, t)| e.creepage[w] - t.truth.creepage_y[w])),
            );
        }
    }
}
