//! Exploration: the inertial tuning's force and moment process noise and Gauss–Markov time
//! constant, scored by the worst R² over every F and M at the four adhesion levels and over
//! the seeds given. `TAUS`, `QFS`, `QMS`, and `MECHS` (factor on every mechanical-state Q),
//! `RSCALES` (factor on R) and `YAWSDS` (σ of the yaw anchor, rad), comma separated, set the
//! grid.
//! `cargo run --release -p estimator --example tune_inertial -- 11,12,13`
use estimator::table3::table3;
use estimator::*;
use vehicle_model::*;

fn list(name: &str, default: &[f64]) -> Vec<f64> {
    std::env::var(name).map_or(default.to_vec(), |v| {
        v.split(',').map(|x| x.parse().expect("a number")).collect()
    })
}

fn score(p: &VehicleParams, t: &Tuning, seeds: &[u64]) -> String {
    let (mut worst_f, mut worst_m) = (1.0f64, 1.0f64);
    let mut per_seed = Vec::new();
    for &seed in seeds {
        let r = table3(p, p, t, SensorSet::Inertial, 30.0, seed).expect("runs");
        let f = r
            .iter()
            .flat_map(|(_, f)| f.force.iter().map(|x| x.r2))
            .fold(1.0, f64::min);
        let m = r
            .iter()
            .flat_map(|(_, f)| f.moment.iter().map(|x| x.r2))
            .fold(1.0, f64::min);
        worst_f = worst_f.min(f);
        worst_m = worst_m.min(m);
        per_seed.push((seed, (m * 1e4).round() / 100.0));
    }
    format!(
        "worst F {:.2} worst M {:.2}; worst M per seed {per_seed:?}",
        worst_f * 100.0,
        worst_m * 100.0
    )
}

fn main() {
    let seeds: Vec<u64> = std::env::args().nth(1).map_or(vec![11], |s| {
        s.split(',').map(|x| x.parse().expect("seed")).collect()
    });
    let p = VehicleParams::ward2011();
    let base = Tuning::inertial();
    let base_yaw = base.anchor.map_or(1e-3, |a| a.yaw_sd);
    let mut grid = Vec::new();
    for tau in list("TAUS", &[0.05, 0.1, 0.2]) {
        for &qf in &list("QFS", &[1e7, 1e8]) {
            for &qm in &list("QMS", &[1e6, 1e7, 1e8, 1e9]) {
                for &mech in &list("MECHS", &[1.0]) {
                    for &r in &list("RSCALES", &[base.r_scale]) {
                        for &yaw in &list("YAWSDS", &[base_yaw]) {
                            grid.push((tau, qf, qm, mech, r, yaw));
                        }
                    }
                }
            }
        }
    }
    let results: Vec<String> = std::thread::scope(|scope| {
        let chunks: Vec<_> = grid.chunks(grid.len().div_ceil(2)).collect();
        let handles: Vec<_> = chunks
            .into_iter()
            .map(|chunk| {
                let (p, seeds) = (&p, &seeds);
                scope.spawn(move || {
                    chunk
                        .iter()
                        .map(|&(tau, qf, qm, mech, r, yaw)| {
                            let mut t = Tuning::inertial();
                            t.force_time_constant = Some(tau);
                            t.force = qf;
                            t.moment = qm;
                            t.mechanical.y *= mech;
                            t.mechanical.ydot *= mech;
                            t.mechanical.psi *= mech;
                            t.mechanical.psidot *= mech;
                            t.r_scale = r;
                            if let Some(a) = t.anchor.as_mut() {
                                a.yaw_sd = yaw;
                            }
                            format!(
                                "tau {tau} qF {qf:e} qM {qm:e} mech x{mech:e} R x{r} yaw sd {yaw:e}: {}",
                                score(p, &t, seeds)
                            )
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
