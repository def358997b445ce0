//! Experiment: the floor of calibrating a motored axle's radius against the creep law while
//! it brakes, at a level other axles have judged. In braking frames (torque < −100 N m, no
//! WSP, above 5 m/s, |κ| < 2e-4) the law at the true level gives the creepage of the true
//! F_x; its difference from the true ξ̄_x is what such a calibration would be off by, with
//! perfect estimates. Prints per seed and axle the mean and sd of the difference and the
//! frames; first, the creepage of 1–8 kN on dry and wet rail. `CREEP_LAW=polach2005 SCHEDULE=wet cargo run --release -p lab --bin cross_axle --
//! line 2,3`.

use vehicle_model::polach::{AdhesionLevel, ContactPatch};
use vehicle_model::*;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (route, seeds) = lab::route_and_seeds(&args);
    let route = lab::route_with_env_schedule(lab::route_with_env_creep_law(route));
    let patch = ContactPatch::new(&VehicleParams::ward2011());
    // The creepage of each axle force on dry and wet rail under the route's law, at 20 m/s.
    for f in [1e3, 2e3, 4e3, 8e3] {
        let law = route.creep_law();
        let [dry, wet] = [AdhesionLevel::Dry, AdhesionLevel::Wet].map(|l| {
            patch
                .axle_creepage(f, 20.0, &law.params(l))
                .unwrap_or(f64::NAN)
        });
        println!(
            "F_x {f:.0} N: dry {dry:.2e}, wet {wet:.2e}, difference {:.2e}",
            wet - dry
        );
    }
    for seed in seeds {
        let mut sim = lab::onboard_simulation(&route, seed);
        let mut acc = [(0.0f64, 0.0f64, 0u64); N_WHEELSETS];
        for s in sim.by_ref() {
            let lt = s.truth.longitudinal.as_ref().unwrap();
            if s.speed < 5.0 || lt.curvature.abs() > 2e-4 {
                continue;
            }
            for w in Wheelset::ALL {
                let i = w.index();
                if lt.torque[i] > -100.0 || lt.protection_active[i] {
                    continue;
                }
                let f = lt.longitudinal_force[i].abs();
                if f < 1000.0 {
                    continue;
                }
                if let Some(xi) = patch.axle_creepage(f, s.speed, &s.truth.adhesion[i]) {
                    let d = lt.mean_creepage_x[i].abs() - xi;
                    acc[i].0 += d;
                    acc[i].1 += d * d;
                    acc[i].2 += 1;
                }
            }
        }
        for w in Wheelset::ALL {
            let (s, ss, n) = acc[w.index()];
            let n_f = n as f64;
            let mean = s / n_f;
            println!(
                "seed {seed} {}: mean {mean:+.2e} sd {:.2e} frames {n}",
                w.name(),
                (ss / n_f - mean * mean).max(0.0).sqrt()
            );
        }
    }
}
