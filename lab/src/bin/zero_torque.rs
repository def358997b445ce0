//! Experiment: the motored axles' radius from zero torque, with one creep slope per episode.
//! y = v / Ω ≈ q (1 − a_e x) with x = T − J Ω̇ and a slope a_e of each episode's own (a run of
//! at most EPISODE frames with |T| ≤ TMAX, no WSP, above 5 m/s), so that the rail's level may
//! change between episodes. The intercept q is common. Prints per seed and axle the error
//! against the truth at checkpoints and the episodes' count.
//! `cargo run --release -p lab --bin zero_torque -- line 2,3,4,5,6`.

use rayon::prelude::*;
use std::collections::VecDeque;
use vehicle_model::longitudinal::Equipment;
use vehicle_model::onboard::{GROUND_SPEED_CHANNEL, omega_channel, torque_channel, wsp_channel};
use vehicle_model::*;

const CHECKPOINTS: [f64; 4] = [60.0, 120.0, 300.0, 450.0];
const HALF: usize = 100;

/// One frame: time, radar speed, and per axle (spin, torque, WSP).
type Reading = (f64, Option<f64>, [Option<(f64, f64, f64)>; 4]);

#[derive(Clone, Copy, Default)]
struct Episode {
    n: f64,
    x: f64,
    y: f64,
    xx: f64,
    xy: f64,
}

#[derive(Clone, Copy, Default)]
struct Fit {
    wb: f64,
    w: f64,
    wbb: f64,
    episodes: u32,
}

impl Fit {
    fn close(&mut self, e: &Episode, min_weight: f64) {
        if e.n < 50.0 || e.xx <= 0.0 {
            return;
        }
        let w = e.n - e.x * e.x / e.xx;
        if w < min_weight {
            return;
        }
        let b = (e.y - e.x * e.xy / e.xx) / w;
        self.wb += w * b;
        self.w += w;
        self.wbb += w * b * b;
        self.episodes += 1;
    }
    fn q(&self) -> f64 {
        self.wb / self.w
    }
    fn sd(&self) -> f64 {
        let mean = self.q();
        let var = (self.wbb / self.w - mean * mean).max(0.0);
        (var / f64::from(self.episodes.max(1))).sqrt()
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (route, seeds) = lab::route_and_seeds(&args);
    let route = lab::route_with_env_creep_law(route);
    let t_max = lab::env_number("TMAX", 1500.0);
    let episode_frames = lab::env_number("EPISODE", 3000.0);
    let min_weight = lab::env_number("MINW", 20.0);
    let use_rate = lab::env_number("RATE", 1.0) != 0.0;
    let j = Equipment::standard().spin_inertia;
    let rows: Vec<String> = seeds
        .par_iter()
        .map(|&seed| {
            let mut sim = lab::onboard_simulation(&route, seed);
            let truth = lab::radius_in_radar_units(&sim);
            let mut fits = [Fit::default(); N_WHEELSETS];
            let mut open = [Episode::default(); N_WHEELSETS];
            let mut errors = [[f64::NAN; CHECKPOINTS.len()]; N_WHEELSETS];
            let mut next = 0;
            let mut buf: VecDeque<Reading> = VecDeque::new();
            for s in sim.by_ref() {
                let f = s.frame();
                let v = f.channel(GROUND_SPEED_CHANNEL).filter(|v| *v >= 5.0);
                let axles = Wheelset::ALL.map(|w| {
                    match (
                        f.channel(omega_channel(w)),
                        f.channel(torque_channel(w)),
                        f.channel(wsp_channel(w)),
                    ) {
                        (Some(o), Some(t), Some(p)) => Some((o, t, p)),
                        _ => None,
                    }
                });
                buf.push_back((s.t, v, axles));
                if buf.len() > 2 * HALF + 1 {
                    buf.pop_front();
                }
                if buf.len() == 2 * HALF + 1 {
                    let (_, v0, a0) = buf[HALF];
                    let (ta, _, aa) = buf[0];
                    let (tb, _, ab) = buf[2 * HALF];
                    for w in Wheelset::ALL {
                        let i = w.index();
                        let sample = match (v0, a0[i], aa[i], ab[i]) {
                            (Some(v), Some((o, t, p)), Some((oa, _, _)), Some((ob, _, _)))
                                if p == 0.0 && t.abs() <= t_max && o > 0.0 =>
                            {
                                let rate = if use_rate { (ob - oa) / (tb - ta) } else { 0.0 };
                                Some((t - j[i] * rate, v / o))
                            }
                            _ => None,
                        };
                        let e = &mut open[i];
                        match sample {
                            Some((x, y)) => {
                                e.n += 1.0;
                                e.x += x;
                                e.y += y;
                                e.xx += x * x;
                                e.xy += x * y;
                                if e.n >= episode_frames {
                                    fits[i].close(e, min_weight);
                                    *e = Episode::default();
                                }
                            }
                            None => {
                                fits[i].close(e, min_weight);
                                *e = Episode::default();
                            }
                        }
                    }
                }
                if next < CHECKPOINTS.len() && s.t >= CHECKPOINTS[next] {
                    for w in Wheelset::ALL {
                        let i = w.index();
                        errors[i][next] = fits[i].q() / truth[i] - 1.0;
                    }
                    next += 1;
                }
            }
            let mut out = String::new();
            for w in Wheelset::ALL {
                let i = w.index();
                let cols: Vec<String> = errors[i].iter().map(|e| format!("{e:+.1e}")).collect();
                let end = fits[i].q() / truth[i] - 1.0;
                out.push_str(&format!(
                    "| {seed} | {} | {} | {end:+.1e} | {:.1e} | {} | {:.0} |\n",
                    w.name(),
                    cols.join(" | "),
                    fits[i].sd() / truth[i],
                    fits[i].episodes,
                    fits[i].w
                ));
            }
            out
        })
        .collect();
    println!("|x| ≤ {t_max} N m, episodes ≤ {episode_frames} frames, rate {use_rate}");
    println!(
        "| seed | axle | 60 s | 120 s | 300 s | 450 s | end | sd | episodes | weight |\n|---|---|---|---|---|---|---|---|---|---|"
    );
    for r in rows {
        print!("{r}");
    }
}
