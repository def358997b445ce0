//! Experiment: why the longitudinal evidence leaves a window `ambiguous`. The estimator's
//! calibration and longitudinal estimation, then `adhesion_monitor::longitudinal` (from a cold
//! start) on a route under the environment's `SCHEDULE` and `CREEP_LAW`. For every axle-window
//! judged `ambiguous` on straight track: its mean |F_x| (bins of 0.5 kN), whether the axle's
//! creepage came with the law's offset (a motored axle: such a verdict may not hold low), and
//! which levels the window's tempered losses hold within the margin; beside, the windows of
//! the same bins judged otherwise. Also the mean σ of ξ̄_x and of F_x the evidence used.
//!
//! And the windows the product judged from the axle's bogie (`AxleJudgement::bogie_pair`:
//! neither of its two axles one level alone, `ambiguous` or a pair, until session 29 both
//! `ambiguous`; the bogie scored as one point at their mean force and creepage): seconds of
//! one level right, one level wrong, and a pair. Until the product
//! judged the bogie (session 26) this program scored the motored pair itself as a lab
//! estimate (about 11 points of exact `wet` on `line` seeds 2–6, [the monitor's
//! docs](../../../docs/monitor.md#the-bogie-as-one-point)); the ambiguous windows it prints now
//! are those the bogie judgement left so too.
//! `CREEP_LAW=polach2005 SCHEDULE=wet cargo run --release -p lab --bin ambiguity -- line 1`.

use std::collections::BTreeMap;

use adhesion_monitor::longitudinal::{LongitudinalConfig, LongitudinalEvidence, Unknown, Verdict};
use vehicle_model::*;

#[derive(Default, Clone, Copy)]
struct WindowSums {
    losses: [f64; 4],
    force: f64,
    force_sd: f64,
    creepage_sd: f64,
    force_error: f64,
    samples: u32,
    /// Samples per true level (nearest μ0).
    truth: [u32; 4],
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (route, seeds) = lab::route_and_seeds(&args);
    let route = lab::route_with_env_schedule(lab::route_with_env_creep_law(route));
    let law = route.creep_law();
    let config = LongitudinalConfig::default();
    let params = VehicleParams::ward2011();
    // (force bin, law offset, held levels as "dwlv" letters) → axle-seconds.
    let mut ambiguous: BTreeMap<(u32, bool, String), f64> = BTreeMap::new();
    let mut other: BTreeMap<(u32, bool), (f64, f64)> = BTreeMap::new();
    let (mut sd_sum, mut sd_n) = ([0.0f64; 2], 0u64);
    // Ambiguous windows: Σ (window-mean F_x error)², Σ mean stated σ_F², windows.
    let mut force_check = (0.0f64, 0.0f64, 0u64);
    // Axle-seconds judged from the bogie: one level right, one level wrong, a pair.
    let mut bogie = [0.0f64; 3];
    for &seed in &seeds {
        let mut sim = lab::onboard_simulation(&route, seed);
        let mut estimation = lab::OnboardEstimation::new(&params);
        let mut evidence = LongitudinalEvidence::new(&params, law, config);
        let mut sums = [WindowSums::default(); N_WHEELSETS];
        for s in sim.by_ref() {
            let Some((_, _, out)) = estimation.step(&s) else {
                continue;
            };
            let Some(lt) = s.truth.longitudinal else {
                continue;
            };
            let sample = lab::longitudinal_sample(&route, &s, &out, &estimation.longitudinal);
            for w in Wheelset::ALL {
                let i = w.index();
                if let Ok(losses) = evidence.sample_losses(&sample, w) {
                    let m = &mut sums[i];
                    for (a, b) in m.losses.iter_mut().zip(losses) {
                        *a += b / config.samples_per_independent;
                    }
                    m.force += sample.force[i].abs();
                    m.force_sd += sample.force_sd[i];
                    m.creepage_sd += sample.creepage_sd[i];
                    m.force_error += sample.force[i] - lt.longitudinal_force[i];
                    m.samples += 1;
                    m.truth[AdhesionLevel::nearest(s.truth.adhesion[i].mu0) as usize] += 1;
                }
            }
            let Some(judged) = evidence.push(&sample) else {
                continue;
            };
            for w in Wheelset::ALL {
                let i = w.index();
                let m = std::mem::take(&mut sums[i]);
                let j = judged[i];
                if m.samples == 0 || sample.curvature.abs() > config.max_curvature {
                    continue;
                }
                let n = f64::from(m.samples);
                let bin = (m.force / n / 500.0) as u32;
                let seconds = n * 1e-3;
                if j.bogie_pair {
                    let truth = (0..4).max_by_key(|&k| m.truth[k]).unwrap_or(0);
                    let k = match j.verdict {
                        Verdict::Level(l) if l as usize == truth => 0,
                        Verdict::Level(_) => 1,
                        _ => 2,
                    };
                    bogie[k] += seconds;
                }
                sd_sum[0] += m.creepage_sd / n;
                sd_sum[1] += m.force_sd / n;
                sd_n += 1;
                if j.verdict == Verdict::Unknown(Unknown::Ambiguous) {
                    force_check.0 += (m.force_error / n).powi(2);
                    force_check.1 += (m.force_sd / n).powi(2);
                    force_check.2 += 1;
                    let best = m.losses.iter().copied().fold(f64::INFINITY, f64::min);
                    let held: String = m
                        .losses
                        .iter()
                        .zip(['d', 'w', 'l', 'v'])
                        .filter(|(loss, _)| **loss - best <= config.margin)
                        .map(|(_, c)| c)
                        .collect();
                    *ambiguous.entry((bin, j.law_calibrated, held)).or_default() += seconds;
                } else {
                    let e = other.entry((bin, j.law_calibrated)).or_default();
                    if matches!(j.verdict, Verdict::Unknown(_)) {
                        e.1 += seconds;
                    } else {
                        e.0 += seconds;
                    }
                }
            }
        }
    }
    println!(
        "{} under {}, seeds {seeds:?}: mean σ of ξ̄_x {:.2e}, of F_x {:.0} N over the judged windows",
        args.get(1).map_or("line", String::as_str),
        law.name(),
        sd_sum[0] / sd_n.max(1) as f64,
        sd_sum[1] / sd_n.max(1) as f64
    );
    let k = force_check.2.max(1) as f64;
    println!(
        "ambiguous windows: window-mean F_x error {:.0} N rms against a stated σ_F of {:.0} N rms",
        (force_check.0 / k).sqrt(),
        (force_check.1 / k).sqrt()
    );
    println!("ambiguous axle-s on straight track, by mean |F_x|, law offset, held levels:");
    for ((bin, law_offset, held), s) in &ambiguous {
        println!(
            "  {:.1}–{:.1} kN, law offset {law_offset}: held {held}: {s:.1} s",
            f64::from(*bin) * 0.5,
            f64::from(*bin + 1) * 0.5
        );
    }
    println!(
        "judged from the bogie, axle-s on straight track: one level right {:.1} s, wrong {:.1} s, a pair {:.1} s",
        bogie[0], bogie[1], bogie[2]
    );
    println!("other windows on straight track: judged s, other unknown s:");
    for ((bin, law_offset), (judged, unknown)) in &other {
        println!(
            "  {:.1}–{:.1} kN, law offset {law_offset}: {judged:.1} s judged, {unknown:.1} s unknown",
            f64::from(*bin) * 0.5,
            f64::from(*bin + 1) * 0.5
        );
    }
}
