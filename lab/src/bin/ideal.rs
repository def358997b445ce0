//! Exploration: how much evidence the data hold, for an ideal observer that knows every
//! wheelset's true creepage and sees the lumped force magnitude with white noise of σ_F.
//! Prints, per switching run, the expected log-likelihood ratio of the true adhesion against
//! the nearer of dry and wet, accumulated from the start of the dry → low transition, at
//! 1.0, 1.5, 2.0, 2.5 and 3.0 s. With `INFER_X` set, ξ_x is not taken from the truth but
//! inferred from the direction of the true (F, M/l0), as the classifier does. Beside it, the
//! classifier's own evidence steps summed over the same time (no drift) when it is fed the true
//! forces, moments and creepages, in the same units (untempered, divided by the estimates per
//! independent sample). `cargo run --release -p lab --bin ideal --
//! <seeds> [σ_F = 100 N] [estimates per independent sample = 10] [σ_ξ = 1.45e-5]`.
use adhesion_monitor::{AdhesionClassifier, EstimateInput, InferredCreepage};
use estimator::Tuning;
use estimator::table3::simulate_and_estimate;
use vehicle_model::*;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let seeds: Vec<u64> = a
        .get(1)
        .map(|s| s.split(',').map(|x| x.parse().expect("seed")).collect())
        .unwrap_or(vec![1, 2, 3]);
    let sigma: f64 = a.get(2).map(|s| s.parse().expect("σ_F")).unwrap_or(100.0);
    let iat: f64 = a.get(3).map(|s| s.parse().expect("k")).unwrap_or(10.0);
    let sigma_xi: f64 = a.get(4).map(|s| s.parse().expect("σ_ξ")).unwrap_or(1.45e-5);
    let p = VehicleParams::ward2011();
    let infer_x = std::env::var("INFER_X").is_ok();
    let patch = ContactPatch::new(&p);
    let l0 = p.geometry.half_contact_distance;
    let config = lab::baseline();
    let classifier = AdhesionClassifier::new(&p, config, 1000.0);
    // Classifier steps are tempered by its estimates per independent sample; rescale to ours.
    let to_ideal_units = config.samples_per_independent / iat;
    for track in [TrackLevel::Low, TrackLevel::High] {
        for &seed in &seeds {
            let mut s = Scenario::preset("switching").expect("preset");
            s.seed = seed;
            s.track.level = track;
            let r = simulate_and_estimate(&p, &p, &s, 14.0, &Tuning::tuned_default()).expect("run");
            let mut t0 = None;
            let (mut llr, mut ours) = (0.0, 0.0);
            let marks = [1.0, 1.5, 2.0, 2.5, 3.0];
            let mut at = Vec::new();
            for smp in &r.samples {
                let tr = &smp.truth;
                if t0.is_none() && tr.adhesion[0].mu0 < 0.549 {
                    t0 = Some(smp.t);
                }
                let Some(t0) = t0 else { continue };
                if at.len() < marks.len() && smp.t - t0 >= marks[at.len()] {
                    at.push((llr, ours));
                }
                let truth_input = EstimateInput {
                    seq: smp.seq,
                    t: smp.t,
                    speed: smp.speed,
                    position: smp.position,
                    force: tr.force,
                    moment: tr.moment,
                    creepage: tr.creepage_y,
                    creepage_x: None,
                    health: shm_types::EstimateHealth::empty(),
                    not_smoothed: false,
                };
                ours +=
                    classifier.sample_evidence(&truth_input).iter().sum::<f64>() * to_ideal_units;
                for w in 0..4 {
                    let (mut x, y) = (tr.creepage_x[w], tr.creepage_y[w]);
                    if infer_x {
                        // As the classifier does: ξ_x from the direction of (F, M/l0).
                        let Some(inferred) = InferredCreepage::from_force_direction(
                            tr.force[w],
                            tr.moment[w] / l0,
                            y,
                            config.min_lateral_fraction,
                        ) else {
                            continue;
                        };
                        x = inferred.xi_x;
                    }
                    let mag = |adh: &PolachParams| {
                        let f = 2.0 * patch.force_per_creepage(x, y, smp.speed, adh);
                        // |(F, M/l0)| = 2 F(s)/s · |(ξ_y, ξ_x)|.
                        (f * y).hypot(f * x)
                    };
                    let truth = mag(&tr.adhesion[w]);
                    let d = [AdhesionLevel::Dry, AdhesionLevel::Wet]
                        .map(|l| (mag(&l.params()) - truth).powi(2))
                        .into_iter()
                        .fold(f64::INFINITY, f64::min);
                    // The creepage error moves the point along the curve: σ² += (slope σ_ξ)².
                    let h = 1e-6;
                    let sc = 1.0 + h / x.hypot(y).max(1e-9);
                    let f2 =
                        2.0 * patch.force_per_creepage(x * sc, y * sc, smp.speed, &tr.adhesion[w]);
                    let slope = ((f2 * y * sc).hypot(f2 * x * sc) - truth) / h;
                    let var = sigma * sigma + (slope * sigma_xi).powi(2);
                    llr += d / (2.0 * var) / iat;
                }
            }
            let round = |v: f64| (v * 10.0).round() / 10.0;
            println!(
                "{track:?} seed {seed}: expected LLR at {marks:?} s = {:?}; classifier on the true inputs {:?}",
                at.iter().map(|v| round(v.0)).collect::<Vec<_>>(),
                at.iter().map(|v| round(v.1)).collect::<Vec<_>>()
            );
        }
    }
}
