//! Experiment: why the longitudinal evidence leaves a window `ambiguous`. The estimator's
//! calibration and longitudinal estimation, then `adhesion_monitor::longitudinal` (from a cold
//! start) on a route under the environment's `SCHEDULE` and `CREEP_LAW`. For every axle-window
//! judged `ambiguous` on straight track: its mean |F_x| (bins of 0.5 kN), whether the axle's
//! creepage came with the law's offset (a motored axle: such a verdict may not hold low), and
//! which levels the window's tempered losses hold within the margin; beside, the windows of
//! the same bins judged otherwise. Also the mean σ of ξ̄_x and of F_x the evidence used.
//!
//! And what a judgement of the motored pair (RF and RR: one bogie, the same torque, a bogie's
//! 2.5 m apart) would hold: their mean force, whose σ has the gains' sum only (their split,
//! unidentified while the torques are equal, cancels), at their mean creepage after the law's
//! offsets (σ the mean of theirs: as if fully correlated). Scored per frame as one sample, on
//! straight track; per window, the levels within the margin. Printed: the pair's verdict in
//! the windows the product left `ambiguous` on both motored axles, by the pair's mean force,
//! and its wrong levels in all of them. A lab estimate, the one that led to the product's
//! bogie judgement (`adhesion_monitor::longitudinal`, `AxleJudgement::bogie_pair`), which now
//! takes the summed force's σ from the estimate (`bogie_force_sd`) and judges both bogies: the
//! product's verdicts this program reads already hold it, so the windows it finds `ambiguous`
//! are those the bogie judgement left so too.
//! `CREEP_LAW=polach2005 SCHEDULE=wet cargo run --release -p lab --bin ambiguity -- line 1`.

use std::collections::BTreeMap;

use adhesion_monitor::classifier::CurvePoint;
use adhesion_monitor::longitudinal::{LongitudinalConfig, LongitudinalEvidence, Unknown, Verdict};
use vehicle_model::onboard::torque_channel;
use vehicle_model::*;

