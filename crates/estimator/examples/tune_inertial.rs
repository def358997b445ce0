//! Exploration: the inertial tuning's force and moment process noise and Gauss–Markov time
//! constant, scored by the worst R² over every F and M at the four adhesion levels.
//! `cargo run --release -p estimator --example tune_inertial -- <seed>`
use estimator::table3::table3;
use estimator::*;
use vehicle_model::*;

fn main() {
    let seed: u64 = std::env::args()
        .nth(1)
        .map_or(11, |s| s.parse().expect("seed"));
    let p = VehicleParams::ward2011();
    let mut grid = Vec::new();
    let list = |name: &str, default: &[f64]| -> Vec<f64> {
        std::env::var(name).map_or(default.to_vec(), |v| {
            v.split(',').map(|x| x.parse().expect("a number")).collect()
        })
    };
    for tau in list("TAUS", &[0.05, 0.1, 0.2]) {
        for &qf in &list("QFS", &[1e7, 1e8]) {
            for &qm in &list("QMS", &[1e6, 1e7, 1e8, 1e9]) {
                grid.push((tau, qf, qm));
            }
        }
    }
    let results: Vec<String> = std::thread::scope(|scope| {
        let chunks: Vec<_> = grid.chunks(grid.len().div_ceil(2)).collect();
        let handles: Vec<_> = chunks
            .into_iter()
            .map(|chunk| {
                let p = &p;
                scope.spawn(move || {
                    chunk
                        .iter()
                        .map(|&(tau, qf, qm)| {
                            let mut t = Tuning::inertial();
                            t.force_time_constant = Some(tau);
                            t.force = qf;
                            t.moment = qm;
                            let r = table3(p, p, &t, SensorSet::Inertial, 30.0, seed).unwrap();
                            let worst_f = r.iter().flat_map(|(_, f)| f.force.iter().map(|x| x.r2)).fold(1.0, f64::min);
                            let worst_m = r.iter().flat_map(|(_, f)| f.moment.iter().map(|x| x.r2)).fold(1.0, f64::min);
                            let vl: Vec<f64> = r[3].1.moment.iter().map(|x| (x.r2 * 1e3).round() / 10.0).collect();
                            format!("tau {tau} qF {qf:e} qM {qm:e}: worst F {:.2} worst M {:.2}; very-low M {vl:?}", worst_f * 100.0, worst_m * 100.0)
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    for r in results {
        println!("{r}");
    }
}
