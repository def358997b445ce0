//! Experiment: the longitudinal estimation (`estimator::longitudinal`) on a route with the
//! onboard sensor set, over seeds: per axle F_x's R² and rms error and ξ̄_x's rms error while
//! braking or in traction above 5 m/s (ξ̄_x once the axle is calibrated), how honest their σ
//! are (rms of error / σ, and F_x beyond 2 σ in the 0.3 s after each torque step), the fitted
//! torque gains and resistance scale against the truth, and the radar's scale after 5 km and
//! at the end. Run with
//! `cargo run --release -p lab --bin longitudinal -- line 2,3,4,5,6` (`CREEP_LAW=polach2005`
//! for the other creep law).

use estimator::calibration::{CalibrationSettings, RadiusCalibration};
use estimator::longitudinal::{LongitudinalEstimator, LongitudinalSettings};
use estimator::score::fit;
use rayon::prelude::*;
use vehicle_model::*;

/// A change of the applied torque within one frame that counts as a torque step (N m).
const STEP_TORQUE: f64 = 500.0;
/// How long after a torque step its transient is scored apart (s).
const STEP_WINDOW_S: f64 = 0.3;
/// |applied torque| above which an axle counts as braking or in traction (N m).
const LOADED_TORQUE: f64 = 100.0;

/// Frames per window of the Wiener bound.
const WIENER_WINDOW: usize = 1024;

