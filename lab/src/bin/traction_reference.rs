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
//! σ_v / v. And how the motored axle's error falls when K consecutive windows of one
//! uninterrupted stretch are averaged (K = 1, 5, 25: 0.2, 1 and 5 s), the rms about the
//! run's mean as before: whether judging a cruising axle over more than one window would
//! shrink the creepage's error, or whether it is slow (the speed's, the radius's). And the
//! motored bogie's summed F_x (RF + RR) against the truth in the same windows: its
//! window-mean error's mean and rms, beside the rms of the σ the estimator states for it
//! (`bogie_force_sd`), for the other coordinate of the bogie's point. And the motored
//! axle's error split into its two parts, each window's mean as an rms about the run's mean:
//! the spin part Ω̂ / Ω − 1 beside the raw tachometer's own Ω_meas / Ω − 1 (the most a filter
//! of that tachometer alone could reach), and the speed part v̂ / V − 1 beside the trailer
//! axle's tachometer at its calibrated radius, Ω_meas q / V − 1 (what a free-rolling trailer
//! would offer the speed filter as a measurement). And the motored axle's error once each
//! window's mean is corrected by a constant linear combination of the trailers' tachometer
//! speeds less the speed filter's (what a train observes), with least-squares weights fitted
//! against the truth on the seed (a bound), or held from other seeds (`OWN_WEIGHT`,
//! `OTHER_WEIGHT`, `OWN_ALONE_WEIGHT`). `CREEP_LAW=polach2005 SCHEDULE=wet cargo run
//! --release -p lab --bin traction_reference -- line 2,3`.

use rayon::prelude::*;
use vehicle_model::*;

const LOADED_TORQUE: f64 = 100.0;
const WINDOW_FRAMES: u32 = 200;

/// Window means of one (motored, trailer) pair.
#[derive(Default)]
struct Windows {
    alone: Vec<f64>,
    /// The stretch (uninterrupted usable time) of each window in `alone`.
    stretch: Vec<u32>,
    difference: Vec<f64>,
    stated_sd2: f64,
    /// The motored bogie's summed F_x error, each window's mean (N).
    bogie_force: Vec<f64>,
    bogie_sd2: f64,
    speed_sd2: f64,
    frames: u64,
    spin: Vec<f64>,
    speed: Vec<f64>,
    raw_spin: Vec<f64>,
    raw_trailer_speed: Vec<f64>,
    /// The other trailer axle's tachometer speed part, NaN where it drove or braked, or was
    /// not calibrated, in some frame of the window.
    raw_other_trailer_speed: Vec<f64>,
}

/// The running window's sums of the error's parts (relative errors, summed over frames).
#[derive(Default)]
struct PartSums {
    /// Ω̂ / Ω − 1 of the motored axle.
    spin: f64,
    /// v̂ / V − 1.
    speed: f64,
    /// Ω_meas / Ω − 1 of the motored axle's tachometer.
    raw_spin: f64,
    /// Ω_meas q / V − 1 of the pair's trailer.
    trailer_speed: f64,
    /// Ω_meas q / V − 1 of the other trailer.
    other_trailer_speed: f64,
    /// Whether the other trailer drove, braked or was uncalibrated in some frame.
    other_not_free: bool,
}

