//! Exploration: the inertial tuning's force and moment process noise and Gauss–Markov time
//! constant, scored by the worst R² over every F and M at the four adhesion levels and over
//! the seeds given. `TAUS`, `QFS`, `QMS`, and `MECHS` (factor on every mechanical-state Q),
//! `RSCALES` (factor on R) and `YAWSDS` (σ of the yaw anchor, rad), comma separated, set the
//! grid.
//! `cargo run --release -p lab --bin tune_inertial -- 11,12,13`
use estimator::table3::table3;
use estimator::*;
use rayon::prelude::*;
use vehicle_model::*;

fn list(name: &str) -> Option<Vec<f64>> {
    std::env::var(name)
        .ok()
        .map(|v| v.split(',').map(|x| x.parse().expect("a number")).collect())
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
    // Every combination of the lists; the first three have a default grid, the others keep
    // the shipped tuning's value unless given.
    type Set = fn(&mut Tuning, f64);
    let knobs: [(&str, &str, Option<&[f64]>, Set); 6] = [
        ("TAUS", "tau", Some(&[0.05, 0.1, 0.2]), |t, v| {
            t.force_time_constant = Some(v)
        }),
        ("QFS", "qF", Some(&[1e7, 1e8]), |t, v| t.force = v),
        ("QMS", "qM", Some(&[1e6, 1e7, 1e8, 1e9]), |t, v| {
            t.moment = v
        }),
        ("MECHS", "mech x", None, |t, v| {
            let m = &mut t.mechanical;
            (m.y, m.ydot, m.psi, m.psidot) = (m.y * v, m.ydot * v, m.psi * v, m.psidot * v);
        }),
        ("RSCALES", "R x", None, |t, v| t.r_scale = v),
        ("YAWSDS", "yaw sd", None, |t, v| {
            if let Some(a) = t.anchor.as_mut() {
                a.yaw_sd = v;
            }
        }),
    ];
    let mut grid = vec![(String::new(), Tuning::inertial())];
    for (var, label, default, set) in knobs {
        let Some(values) = list(var).or(default.map(<[f64]>::to_vec)) else {
            continue;
        };
        grid = grid
            .iter()
            .flat_map(|(l, t)| {
                values.iter().map(move |&v| {
                    let mut t = t.clone();
                    set(&mut t, v);
                    (format!("{l}{label} {v:e} "), t)
                })
            })
            .collect();
    }
    let results: Vec<String> = grid
        .par_iter()
        .map(|(label, t)| format!("{}: {}", label.trim_end(), score(&p, t, &seeds)))
        .collect();
    for r in results {
        println!("{r}");
    }
}
