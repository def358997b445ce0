//! Experiment: how fast each axle's radius, in the radar's units, is learnt while the axle
//! rolls free (`estimator::calibration`), on a route with the onboard sensor set, over seeds.
//! Prints per seed and axle the relative error at 30, 60, 120 and 300 s and at the end, the
//! error in standard deviations at the end, and the share of frames above 5 m/s in which the
//! axle rolled free (steady blocks on straight track once the steady tier is in use). Run with
//! `cargo run --release -p lab --bin calibration -- line 2,3,4,5,6`.

use estimator::calibration::{CalibrationSettings, RadiusCalibration};
use rayon::prelude::*;
use vehicle_model::*;

const CHECKPOINTS: [f64; 4] = [30.0, 60.0, 120.0, 300.0];

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (route, seeds) = lab::route_and_seeds(&args);
    let rows: Vec<String> = seeds
        .par_iter()
        .map(|&seed| {
            let mut sim = lab::onboard_simulation(&route, seed);
            let truth = lab::radius_in_radar_units(&sim);
            let mut c = RadiusCalibration::new(CalibrationSettings::default());
            let mut errors = [[f64::NAN; CHECKPOINTS.len()]; N_WHEELSETS];
            let (mut moving, mut next) = (0u64, 0);
            for s in sim.by_ref() {
                c.update(&s.frame());
                moving += u64::from(s.speed >= 5.0);
                if next < CHECKPOINTS.len() && s.t >= CHECKPOINTS[next] {
                    for w in Wheelset::ALL {
                        if let Some(q) = c.ratio(w) {
                            errors[w.index()][next] = q.radius / truth[w.index()] - 1.0;
                        }
                    }
                    next += 1;
                }
            }
            let mut out = String::new();
            for w in Wheelset::ALL {
                let i = w.index();
                let cols: Vec<String> = errors[i].iter().map(|e| format!("{e:+.1e}")).collect();
                let (end, sds, share) = match c.ratio(w) {
                    Some(q) => {
                        let e = q.radius / truth[i] - 1.0;
                        (
                            format!(
                                "{e:+.1e} ({}, β {:.2} of the prior)",
                                if q.steady { "blocks" } else { "every" },
                                q.spin_compliance
                                    / CalibrationSettings::default().spin_compliance[i]
                            ),
                            format!("{:+.1}", e / (q.sd / q.radius)),
                            q.frames as f64 / moving.max(1) as f64,
                        )
                    }
                    None => ("-".into(), "-".into(), 0.0),
                };
                out.push_str(&format!(
                    "| {seed} | {} | {} | {end} | {sds} | {:.0} % |\n",
                    w.name(),
                    cols.join(" | "),
                    100.0 * share
                ));
            }
            out
        })
        .collect();
    println!(
        "| seed | axle | 30 s | 60 s | 120 s | 300 s | end | end / sd | free rolling |\n|---|---|---|---|---|---|---|---|---|"
    );
    for r in rows {
        print!("{r}");
    }
}
