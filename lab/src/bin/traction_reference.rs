//! Experiment: what limits a driving axle's creepage at a cruising force, and what a
//! free-rolling trailer axle would take away. Over 0.2 s windows (the monitor's) in which a
//! motored axle drives (true torque > 100 N m, no WSP) and a trailer axle rolls free
//! (|torque| < 100 N m, its radius calibrated), above 5 m/s on straight track: the rms of the
//! window's mean error of
//! - the motored axle's ξ̄_x as the estimator gives it (at the nominal radius, its constant
//!   offset r0 / q_w − 1 removed: the mean error over the run), and of
//! - the same less the trailer axle's ξ̄_x, against the true difference: the speed's error is
//!   common to both and cancels,
//!
//! beside the rms σ the estimator states for the motored axle's ξ̄_x, and its speed part
//! σ_v / v. `CREEP_LAW=polach2005 SCHEDULE=wet cargo run --release -p lab --bin
//! traction_reference -- line 2,3`.

use rayon::prelude::*;
use vehicle_model::*;

const LOADED_TORQUE: f64 = 100.0;
const WINDOW_FRAMES: u32 = 200;

/// Window means of one (motored, trailer) pair.
#[derive(Default)]
struct Windows {
    alone: Vec<f64>,
    difference: Vec<f64>,
    stated_sd2: f64,
    speed_sd2: f64,
    frames: u64,
}

fn rms_about_mean(x: &[f64]) -> f64 {
    let n = x.len().max(1) as f64;
    let mean = x.iter().sum::<f64>() / n;
    (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (route, seeds) = lab::route_and_seeds(&args);
    let route = lab::route_with_env_schedule(lab::route_with_env_creep_law(route));
    let rows: Vec<String> = seeds
        .par_iter()
        .map(|&seed| {
            let params = VehicleParams::ward2011();
            let mut sim = lab::onboard_simulation(&route, seed);
            let mut estimation = lab::OnboardEstimation::new(&params);
            // Pairs (RF, FF) and (RR, FR); per pair the running window's sums.
            let pairs = [(Wheelset::RF, Wheelset::FF), (Wheelset::RR, Wheelset::FR)];
            let mut out = [Windows::default(), Windows::default()];
            let mut sums = [(0.0f64, 0.0f64, 0u32); 2];
            for s in sim.by_ref() {
                let Some((_, q, est)) = estimation.step(&s) else { continue };
                let Some(lt) = s.truth.longitudinal else { continue };
                for (p, &(m, t)) in pairs.iter().enumerate() {
                    let (mi, ti) = (m.index(), t.index());
                    let usable = s.speed >= 5.0
                        && lt.curvature.abs() <= 2e-4
                        && lt.torque[mi] > LOADED_TORQUE
                        && !lt.protection_active[mi]
                        && lt.torque[ti].abs() < LOADED_TORQUE
                        && q[ti].is_some_and(|r| r.is_calibrated())
                        && est[mi].creepage.is_finite()
                        && est[ti].creepage.is_finite();
                    if !usable {
                        sums[p] = (0.0, 0.0, 0);
                        continue;
                    }
                    let alone = est[mi].creepage - lt.mean_creepage_x[mi];
                    let difference = (est[mi].creepage - est[ti].creepage)
                        - (lt.mean_creepage_x[mi] - lt.mean_creepage_x[ti]);
                    sums[p].0 += alone;
                    sums[p].1 += difference;
                    sums[p].2 += 1;
                    out[p].stated_sd2 += est[mi].creepage_sd.powi(2);
                    if let Some((v, sd)) = estimation.longitudinal.speed() {
                        out[p].speed_sd2 += (sd / v).powi(2);
                    }
                    out[p].frames += 1;
                    if sums[p].2 == WINDOW_FRAMES {
                        let n = f64::from(WINDOW_FRAMES);
                        out[p].alone.push(sums[p].0 / n);
                        out[p].difference.push(sums[p].1 / n);
                        sums[p] = (0.0, 0.0, 0);
                    }
                }
            }
            let cells: Vec<String> = pairs
                .iter()
                .zip(&out)
                .map(|((m, t), w)| {
                    let n = w.frames.max(1) as f64;
                    format!(
                        "{} against {}: {} windows, window-mean error {:.2e} alone, {:.2e} less the trailer; stated σ {:.2e} (speed's part {:.2e})",
                        m.name(),
                        t.name(),
                        w.alone.len(),
                        rms_about_mean(&w.alone),
                        rms_about_mean(&w.difference),
                        (w.stated_sd2 / n).sqrt(),
                        (w.speed_sd2 / n).sqrt()
                    )
                })
                .collect();
            format!("seed {seed}: {}", cells.join("; "))
        })
        .collect();
    for r in rows {
        println!("{r}");
    }
}
