//! Experiment: can an axle that never rolls free (the motored ones, under a driver who never
//! coasts) learn its radius in radar units by extrapolating to zero torque? In the linear
//! creep regime v / Ω = q (1 + ξ̄)⁻¹ ≈ q (1 − F_x / C), and F_x follows the torque reading
//! (whatever its gain), so the intercept at zero torque of a straight line fitted to v / Ω
//! against the torque reading is q. Frames count above 5 m/s, WSP off, |torque| ≤ TMAX
//! (N m, default 5000). Prints per seed and axle the intercept's relative error against the
//! truth r_w (1 + k) at 60, 120 and 300 s and at the end. Run with
//! `cargo run --release -p lab --bin torque_extrapolation -- line 2,3,4,5,6`.

use rayon::prelude::*;
use vehicle_model::onboard::{GROUND_SPEED_CHANNEL, omega_channel, torque_channel, wsp_channel};
use vehicle_model::*;

const CHECKPOINTS: [f64; 3] = [60.0, 120.0, 300.0];

/// Least-squares line y = a + b x through the points added.
#[derive(Clone, Copy, Default)]
struct Line {
    n: f64,
    x: f64,
    y: f64,
    xx: f64,
    xy: f64,
}

impl Line {
    fn add(&mut self, x: f64, y: f64) {
        self.n += 1.0;
        self.x += x;
        self.y += y;
        self.xx += x * x;
        self.xy += x * y;
    }

    fn intercept(&self) -> f64 {
        let d = self.n * self.xx - self.x * self.x;
        if self.n < 1000.0 || d <= 0.0 {
            return f64::NAN;
        }
        (self.y * self.xx - self.x * self.xy) / d
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (route, seeds) = lab::route_and_seeds(&args);
    let t_max = lab::env_number("TMAX", 5000.0);
    let rows: Vec<String> = seeds
        .par_iter()
        .map(|&seed| {
            let mut sim = lab::onboard_simulation(&route, seed);
            let truth = lab::radius_in_radar_units(&sim);
            let mut lines = [Line::default(); N_WHEELSETS];
            let mut errors = [[f64::NAN; CHECKPOINTS.len()]; N_WHEELSETS];
            let mut next = 0;
            for s in sim.by_ref() {
                let f = s.frame();
                if let Some(v) = f.channel(GROUND_SPEED_CHANNEL).filter(|v| *v >= 5.0) {
                    for w in Wheelset::ALL {
                        let (Some(omega), Some(torque), Some(wsp)) = (
                            f.channel(omega_channel(w)),
                            f.channel(torque_channel(w)),
                            f.channel(wsp_channel(w)),
                        ) else {
                            continue;
                        };
                        if wsp == 0.0 && torque.abs() <= t_max && omega > 0.0 {
                            lines[w.index()].add(torque, v / omega);
                        }
                    }
                }
                if next < CHECKPOINTS.len() && s.t >= CHECKPOINTS[next] {
                    for w in Wheelset::ALL {
                        let i = w.index();
                        errors[i][next] = lines[i].intercept() / truth[i] - 1.0;
                    }
                    next += 1;
                }
            }
            let mut out = String::new();
            for w in Wheelset::ALL {
                let i = w.index();
                let cols: Vec<String> = errors[i].iter().map(|e| format!("{e:+.1e}")).collect();
                let end = lines[i].intercept() / truth[i] - 1.0;
                out.push_str(&format!(
                    "| {seed} | {} | {} | {end:+.1e} | {:.0} |\n",
                    w.name(),
                    cols.join(" | "),
                    lines[i].n
                ));
            }
            out
        })
        .collect();
    println!("|torque| ≤ {t_max} N m");
    println!(
        "| seed | axle | 60 s | 120 s | 300 s | end | frames |\n|---|---|---|---|---|---|---|"
    );
    for r in rows {
        print!("{r}");
    }
}
