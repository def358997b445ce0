//! Experiment: can the motored axles' creep slope be read during traction without their
//! radius? Over windows of WINDOW frames in which RF drives (torque > 100 N m, no WSP, above
//! 5 m/s) the slope of the apparent creepage against F_x needs no radius. Prints per window
//! the share of driving time by force, the sd of the true F_x and the slopes: from the truth, from the tachometer with the true
//! speed. `cargo run --release -p lab --bin traction_slope -- line 2` (CREEP_LAW, SCHEDULE).

use vehicle_model::onboard::omega_channel;
use vehicle_model::*;

#[derive(Default)]
struct W {
    n: f64,
    x: f64,
    xx: f64,
    y: f64,
    xy: f64,
    z: f64,
    xz: f64,
}
impl W {
    fn slope(&self, y: f64, xy: f64) -> f64 {
        (xy / self.n - self.x / self.n * y / self.n)
            / (self.xx / self.n - (self.x / self.n).powi(2))
    }
    fn sd(&self) -> f64 {
        (self.xx / self.n - (self.x / self.n).powi(2))
            .max(0.0)
            .sqrt()
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (route, seeds) = lab::route_and_seeds(&args);
    let route = lab::route_with_env_schedule(lab::route_with_env_creep_law(route));
    let window = lab::env_number("WINDOW", 2000.0);
    let wi = lab::env_number("AXLE", 2.0) as usize;
    let axle = Wheelset::ALL[wi];
    for seed in seeds {
        let mut sim = lab::onboard_simulation(&route, seed);
        let mut w = W::default();
        let mut sds = Vec::new();
        let mut rows = Vec::new();
        // Driving frames, and those at |F_x| ≥ 1, 2, 4 kN.
        let mut shares = [0u64; 4];
        for s in sim.by_ref() {
            let f = s.frame();
            let lt = s.truth.longitudinal.as_ref().unwrap();
            let driving = lt.torque[wi] > 100.0 && !lt.protection_active[wi] && s.speed >= 5.0;
            let om = f.channel(omega_channel(axle));
            if driving {
                let x = lt.longitudinal_force[wi];
                shares[0] += 1;
                for (k, f) in [1e3, 2e3, 4e3].into_iter().enumerate() {
                    shares[k + 1] += u64::from(x >= f);
                }
            }
            match (driving, om) {
                (true, Some(om)) => {
                    let x = lt.longitudinal_force[wi];
                    let y = lt.mean_creepage_x[wi];
                    let z = om * lt.radius[wi] / s.speed - 1.0;
                    w.n += 1.0;
                    w.x += x;
                    w.xx += x * x;
                    w.y += y;
                    w.xy += x * y;
                    w.z += z;
                    w.xz += x * z;
                    if w.n >= window {
                        sds.push(w.sd());
                        rows.push((
                            s.t,
                            w.x / w.n,
                            w.sd(),
                            w.slope(w.y, w.xy),
                            w.slope(w.z, w.xz),
                        ));
                        w = W::default();
                    }
                }
                _ => w = W::default(),
            }
        }
        let n = rows.len();
        sds.sort_by(f64::total_cmp);
        println!(
            "seed {seed}: {n} windows of {window} frames; sd(F) p10 {:.0} p50 {:.0} p90 {:.0} N",
            sds[n / 10],
            sds[n / 2],
            sds[9 * n / 10]
        );
        let total = shares[0] as f64;
        println!(
            "driving {:.0} s; F_x ≥ 1 kN {:.1} %, ≥ 2 kN {:.1} %, ≥ 4 kN {:.1} %",
            total / 1000.0,
            100.0 * shares[1] as f64 / total,
            100.0 * shares[2] as f64 / total,
            100.0 * shares[3] as f64 / total
        );
        for r in rows.iter().step_by((n / 25).max(1)) {
            println!(
                "t {:7.1} F {:7.0} sd {:5.0} slope truth {:.2e} tacho {:.2e}",
                r.0, r.1, r.2, r.3, r.4
            );
        }
    }
}
