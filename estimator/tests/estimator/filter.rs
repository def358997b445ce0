//! The filter against the simulator: R² targets, the Riccati steady state, gaps, invalid data.

use estimator::riccati::{dare_residual, steady_state_prior};
use estimator::score::fit;
use estimator::table3::{simulate_and_estimate, table3};
use estimator::{EstimateHealth, FilterDesign, KalmanFilter, Tuning};
use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use vehicle_model::sensors::Frame;
use vehicle_model::*;

fn design(tuning: &Tuning) -> FilterDesign {
    FilterDesign::new(
        &VehicleParams::ward2011(),
        tuning,
        SensorSet::FullState,
        &NoiseSigmas::default(),
        1e-3,
    )
}

fn frames(level: AdhesionLevel, seconds: f64) -> (Vec<Frame>, Vec<Sample>) {
    let s = Scenario::constant(level);
    let samples: Vec<Sample> = Simulation::new(&VehicleParams::ward2011(), &s, seconds)
        .unwrap()
        .collect();
    let frames = samples.iter().map(|s| s.frame()).collect();
    (frames, samples)
}

#[test]
fn default_tuning_beats_0_95_at_every_level() {
    let p = VehicleParams::ward2011();
    let results = table3(
        &p,
        &p,
        &Tuning::tuned_default(),
        SensorSet::FullState,
        30.0,
        1,
    )
    .unwrap();
    for (level, fits) in results {
        for (k, f) in fits.force.iter().chain(&fits.moment).enumerate() {
            assert!(f.r2 >= 0.95, "{level:?} column {k}: R² {}", f.r2);
        }
    }
}

#[test]
fn paper_tuning_is_worse_but_finite() {
    let p = VehicleParams::ward2011();
    let results = table3(&p, &p, &Tuning::paper(), SensorSet::FullState, 10.0, 1).unwrap();
    let (_, dry) = results[0];
    assert!(dry.force.iter().all(|f| f.r2.is_finite() && f.r2 < 0.95));
}

/// Posterior P → prior Φ P Φᵀ + Q_d.
fn prior_of(d: &FilterDesign, post: &DMatrix<f64>) -> DMatrix<f64> {
    &d.phi * post * d.phi.transpose() + &d.qd
}

#[test]
fn converged_covariance_solves_the_dare_and_matches_doubling() {
    let d = design(&Tuning::tuned_default());
    let mut f = KalmanFilter::new(&d);
    let frame = Frame::new(0, 0.0, 20.0, 0.0, &[1e-4; 28]);
    for k in 0..10_000u64 {
        f.step(&Frame {
            seq: k,
            t: k as f64 * 1e-3,
            ..frame
        });
    }
    let post = f.covariance_scaled();
    // Symmetric (stored as one triangle) and positive definite.
    assert_eq!(post, post.transpose());
    assert!(
        post.clone().cholesky().is_some(),
        "P not positive definite after 10 000 frames"
    );
    let prior = prior_of(&d, &post);
    let residual = dare_residual(&prior, &d.phi, &d.qd, &d.h);
    assert!(residual <= 1e-9, "DARE relative residual {residual:e}");
    let independent = steady_state_prior(&d.phi, &d.qd, &d.h).unwrap();
    let diff = (&prior - &independent).norm() / independent.norm();
    assert!(diff <= 1e-8, "recursion vs doubling: {diff:e}");
    eprintln!("DARE residual of the recursion {residual:e}; recursion vs doubling {diff:e}");
    assert!(dare_residual(&independent, &d.phi, &d.qd, &d.h) <= 1e-12);
}

#[test]
fn random_gaps_of_ten_percent_still_track() {
    let (frames, samples) = frames(AdhesionLevel::Dry, 30.0);
    let d = design(&Tuning::tuned_default());
    let mut f = KalmanFilter::new(&d);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(99);
    let (mut est, mut tru) = (vec![Vec::new(); 8], vec![Vec::new(); 8]);
    let mut dropped = 0;
    for (fr, s) in frames.iter().zip(&samples) {
        if fr.seq > 0 && rng.random::<f64>() < 0.1 {
            dropped += 1;
            continue;
        }
        let e = f.step(fr);
        if s.t >= 2.0 {
            for w in 0..4 {
                est[w].push(e.force[w]);
                tru[w].push(s.truth.force[w]);
                est[4 + w].push(e.moment[w]);
                tru[4 + w].push(s.truth.moment[w]);
            }
        }
    }
    assert!(dropped > 2500);
    assert_eq!(f.counters().gap_frames, dropped);
    for k in 0..8 {
        let r2 = fit(&est[k], &tru[k]).r2;
        assert!(r2 >= 0.9, "column {k}: R² {r2} with 10 % of frames dropped");
    }
}

