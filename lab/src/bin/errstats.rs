//! Exploration: how the full-state estimates' errors are timed. Prints, per wheelset, the rms
//! error of the force, moment and creepage estimates against the truth `lag` ms earlier, for
//! lags 0–7 ms: the lag that minimises an error is how far that estimate trails the truth.
//! Then how much fixed-lag smoothing ([`estimator::smoother`]) of 0–60 frames reduces the
//! errors, over all wheelsets, with the smallest R² (eq 57) of F and of M.
//! `cargo run --release -p lab --bin errstats -- [scenario = dry] [seed = 1]`
//! (60 s, the first 3 s skipped).
use estimator::Tuning;
use estimator::smoother::{FixedLagSmoother, SmoothedEstimate};
use estimator::table3::{RunRecord, simulate_and_estimate};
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
    smoothing(&run, name, seed);
}

/// The errors of the smoothed estimates, for several lags.
fn smoothing(run: &RunRecord, name: &str, seed: u64) {
    let skip = 3000;
    println!("fixed-lag smoothing, {name} seed {seed}: rms error over all wheelsets, after 3 s");
    for lag in [0usize, 2, 5, 10, 15, 20, 30, 40, 60] {
        let out = FixedLagSmoother::new(&run.design, lag)
            .expect("DARE")
            .smooth_run(&run.estimates);
        let pairs = || {
            out.iter()
                .zip(&run.samples)
                .skip(skip)
                .take(run.samples.len() - skip - lag)
        };
        let err = |f: &dyn Fn(&SmoothedEstimate, &Truth, usize) -> f64| {
            rms(pairs().flat_map(|(o, x)| (0..4).map(move |w| f(o, &x.truth, w))))
        };
        // The smallest R² (eq 57) over the wheelsets, of F and of M.
        let r2 = |f: &dyn Fn(&SmoothedEstimate, &Truth, usize) -> (f64, f64)| {
            (0..4)
                .map(|w| {
                    let (e, t): (Vec<f64>, Vec<f64>) =
                        pairs().map(|(o, x)| f(o, &x.truth, w)).unzip();
                    estimator::score::fit(&e, &t).r2
                })
                .fold(f64::INFINITY, f64::min)
        };
        println!(
            "  lag {lag:2}: F {:5.1} N, M {:5.1} N m, ξ_y {:.2e}; R² ≥ {:.2} % (F), {:.2} % (M)",
            err(&|o, t, w| o.force[w] - t.force[w]),
            err(&|o, t, w| o.moment[w] - t.moment[w]),
            err(&|o, t, w| o.creepage[w] - t.creepage_y[w]),
            100.0 * r2(&|o, t, w| (o.force[w], t.force[w])),
            100.0 * r2(&|o, t, w| (o.moment[w], t.moment[w])),
        );
    }
}