/// The smallest mean-square error (per frame) with which any linear estimator, causal or not,
/// recovers the detrended signal `x` from its samples in white noise of σ `noise`:
/// Σ_k S_k N / (S_k + N) / n over the periodogram S_k (smoothed over 5 bins), N = σ². Also
/// the mean of `x`.
fn wiener_mse(x: &[f64], noise: f64) -> (f64, f64) {
    let n = x.len();
    let nf = n as f64;
    let mean = x.iter().sum::<f64>() / nf;
    // Remove the line through the window: the trend is what any filter follows.
    let tm = (nf - 1.0) / 2.0;
    let slope = x
        .iter()
        .enumerate()
        .map(|(k, v)| (k as f64 - tm) * (v - mean))
        .sum::<f64>()
        / x.iter()
            .enumerate()
            .map(|(k, _)| (k as f64 - tm).powi(2))
            .sum::<f64>();
    let d: Vec<f64> = x
        .iter()
        .enumerate()
        .map(|(k, v)| v - mean - slope * (k as f64 - tm))
        .collect();
    let periodogram: Vec<f64> = (0..n)
        .map(|f| {
            let (mut re, mut im) = (0.0, 0.0);
            for (k, v) in d.iter().enumerate() {
                let a = -2.0 * std::f64::consts::PI * (f * k % n) as f64 / nf;
                re += v * a.cos();
                im += v * a.sin();
            }
            (re * re + im * im) / nf
        })
        .collect();
    let n0 = noise * noise;
    let mse = (0..n)
        .map(|f| {
            let s = (0..5)
                .map(|j| periodogram[(f + n + j - 2) % n])
                .sum::<f64>()
                / 5.0;
            s * n0 / (s + n0)
        })
        .sum::<f64>()
        / nf;
    (mse, mean)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (route, seeds) = lab::route_and_seeds(&args);
    // CREEP_LAW=polach2005 runs the route under the other creep-law preset (MODEL.md §12).
    let route = lab::route_with_env_creep_law(route);
    let settings = LongitudinalSettings {
        force_walk_sd: lab::env_number("FORCE_WALK", LongitudinalSettings::default().force_walk_sd),
        protection_walk_sd: lab::env_number(
            "PROTECTION_WALK",
            LongitudinalSettings::default().protection_walk_sd,
        ),
        gradient_walk_sd: lab::env_number(
            "GRADIENT_WALK",
            LongitudinalSettings::default().gradient_walk_sd,
        ),
        force_rate_walk_sd: lab::env_number(
            "RATE_WALK",
            LongitudinalSettings::default().force_rate_walk_sd,
        ),
        ..LongitudinalSettings::default()
    };
    let rows: Vec<String> = seeds
        .par_iter()
        .map(|&seed| {
            let params = VehicleParams::ward2011();
            let mut sim = lab::onboard_simulation(&route, seed);
            let errors = *sim.sensor_errors().unwrap();
            let radius = sim.dynamics().radius();
            let r0 = params.geometry.rolling_radius;
            let mut c = RadiusCalibration::new(CalibrationSettings::default());
            let mut l = LongitudinalEstimator::new(&params, settings);
            let mut fx = vec![(Vec::new(), Vec::new(), Vec::new()); N_WHEELSETS];
            let mut xi = vec![(Vec::new(), Vec::new(), Vec::new()); N_WHEELSETS];
            let mut scale_5km = None;
            let mut calm_parts = (0.0, 0.0, 0usize);
            let mut speed_bound = [(0.0, 0usize); N_WHEELSETS];
            // The trailing axle FF's true spin in the current calm braking window, for the
            // Wiener bound.
            let mut window: Vec<f64> = Vec::new();
            let mut bound = (0.0, 0.0, 0usize);
            let mut last_wsp = [f64::NEG_INFINITY; N_WHEELSETS];
            // Each axle's true torque at the previous frame and the time of its last step of
            // more than STEP_TORQUE; frames scored within STEP_WINDOW_S after one, and of
            // those beyond 2 σ.
            let mut last_torque = [f64::NAN; N_WHEELSETS];
            let mut last_step = [f64::NEG_INFINITY; N_WHEELSETS];
            let mut after_step = [(0usize, 0usize); N_WHEELSETS];
            let mut calm = [(0.0, 0usize, 0.0, 0usize); N_WHEELSETS];
            let radar_k = 1.0 + errors.radar_scale;
            let (mut sv, mut so, mut nd) = (0.0, 0.0, 0usize);
            let mut acc_resid = 0.0;
            for s in sim.by_ref() {
                let frame = s.frame();
                c.update(&frame);
                let q = Wheelset::ALL.map(|w| c.ratio(w));
                let Some(lt) = s.truth.longitudinal else { continue };
                let gradient = std::env::var("NO_GRADIENT").is_err().then_some(lt.gradient);
                let out = l.update(&frame, &q, gradient);
                if let Some(a) = frame.channel(vehicle_model::onboard::LONGITUDINAL_ACCELERATION_CHANNEL) {
                    acc_resid += a - lt.acceleration - 9.81 * lt.gradient;
                }
                if scale_5km.is_none() && lt.distance >= 5000.0 {
                    scale_5km = Some(l.speed_scale());
                }
                if s.t < 2.0 || s.speed < 5.0 {
                    continue;
                }
                if let (Some((v, _)), Some((o, _))) = (l.speed(), l.spin(Wheelset::FF)) {
                    if std::env::var("TRACE").is_ok() && s.seq % 500 == 0 {
                        eprintln!(
                            "{:.1} dOabs {:+.4} sdO {:.4} tach {:+.4} resid {:+.4} grad {:+.4} V {:.2} a {:+.3} dv {:+.1e} dO {:+.1e} T {:.0} Fx {:.0}/{:.0} xi {:+.1e}/{:+.1e}",
                            s.t,
                            o - lt.omega[0],
                            l.spin(Wheelset::FF).unwrap().1,
                            frame.channel(vehicle_model::onboard::omega_channel(Wheelset::FF)).unwrap() - lt.omega[0],
                            std::mem::take(&mut acc_resid) / 500.0,
                            lt.gradient,
                            s.speed,
                            lt.acceleration,
                            v / (radar_k * s.speed) - 1.0,
                            o / lt.omega[0] - 1.0,
                            lt.torque[0],
                            out[0].force,
                            lt.longitudinal_force[0],
                            out[0].creepage,
                            lt.mean_creepage_x[0]
                        );
                    }
                    sv += (v / (radar_k * s.speed) - 1.0).powi(2);
                    so += (o / lt.omega[0] - 1.0).powi(2);
                    nd += 1;
                }
                for w in Wheelset::ALL {
                    let i = w.index();
                    if lt.protection_active[i] {
                        last_wsp[i] = s.t;
                    }
                    if (lt.torque[i] - last_torque[i]).abs() > STEP_TORQUE {
                        last_step[i] = s.t;
                    }
                    last_torque[i] = lt.torque[i];
                    if lt.torque[i].abs() < LOADED_TORQUE {
                        continue;
                    }
                    let e = out[i];
                    if let (true, Some((v, sd))) = (e.creepage.is_finite(), l.speed()) {
                        speed_bound[i].0 += (sd / v).powi(2);
                        speed_bound[i].1 += 1;
                    }
                    if i == 0 {
                        if s.t - last_wsp[i] > 1.0 {
                            window.push(lt.omega[0]);
                            if window.len() == WIENER_WINDOW {
                                let (mse, mean) = wiener_mse(&window, 0.02);
                                bound.0 += mse;
                                bound.1 += mean;
                                bound.2 += 1;
                                window.clear();
                            }
                        } else {
                            window.clear();
                        }
                    }
                    if let (true, Some((v, _)), Some((o, _))) =
                        (s.t - last_wsp[i] > 1.0 && i == 0, l.speed(), l.spin(w))
                    {
                        calm_parts.0 += (v / (radar_k * s.speed) - 1.0).powi(2);
                        calm_parts.1 += (o / lt.omega[0] - 1.0).powi(2);
                        calm_parts.2 += 1;
                    }
                    if s.t - last_wsp[i] > 1.0 {
                        if e.creepage.is_finite() {
                            calm[i].0 += (e.creepage - lt.mean_creepage_x[i]).powi(2);
                            calm[i].1 += 1;
                        }
                        if e.force.is_finite() {
                            calm[i].2 += (e.force - lt.longitudinal_force[i]).powi(2);
                            calm[i].3 += 1;
                        }
                    }
                    if e.force.is_finite() && s.t - last_step[i] <= STEP_WINDOW_S {
                        after_step[i].0 += 1;
                        if (e.force - lt.longitudinal_force[i]).abs() > 2.0 * e.force_sd {
                            after_step[i].1 += 1;
                        }
                    }
                    if e.force.is_finite() {
                        fx[i].0.push(e.force);
                        fx[i].1.push(lt.longitudinal_force[i]);
                        fx[i].2.push(e.force_sd);
                    }
                    if e.creepage.is_finite() {
                        xi[i].0.push(e.creepage);
                        xi[i].1.push(lt.mean_creepage_x[i]);
                        xi[i].2.push(e.creepage_sd);
                    }
                }
            }
            let z = |(e, t, sd): &(Vec<f64>, Vec<f64>, Vec<f64>)| {
                let n = e.len().max(1) as f64;
                (e.iter().zip(t).zip(sd).map(|((e, t), s)| ((e - t) / s).powi(2)).sum::<f64>() / n)
                    .sqrt()
            };
            let mut out = String::new();
            for w in Wheelset::ALL {
                let i = w.index();
                let f = fit(&fx[i].0, &fx[i].1);
                let x = fit(&xi[i].0, &xi[i].1);
                let g = l.torque_gain(w);
                // The fit learns the true torque over the reading at the nominal radius: the
                // force is c T / r_w = (c r0 / r_w) T / r0.
                let truth_gain = r0 / (radius[i] * (1.0 + errors.torque_gain[i]));
                out.push_str(&format!(
                    "| {seed} | {} | {:.4} | {:.0} | {:.2} | {} | {:.1e} | {:.2} | {:+.4} ± {:.4} ({:+.1} sd) |\n",
                    w.name(),
                    f.r2,
                    f.rms_error,
                    z(&fx[i]),
                    x.n,
                    x.rms_error,
                    z(&xi[i]),
                    g.value - truth_gain,
                    g.sd,
                    (g.value - truth_gain) / g.sd,
                ));
            }
            let r = l.resistance_scale();
            for w in Wheelset::ALL {
                let (n, beyond) = after_step[w.index()];
                out.push_str(&format!(
                    "| {seed} | {} within {STEP_WINDOW_S} s after a torque step of more than {STEP_TORQUE} N m: F_x beyond 2 σ {:.1} % of {n} frames |\n",
                    w.name(),
                    100.0 * beyond as f64 / n.max(1) as f64,
                ));
            }
            for w in Wheelset::ALL {
                let (sum, n) = speed_bound[w.index()];
                if n > 0 {
                    out.push_str(&format!(
                        "| {seed} | {}: the speed filter's own σ_v / v over the scored ξ̄_x frames, rms {:.1e}: the radar and accelerometer's bound on ξ̄_x in braking |\n",
                        w.name(),
                        (sum / n as f64).sqrt()
                    ));
                }
            }
            if bound.2 > 0 {
                let n = bound.2 as f64;
                out.push_str(&format!(
                    "| {seed} | FF calm braking: Wiener bound of the spin from the tachometer alone {:.1e} relative ({} windows of {WIENER_WINDOW}) |\n",
                    (bound.0 / n).sqrt() / (bound.1 / n),
                    bound.2
                ));
            }
            out.push_str(&format!(
                "| {seed} | FF calm: speed {:.1e} spin {:.1e} |\n",
                (calm_parts.0 / calm_parts.2.max(1) as f64).sqrt(),
                (calm_parts.1 / calm_parts.2.max(1) as f64).sqrt()
            ));
            for w in Wheelset::ALL {
                let c = calm[w.index()];
                out.push_str(&format!(
                    "| {seed} | {} without WSP in the last second: ξ̄_x rms {:.1e} ({} frames), F_x rms {:.0} N ({} frames) |\n",
                    w.name(),
                    (c.0 / c.1.max(1) as f64).sqrt(),
                    c.1,
                    (c.2 / c.3.max(1) as f64).sqrt(),
                    c.3
                ));
            }
            out.push_str(&format!(
                "| {seed} | relative rms: speed {:.1e}, FF spin {:.1e} |\n",
                (sv / nd.max(1) as f64).sqrt(),
                (so / nd.max(1) as f64).sqrt()
            ));
            let radar = |s: Option<estimator::longitudinal::SpeedScale>| {
                s.map_or("-".to_string(), |s| {
                    format!(
                        "{:+.1e} ± {:.1e}",
                        s.scale - (1.0 + errors.radar_scale),
                        s.sd
                    )
                })
            };
            out.push_str(&format!(
                "| {seed} | resistance {:+.3} ± {:.3}; radar scale error after 5 km {}, at the end {}; {} blocks |\n",
                r.value - 1.0,
                r.sd,
                radar(scale_5km.flatten()),
                radar(l.speed_scale()),
                l.fitted_blocks()
            ));
            out
        })
        .collect();
    println!("settings: {settings:?}");
    println!(
        "| seed | axle | F_x R² | F_x rms N | F_x err/σ | ξ̄_x frames | ξ̄_x rms | ξ̄_x err/σ | gain error |\n|---|---|---|---|---|---|---|---|---|"
    );
    for r in rows {
        print!("{r}");
    }
}