#[test]
fn a_frame_of_nans_changes_nothing_but_counters() {
    let (frames, _) = frames(AdhesionLevel::Wet, 2.0);
    let d = design(&Tuning::tuned_default());
    let bad = 1234;
    let mut with_nans = KalmanFilter::new(&d);
    let mut without = KalmanFilter::new(&d);
    for fr in &frames {
        if fr.seq == bad as u64 {
            let nan = Frame::new(fr.seq, fr.t, fr.speed, fr.position, &[f64::NAN; 28]);
            let e = with_nans.step(&nan);
            assert!(
                e.health.contains(EstimateHealth::PREDICT_ONLY)
                    && e.health.contains(EstimateHealth::INVALID_CHANNELS)
            );
            assert!(e.force.iter().all(|v| v.is_finite()));
            continue;
        }
        let a = with_nans.step(fr);
        let b = without.step(fr);
        assert_eq!(
            (a.force, a.moment, a.states),
            (b.force, b.moment, b.states),
            "seq {}",
            fr.seq
        );
        assert_eq!(a.force_sd, b.force_sd);
    }
    assert_eq!(with_nans.counters().invalid_channels, 28);
    assert_eq!(without.counters().gap_frames, 1);
    assert_eq!(with_nans.counters().gap_frames, 0);
}

#[test]
fn invalid_channels_are_skipped_and_never_reach_the_state() {
    let (frames, _) = frames(AdhesionLevel::Dry, 1.0);
    let d = design(&Tuning::tuned_default());
    let mut f = KalmanFilter::new(&d);
    for fr in &frames {
        let mut fr = *fr;
        if fr.seq % 7 == 3 {
            fr.values[5] = f64::INFINITY; // marked valid but not finite
            fr.valid &= !(1 << 9); // and one channel marked invalid
        }
        let e = f.step(&fr);
        assert!(
            e.force
                .iter()
                .chain(&e.moment)
                .chain(&e.states)
                .all(|v| v.is_finite())
        );
    }
    let n = frames.iter().filter(|f| f.seq % 7 == 3).count() as u64;
    assert_eq!(f.counters().invalid_channels, 2 * n);
    assert_eq!(f.counters().resets, 0);
}

#[test]
fn sequence_restart_reinitialises_and_flags_converging() {
    let (frames, _) = frames(AdhesionLevel::Dry, 3.0);
    let d = design(&Tuning::tuned_default());
    let mut f = KalmanFilter::new(&d);
    let first = f.step(&frames[0]);
    assert!(first.health.contains(EstimateHealth::CONVERGING));
    let mut last = first;
    for fr in &frames[1..] {
        last = f.step(fr);
    }
    assert!(
        !last.health.contains(EstimateHealth::CONVERGING),
        "converged after 3 s"
    );
    // The gateway restarts: seq starts again from 0.
    let e = f.step(&frames[0]);
    assert!(
        e.health.contains(EstimateHealth::RESTART) && e.health.contains(EstimateHealth::CONVERGING)
    );
    assert_eq!(f.counters().restarts, 1);
}

#[test]
fn five_percent_model_error_degrades_gracefully() {
    let p = VehicleParams::ward2011();
    let off = estimator::table3::perturbed(&p, 1.05);
    let run = simulate_and_estimate(
        &p,
        &off,
        &Scenario::constant(AdhesionLevel::Dry),
        10.0,
        &Tuning::tuned_default(),
    )
    .unwrap();
    let fits = run.fits();
    assert!(
        fits.force.iter().chain(&fits.moment).all(|f| f.r2 > 0.9),
        "{fits:?}"
    );
}