#[derive(Default, Clone, Copy)]
struct WindowSums {
    losses: [f64; 4],
    force: f64,
    force_sd: f64,
    creepage_sd: f64,
    force_error: f64,
    samples: u32,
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
    // The motored pair: held letters → seconds, in windows both axles left ambiguous; and
    // windows whose pair verdict is one level, right or wrong.
    let mut pair_in_ambiguous: BTreeMap<(u32, String), f64> = BTreeMap::new();
    let (mut pair_right, mut pair_wrong) = (0.0f64, 0.0f64);
    let patch = vehicle_model::polach::ContactPatch::new(&params);
    let levels = AdhesionLevel::ALL.map(|l| law.params(l));
    let r0 = params.geometry.rolling_radius;
    for &seed in &seeds {
        let mut sim = lab::onboard_simulation(&route, seed);
        let mut estimation = lab::OnboardEstimation::new(&params);
        let mut evidence = LongitudinalEvidence::new(&params, law, config);
        let mut sums = [WindowSums::default(); N_WHEELSETS];
        let mut pair = ([0.0f64; 4], 0u32, [0u32; 4], 0.0f64);
        for s in sim.by_ref() {
            let Some((frame, _, out)) = estimation.step(&s) else {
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
                }
            }
            // The motored pair, both driving or braking with the law's offsets.
            let (rf, rr) = (Wheelset::RF.index(), Wheelset::RR.index());
            let offsets = [rf, rr].map(|i| evidence.calibration().offset_in_use(i));
            let torques = [Wheelset::RF, Wheelset::RR].map(|w| frame.channel(torque_channel(w)));
            if let ([Some(orf), Some(orr)], [Some(trf), Some(trr)], Ok(_), Ok(_)) = (
                offsets,
                torques,
                evidence.sample_losses(&sample, Wheelset::RF),
                evidence.sample_losses(&sample, Wheelset::RR),
            ) && sample.curvature.abs() <= config.max_curvature
                && sample.force[rf].signum() == sample.force[rr].signum()
            {
                let gain_sd = |w: Wheelset| estimation.longitudinal.torque_gain(w).sd;
                let t = [trf, trr];
                let own = |k: usize, i: usize, w: Wheelset| {
                    (sample.force_sd[i].powi(2) - (t[k] * gain_sd(w) / r0).powi(2)).max(0.0)
                };
                let gains = (t[0] * t[0] * gain_sd(Wheelset::RF).powi(2)
                    + t[1] * t[1] * gain_sd(Wheelset::RR).powi(2)
                    + 2.0
                        * t[0]
                        * t[1]
                        * estimation
                            .longitudinal
                            .torque_gain_covariance(Wheelset::RF, Wheelset::RR))
                    / (r0 * r0);
                let force = 0.5 * (sample.force[rf].abs() + sample.force[rr].abs());
                let sigma_sum =
                    (own(0, rf, Wheelset::RF) + own(1, rr, Wheelset::RR) + gains.max(0.0)).sqrt();
                let creepage =
                    0.5 * ((sample.creepage[rf] - orf.offset) + (sample.creepage[rr] - orr.offset));
                let point = CurvePoint {
                    force,
                    sigma_force: (0.5 * sigma_sum).hypot(config.relative_error * force),
                    creepage: creepage.abs(),
                    sigma_creepage: 0.5
                        * (sample.creepage_sd[rf].hypot(orf.sd)
                            + sample.creepage_sd[rr].hypot(orr.sd)),
                    direction: (1.0, 0.0),
                    speed: sample.speed,
                };
                for (k, adh) in levels.iter().enumerate() {
                    pair.0[k] +=
                        point.loss(&patch, adh, config.huber) / config.samples_per_independent;
                }
                pair.1 += 1;
                pair.3 += force;
                let mu0 = s.truth.adhesion[rf].mu0;
                pair.2[AdhesionLevel::nearest(mu0) as usize] += 1;
            }
            let Some(judged) = evidence.push(&sample) else {
                continue;
            };
            let (pair_losses, pair_samples, pair_truth, pair_force) = std::mem::take(&mut pair);
            if pair_samples >= config.min_samples {
                let best = pair_losses.iter().copied().fold(f64::INFINITY, f64::min);
                let held: Vec<usize> = (0..4)
                    .filter(|&k| pair_losses[k] - best <= config.margin)
                    .collect();
                let letters: String = held.iter().map(|&k| ['d', 'w', 'l', 'v'][k]).collect();
                let truth = (0..4).max_by_key(|&k| pair_truth[k]).unwrap_or(0);
                let seconds = f64::from(pair_samples) * 1e-3;
                if held.len() == 1 {
                    if held[0] == truth {
                        pair_right += seconds;
                    } else {
                        pair_wrong += seconds;
                    }
                }
                let ambiguous = Verdict::Unknown(Unknown::Ambiguous);
                if judged[rf].verdict == ambiguous && judged[rr].verdict == ambiguous {
                    let bin = (pair_force / f64::from(pair_samples) / 500.0) as u32;
                    *pair_in_ambiguous.entry((bin, letters)).or_default() += seconds;
                }
            }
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
        "the motored pair: one level right {pair_right:.1} s, wrong {pair_wrong:.1} s; in windows both axles left ambiguous, held:"
    );
    for ((bin, held), s) in &pair_in_ambiguous {
        println!(
            "  {:.1}–{:.1} kN: {held}: {s:.1} s",
            f64::from(*bin) * 0.5,
            f64::from(*bin + 1) * 0.5
        );
    }
    println!("other windows on straight track: judged s, other unknown s:");
    for ((bin, law_offset), (judged, unknown)) in &other {
        println!(
            "  {:.1}–{:.1} kN, law offset {law_offset}: {judged:.1} s judged, {unknown:.1} s unknown",
            f64::from(*bin) * 0.5,
            f64::from(*bin + 1) * 0.5
        );
    }
}