fn rms_about_mean(x: &[f64]) -> f64 {
    let n = x.len().max(1) as f64;
    let mean = x.iter().sum::<f64>() / n;
    (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt()
}

/// The rms about `x`'s mean of the means of K consecutive values of one stretch.
fn rms_of_pooled(x: &[f64], stretch: &[u32], k: usize) -> (f64, usize) {
    let n = x.len().max(1) as f64;
    let mean = x.iter().sum::<f64>() / n;
    let mut pooled = Vec::new();
    let mut start = 0;
    while start < x.len() {
        let end = start
            + stretch[start..]
                .iter()
                .take_while(|&&r| r == stretch[start])
                .count();
        for chunk in x[start..end].chunks_exact(k) {
            pooled.push(chunk.iter().sum::<f64>() / k as f64 - mean);
        }
        start = end;
    }
    let m = pooled.len().max(1) as f64;
    (
        (pooled.iter().map(|v| v * v).sum::<f64>() / m).sqrt(),
        pooled.len(),
    )
}

/// Weights held from other seeds instead of fitted: `OWN_WEIGHT` for the pair's own trailer
/// alone; `OWN_WEIGHT` and `OTHER_WEIGHT` for both.
fn held_weights(m: usize) -> Option<Vec<f64>> {
    let own = lab::env_option("OWN_WEIGHT")?;
    match m {
        1 => Some(vec![lab::env_option("OWN_ALONE_WEIGHT").unwrap_or(own)]),
        2 => Some(vec![own, lab::env_option("OTHER_WEIGHT").unwrap_or(0.0)]),
        _ => Some(vec![]),
    }
}

/// The least rms about its mean of `y − Σ a_i x_i` over the windows `keep` marks, with
/// the weights a fitted there (least squares, all series centred): how far a constant
/// linear correction of the motored axle's creepage by the observable differences x_i
/// (a trailer tachometer's speed less the speed filter's) could take its error. The
/// weights use the truth, so this is a bound for such a correction, not a setting; with
/// [`held_weights`] set, the rms with those weights (chosen on other seeds).
/// Returns (rms, weights, windows). At most two series.
fn fused_residual(y: &[f64], xs: &[&Vec<f64>], keep: &[bool]) -> (f64, Vec<f64>, usize) {
    let idx: Vec<usize> = (0..y.len()).filter(|&k| keep[k]).collect();
    let n = idx.len();
    if n < 2 {
        return (f64::NAN, vec![f64::NAN; xs.len()], n);
    }
    let centred = |v: &[f64]| {
        let mean = idx.iter().map(|&k| v[k]).sum::<f64>() / n as f64;
        idx.iter().map(|&k| v[k] - mean).collect::<Vec<f64>>()
    };
    let yc = centred(y);
    let xc: Vec<Vec<f64>> = xs.iter().map(|x| centred(x)).collect();
    let m = xc.len();
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
    // The normal equations, one or two weights (Cramer's rule).
    let g = |i: usize, j: usize| dot(&xc[i], &xc[j]);
    let c = |i: usize| dot(&xc[i], &yc);
    let held = held_weights(m);
    let weights: Vec<f64> = match (held, m) {
        (Some(w), _) => w,
        (None, m) => match m {
            0 => vec![],
            1 => vec![c(0) / g(0, 0)],
            2 => {
                let det = g(0, 0) * g(1, 1) - g(0, 1) * g(1, 0);
                vec![
                    (c(0) * g(1, 1) - g(0, 1) * c(1)) / det,
                    (g(0, 0) * c(1) - g(1, 0) * c(0)) / det,
                ]
            }
            _ => unimplemented!("at most two trailers"),
        },
    };
    let residual: Vec<f64> = (0..n)
        .map(|k| yc[k] - (0..m).map(|i| weights[i] * xc[i][k]).sum::<f64>())
        .collect();
    ((dot(&residual, &residual) / n as f64).sqrt(), weights, n)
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
            let mut parts = [PartSums::default(), PartSums::default()];
            let mut bogie_sum = [0.0f64; 2];
            let mut stretch = [0u32; 2];
            for s in sim.by_ref() {
                let Some((_, q, est)) = estimation.step(&s) else { continue };
                let Some(lt) = s.truth.longitudinal else { continue };
                let filtered_speed = estimation.longitudinal.speed();
                for (p, &(m, t)) in pairs.iter().enumerate() {
                    let (mi, ti) = (m.index(), t.index());
                    let filtered_spin = estimation.longitudinal.spin(m);
                    let trailer_radius = q[ti].filter(|r| r.is_calibrated());
                    let usable = s.speed >= 5.0
                        && lt.curvature.abs() <= 2e-4
                        && lt.torque[mi] > LOADED_TORQUE
                        && !lt.protection_active[mi]
                        && lt.torque[ti].abs() < LOADED_TORQUE
                        && trailer_radius.is_some()
                        && filtered_spin.is_some()
                        && filtered_speed.is_some()
                        && est[mi].creepage.is_finite()
                        && est[ti].creepage.is_finite();
                    if !usable {
                        if sums[p].2 > 0 || out[p].stretch.last() == Some(&stretch[p]) {
                            stretch[p] += 1;
                        }
                        sums[p] = (0.0, 0.0, 0);
                        parts[p] = PartSums::default();
                        bogie_sum[p] = 0.0;
                        continue;
                    }
                    let (Some(r), Some((om, _)), Some((v, speed_sd))) =
                        (trailer_radius, filtered_spin, filtered_speed)
                    else {
                        unreachable!("checked in usable")
                    };
                    let alone = est[mi].creepage - lt.mean_creepage_x[mi];
                    let difference = (est[mi].creepage - est[ti].creepage)
                        - (lt.mean_creepage_x[mi] - lt.mean_creepage_x[ti]);
                    sums[p].0 += alone;
                    sums[p].1 += difference;
                    sums[p].2 += 1;
                    // A trailer's tachometer at its calibrated radius, as a speed: Ω q / V − 1.
                    let tachometer_speed =
                        |w: Wheelset, radius: f64| s.channels[onboard::omega_channel(w)] * radius / s.speed - 1.0;
                    let part = &mut parts[p];
                    part.spin += om / lt.omega[mi] - 1.0;
                    part.speed += v / s.speed - 1.0;
                    part.raw_spin += s.channels[onboard::omega_channel(m)] / lt.omega[mi] - 1.0;
                    part.trailer_speed += tachometer_speed(t, r.radius);
                    let o = pairs[1 - p].1;
                    match q[o.index()] {
                        Some(r) if r.is_calibrated() && lt.torque[o.index()].abs() < LOADED_TORQUE => {
                            part.other_trailer_speed += tachometer_speed(o, r.radius);
                        }
                        _ => part.other_not_free = true,
                    }
                    let (rf, rr) = (Wheelset::RF.index(), Wheelset::RR.index());
                    bogie_sum[p] += est[rf].force + est[rr].force
                        - lt.longitudinal_force[rf]
                        - lt.longitudinal_force[rr];
                    out[p].bogie_sd2 += estimation.longitudinal.bogie_force_sd()[1].powi(2);
                    out[p].stated_sd2 += est[mi].creepage_sd.powi(2);
                    out[p].speed_sd2 += (speed_sd / v).powi(2);
                    out[p].frames += 1;
                    if sums[p].2 == WINDOW_FRAMES {
                        let n = f64::from(WINDOW_FRAMES);
                        out[p].alone.push(sums[p].0 / n);
                        out[p].stretch.push(stretch[p]);
                        out[p].bogie_force.push(bogie_sum[p] / n);
                        bogie_sum[p] = 0.0;
                        out[p].difference.push(sums[p].1 / n);
                        let part = std::mem::take(&mut parts[p]);
                        out[p].spin.push(part.spin / n);
                        out[p].speed.push(part.speed / n);
                        out[p].raw_spin.push(part.raw_spin / n);
                        out[p].raw_trailer_speed.push(part.trailer_speed / n);
                        out[p].raw_other_trailer_speed.push(if part.other_not_free {
                            f64::NAN
                        } else {
                            part.other_trailer_speed / n
                        });
                        sums[p] = (0.0, 0.0, 0);
                    }
                }
            }
            let cells: Vec<String> = pairs
                .iter()
                .zip(&out)
                .map(|((m, t), w)| {
                    let n = w.frames.max(1) as f64;
                    let pooled: Vec<String> = [5, 25]
                        .iter()
                        .map(|&k| {
                            let (rms, m) = rms_of_pooled(&w.alone, &w.stretch, k);
                            format!("{rms:.2e} over {k} windows ({m})")
                        })
                        .collect();
                    let d_own: Vec<f64> = w.raw_trailer_speed.iter().zip(&w.speed).map(|(t, v)| t - v).collect();
                    let d_other: Vec<f64> = w.raw_other_trailer_speed.iter().zip(&w.speed).map(|(t, v)| t - v).collect();
                    let one = fused_residual(&w.alone, &[&d_own], &vec![true; w.alone.len()]);
                    let both_usable: Vec<bool> = d_other.iter().map(|d| d.is_finite()).collect();
                    let two = fused_residual(&w.alone, &[&d_own, &d_other], &both_usable);
                    let alone_there = fused_residual(&w.alone, &[], &both_usable);
                    format!(
                        "{} against {}: with the trailers' tachometers as speed measurements ({}) {:.2e} with {}'s ({:+.2}), {:.2e} with both ({} windows, {:.2e} without; weights {:+.2} {:+.2}); spin part {:.2e} (raw tachometer {:.2e}), speed part {:.2e} (trailer's tachometer {:.2e}); {} windows, window-mean error {:.2e} alone ({}), {:.2e} less the trailer; stated σ {:.2e} (speed's part {:.2e})",
                        m.name(),
                        t.name(),
                        if held_weights(1).is_some() { "weights held" } else { "weights fitted to the truth" },
                        one.0,
                        t.name(),
                        one.1[0],
                        two.0,
                        two.2,
                        alone_there.0,
                        two.1.first().copied().unwrap_or(f64::NAN),
                        two.1.get(1).copied().unwrap_or(f64::NAN),
                        rms_about_mean(&w.spin),
                        rms_about_mean(&w.raw_spin),
                        rms_about_mean(&w.speed),
                        rms_about_mean(&w.raw_trailer_speed),
                        w.alone.len(),
                        rms_about_mean(&w.alone),
                        pooled.join(", "),
                        rms_about_mean(&w.difference),
                        (w.stated_sd2 / n).sqrt(),
                        (w.speed_sd2 / n).sqrt()
                    )
                })
                .collect();
            let b = &out[0];
            let n = b.bogie_force.len().max(1) as f64;
            let mean = b.bogie_force.iter().sum::<f64>() / n;
            let rms = (b.bogie_force.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
            format!(
                "seed {seed}: {}; the rear bogie's summed F_x in {}'s windows: error mean {mean:+.0} N, rms {rms:.0} N, stated σ {:.0} N rms",
                cells.join("; "),
                pairs[0].0.name(),
                (b.bogie_sd2 / b.frames.max(1) as f64).sqrt()
            )
        })
        .collect();
    for r in rows {
        println!("{r}");
    }
}
