//! The inertial sensor set: R², bounded covariance, observability ranks.

use estimator::observability::analyse;
use estimator::table3::table3;
use estimator::{FilterDesign, KalmanFilter, Tuning};
use vehicle_model::sensors::Frame;
use vehicle_model::*;

fn design(set: SensorSet, tuning: &Tuning, dt: f64) -> FilterDesign {
    FilterDesign::new(
        &VehicleParams::ward2011(),
        tuning,
        set,
        &NoiseSigmas::default(),
        dt,
    )
}

#[test]
fn inertial_set_tracks_forces_and_moments() {
    let p = VehicleParams::ward2011();
    // ≥ 0.90 for every F and M at every level (the target). The tuning was chosen on
    // seeds 11-13; seeds 1 and 2 are held out, and seed 2 was the worst of the earlier tuning
    // (README, "Inertial sensors").
    for seed in [1, 2] {
        let results = table3(&p, &p, &Tuning::inertial(), SensorSet::Inertial, 30.0, seed).unwrap();
        for (level, fits) in results {
            for (k, f) in fits.force.iter().chain(&fits.moment).enumerate() {
                assert!(
                    f.r2 >= 0.90,
                    "seed {seed}, {level:?} column {k}: R² {}",
                    f.r2
                );
            }
        }
    }
}

#[test]
fn only_inertial_estimates_are_flagged_creepage_unmeasured() {
    use estimator::EstimateHealth;
    for (set, tuning, n, flagged) in [
        (SensorSet::Inertial, Tuning::inertial(), 14, true),
        (SensorSet::FullState, Tuning::tuned_default(), 28, false),
    ] {
        let mut f = KalmanFilter::new(&design(set, &tuning, 1e-3));
        let e = f.step(&Frame::new(0, 0.0, 20.0, 0.0, &vec![0.0; n]));
        assert_eq!(
            e.health.contains(EstimateHealth::CREEPAGE_UNMEASURED),
            flagged,
            "{set:?}"
        );
    }
}

#[test]
fn onboard_frames_update_with_their_lateral_channels_and_take_speed_from_the_radar() {
    use vehicle_model::onboard::{GROUND_SPEED_CHANNEL, ODOMETRY_CHANNEL, omega_channel};
    let inertial = design(SensorSet::Inertial, &Tuning::inertial(), 1e-3);
    let onboard = design(
        SensorSet::Onboard,
        &Tuning::for_sensors(SensorSet::Onboard),
        1e-3,
    );
    // The same filter: 14 channel rows (then the anchors), the same H.
    assert_eq!(onboard.n_channels, 14);
    assert_eq!(onboard.h, inertial.h);
    let mut values = vec![0.01; 29];
    values[GROUND_SPEED_CHANNEL] = 17.5;
    values[ODOMETRY_CHANNEL] = 1234.5;
    values[omega_channel(Wheelset::FF)] = 1e6; // not a lateral channel: never read
    let (mut a, mut b) = (KalmanFilter::new(&inertial), KalmanFilter::new(&onboard));
    for seq in 0..50 {
        let fa = Frame::new(seq, seq as f64 * 1e-3, 17.5, 1234.5, &values[..14]);
        let fb = Frame::new(seq, seq as f64 * 1e-3, f64::NAN, f64::NAN, &values);
        let (ea, eb) = (a.step(&fa), b.step(&fb));
        assert_eq!(ea.force, eb.force);
        assert_eq!(ea.creepage, eb.creepage);
        assert_eq!((eb.speed, eb.position), (17.5, 1234.5));
        assert!(
            eb.health
                .contains(estimator::EstimateHealth::CREEPAGE_UNMEASURED)
        );
    }
}

#[test]
fn covariance_stays_bounded_and_positive_definite() {
    // 100 000 frames at 1 kHz, and one hour at a coarse 10 Hz.
    for (dt, n) in [(1e-3, 100_000u64), (0.1, 36_000)] {
        let d = design(SensorSet::Inertial, &Tuning::inertial(), dt);
        let mut f = KalmanFilter::new(&d);
        let mut frame = Frame::new(0, 0.0, 20.0, 0.0, &[0.0; 14]);
        let mut mid = None;
        for k in 0..n {
            frame.seq = k;
            frame.t = k as f64 * dt;
            f.step(&frame);
            if k == n / 2 {
                mid = Some(f.covariance_scaled());
            }
        }
        let end = f.covariance_scaled();
        assert!(
            end.clone().cholesky().is_some(),
            "P not positive definite (dt {dt})"
        );
        let mid = mid.unwrap();
        let growth = (&end - &mid).norm() / mid.norm();
        assert!(
            growth < 1e-6,
            "P still changing after {n} frames at dt {dt}: {growth:e}"
        );
        assert!(end.diagonal().iter().all(|v| v.is_finite() && *v < 1e6));
        assert_eq!(f.counters().resets, 0);
    }
}

#[test]
fn observability_ranks_of_the_built_in_sets() {
    let all = |d: &FilterDesign| (0..d.rows.len()).collect::<Vec<_>>();
    let full = design(SensorSet::FullState, &Tuning::tuned_default(), 1e-3);
    assert_eq!(analyse(&full, &all(&full), 0.5, 1e-13).rank, 36);
    let bare = design(SensorSet::Inertial, &Tuning::tuned_default(), 1e-3);
    let r = analyse(&bare, &all(&bare), 0.5, 1e-13);
    assert_eq!(r.rank, 27, "inertial without anchor or Gauss–Markov forces");
    assert!(
        r.steady_sd.is_none(),
        "no stabilising Riccati solution without the anchor"
    );
    let anchored = design(SensorSet::Inertial, &Tuning::inertial(), 1e-3);
    let r = analyse(&anchored, &all(&anchored), 0.5, 1e-13);
    assert_eq!(r.rank, 36);
    let sd = r.steady_sd.expect("steady state exists");
    assert!(sd.iter().all(|v| *v > 10.0 && *v < 1000.0), "{sd:?}");
}
