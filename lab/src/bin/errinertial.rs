//! Exploration: is the inertial set's creepage error a slow drift that a high-pass (or a
//! complementary filter on the force) could remove? Prints, per wheelset, the rms of the
//! true lateral creepage and of the estimate's error, and the error left after removing its
//! low-pass part (first order, τ = 0.3, 1, 3 s); then the force and moment errors against
//! the filter's own σ. `cargo run --release -p lab
//! --bin errinertial -- [scenario = dry] [seed = 1]`.
use estimator::Tuning;
use estimator::table3::simulate_and_estimate;
use vehicle_model::*;

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

/// First-order low-pass at 1 kHz with time constant `tau` (s).
fn low_pass(v: &[f64], tau: f64) -> Vec<f64> {
    let alpha = 1e-3 / tau;
    let mut y = 0.0;
    v.iter()
        .map(|x| {
            y += alpha * (x - y);
            y
        })
        .collect()
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let name = a.get(1).map(|s| s.as_str()).unwrap_or("dry");
    let seed: u64 = a.get(2).map(|s| s.parse().expect("seed")).unwrap_or(1);
    let p = VehicleParams::ward2011();
    let mut s = Scenario::preset(name).expect("scenario");
    s.seed = seed;
    s.sensors.set = SensorSet::Inertial;
    let run =
        simulate_and_estimate(&p, &p, &s, 60.0, &Tuning::for_sensors(s.sensors.set)).expect("run");
    // Skip the first 10 s (settling).
    let skip = 10_000;
    for w in 0..4 {
        let err: Vec<f64> = run
            .estimates
            .iter()
            .zip(&run.samples)
            .map(|(e, s)| e.creepage[w] - s.truth.creepage_y[w])
            .collect();
        let truth: Vec<f64> = run.samples.iter().map(|s| s.truth.creepage_y[w]).collect();
        print!(
            "wheelset {w}: creepage rms {:.2e}, error rms {:.2e}; error above",
            rms(&truth[skip..]),
            rms(&err[skip..])
        );
        for tau in [0.3, 1.0, 3.0] {
            let high: Vec<f64> = err
                .iter()
                .zip(low_pass(&err, tau))
                .map(|(e, l)| e - l)
                .collect();
            print!(
                " {:.2} Hz {:.2e};",
                1.0 / (2.0 * std::f64::consts::PI * tau),
                rms(&high[skip..])
            );
        }
        let pairs = || run.estimates.iter().zip(&run.samples).skip(skip);
        let f_err: Vec<f64> = pairs()
            .map(|(e, s)| e.force[w] - s.truth.force[w])
            .collect();
        let m_err: Vec<f64> = pairs()
            .map(|(e, s)| e.moment[w] - s.truth.moment[w])
            .collect();
        let n = f_err.len() as f64;
        println!(
            " F error {:.1} N rms (filter's σ {:.1}), M error {:.1} N m rms (σ {:.1})",
            rms(&f_err),
            pairs().map(|(e, _)| e.force_sd[w]).sum::<f64>() / n,
            rms(&m_err),
            pairs().map(|(e, _)| e.moment_sd[w]).sum::<f64>() / n,
        );
    }
}
