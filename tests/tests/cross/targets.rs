//! The alert targets on simulated runs with fixed seeds (full-state sensors): the estimator's
//! records (filter and 15-frame smoother, as `estimator run` publishes them) through the
//! shipped monitor. The fast suite runs a few seeds; `cargo test -- --ignored` runs all 24
//! seeds on both track levels and 180 minutes of dry and wet running (the two together:
//! 351 s in release on two cores).

use adhesion_monitor::evaluate::{TruthAdhesion, evaluate};
use adhesion_monitor::{AlertEvent, AlertState, Monitor, MonitorSettings};
use estimator::table3::simulate_and_estimate;
use estimator::{SMOOTHING_LAG_FRAMES, Tuning};
use rayon::prelude::*;
use shm_types::{EstimateHealth, SmoothingStatus};
use vehicle_model::*;

fn run(
    scenario: &Scenario,
    duration: f64,
) -> (Vec<AlertEvent>, adhesion_monitor::evaluate::Evaluation) {
    // The shipped monitor: smoothed over 15 frames, with the settings for smoothed estimates.
    let p = VehicleParams::ward2011();
    let tuning = Tuning::tuned_default();
    let rec = simulate_and_estimate(&p, &p, scenario, duration, &tuning).unwrap();
    let records =
        estimator::stage::records(&rec.design, &rec.estimates, SMOOTHING_LAG_FRAMES).unwrap();
    let mut m = Monitor::new(&p, scenario.rate, MonitorSettings::shipped());
    let (mut decisions, mut alerts) = (Vec::new(), Vec::new());
    for r in &records {
        let step = m.push_estimate(r);
        decisions.extend(step.decision);
        alerts.extend(step.alert);
    }
    // The smoother's design is the filter's: no frame off its gain after the first second.
    let passed_on = records
        .iter()
        .filter(|r| r.smoothed.status() == SmoothingStatus::Unsmoothed)
        .count();
    assert!(passed_on < 1000, "{passed_on} frames passed on unsmoothed");
    let counts = m.counts();
    assert!(
        counts.smoothed as f64 > 0.95 * rec.estimates.len() as f64,
        "{counts:?}"
    );
    assert_eq!(m.smoothing_lag(), SMOOTHING_LAG_FRAMES);
    let truth = TruthAdhesion {
        t: rec.samples.iter().map(|s| s.t).collect(),
        mu0: rec
            .samples
            .iter()
            .map(|s| s.truth.adhesion.map(|a| a.mu0))
            .collect(),
        b: rec
            .samples
            .iter()
            .map(|s| s.truth.adhesion.map(|a| a.b))
            .collect(),
    };
    let report = evaluate(&truth, &decisions, &alerts, m.classifier_config().window_s);
    (alerts, report)
}

/// Delay from the start of a transition (leading wheelset) to LOW_ADHESION being active.
fn raise_delay(alerts: &[AlertEvent], t0: f64, t1: f64) -> Option<f64> {
    alerts
        .iter()
        .take_while(|a| a.t_s < t1)
        .find(|a| a.t_s >= t0 && a.state != AlertState::Cleared)
        .map(|a| a.t_s - t0)
}

/// The switching run on seeds 1–24 and both track levels (docs/experiments/monitor.md,
/// "Every transition, 24 seeds"; seeds 13–24 were held out from the choice of settings).
#[test]
#[ignore = "long suite: 48 runs of 40 s"]
fn switching_detects_low_adhesion_on_both_track_levels() {
    let _run = tests::shared();
    switching_on((1..=24).collect());
}

/// The same checks on seeds 1 (the in-sample miss) and 20 (the miss the ideal-observer bound
/// shows to be physics), both track levels.
#[test]
fn switching_detects_low_adhesion_on_seeds_1_and_20() {
    let _run = tests::shared();
    switching_on(vec![1, 20]);
}

fn switching_on(seeds: Vec<u64>) {
    let n_seeds = seeds.len();
    let cases: Vec<(TrackLevel, u64)> = [TrackLevel::Low, TrackLevel::High]
        .into_iter()
        .flat_map(|track| seeds.iter().map(move |&seed| (track, seed)))
        .collect();
    // Each run's own checks; the delay after dry → low (s) comes back.
    let low_delays: Vec<(TrackLevel, u64, f64)> = cases
        .par_iter()
        .map(|&(track, seed)| {
            let mut s = Scenario::switching();
            s.seed = seed;
            s.track.level = track;
            let (alerts, report) = run(&s, 40.0);
            let run = format!("{track:?} track, seed {seed}");
            let tr = &report.transitions;
            assert_eq!(tr.len(), 3, "{run}: {tr:?}");
            assert_eq!(
                (tr[0].to.as_str(), tr[1].to.as_str(), tr[2].to.as_str()),
                ("low", "wet", "very_low"),
                "{run}"
            );
            let low = raise_delay(&alerts, tr[0].t_s, tr[1].t_s)
                .unwrap_or_else(|| panic!("{run}: low adhesion not alerted"));
            let very_low = raise_delay(&alerts, tr[2].t_s, 40.0)
                .unwrap_or_else(|| panic!("{run}: very low adhesion not alerted"));
            // Very low raises the alert within 2 s on every run (measured: at most 1.70 s).
            assert!(
                very_low <= 2.0,
                "{run}: very low alerted after {very_low} s"
            );
            // Cleared on the wet section, no false alert.
            assert!(
                tr[1].alert_delay_s.is_some(),
                "{run}: not cleared on wet rail"
            );
            assert_eq!(report.false_alerts, 0, "{run}");
            assert!(
                report.accuracy["low"] > 0.9 && report.accuracy["very_low"] > 0.9,
                "{run}: {:?}",
                report.accuracy
            );
            (track, seed, low)
        })
        .collect();
    let mut low_level_misses = Vec::new();
    for (track, seed, low) in low_delays {
        match track {
            // Measured: 1.02–1.57 s.
            TrackLevel::High => assert!(low <= 2.0, "high-level seed {seed}: low after {low} s"),
            // Measured: within 2 s on 21 of 24 seeds; seeds 1, 14 and 20 take 2.08, 2.26 and
            // 3.37 s (seed 20's creepages stay too small after the patch; README, "Target
            // partly met"), so seed 1 within 2.10 s and every seed within 3.5 s here.
            _ => {
                assert!(low <= 3.5, "low-level seed {seed}: low after {low} s");
                if seed == 1 {
                    assert!(low <= 2.10, "low-level seed 1: low after {low} s");
                }
                if low > 2.0 {
                    low_level_misses.push(seed);
                }
            }
        }
    }
    // At most 3 of 24 seeds (1, 14, 20), and in proportion on fewer.
    assert!(
        low_level_misses.len() <= 3.max(n_seeds / 8),
        "low-level track: low later than 2 s on seeds {low_level_misses:?}"
    );
}

/// Seeds 1–6 on the low-level track; 1, 2 and 9 on the high-level one, where seed 9 runs
/// into flange contact twice (at 38 s and 414 s), which raised two false alerts on dry and
/// two on wet rail before flange samples were skipped.
#[test]
#[ignore = "long suite: 180 minutes of running"]
fn no_low_adhesion_alert_in_ten_minutes_of_dry_or_wet() {
    let _run = tests::shared();
    no_false_alert(
        &[
            (TrackLevel::Low, &[1u64, 2, 3, 4, 5, 6][..]),
            (TrackLevel::High, &[1, 2, 9][..]),
        ],
        600.0,
    );
}

/// The first minute of seed 9 of the high-level track, dry and wet: its flange contact at
/// 38 s raised a false alert on each before flange samples were skipped.
#[test]
fn no_low_adhesion_alert_through_flange_contact() {
    let _run = tests::shared();
    no_false_alert(&[(TrackLevel::High, &[9u64][..])], 60.0);
}

fn no_false_alert(tracks: &[(TrackLevel, &[u64])], duration: f64) {
    let cases: Vec<(TrackLevel, AdhesionLevel, u64)> = tracks
        .iter()
        .flat_map(|&(track, seeds)| {
            [AdhesionLevel::Dry, AdhesionLevel::Wet]
                .into_iter()
                .flat_map(move |l| seeds.iter().map(move |&seed| (track, l, seed)))
        })
        .collect();
    let results: Vec<(TrackLevel, AdhesionLevel, u64, usize)> = cases
        .par_iter()
        .map(|&(track, level, seed)| {
            let mut s = Scenario::constant(level);
            s.seed = seed;
            s.track.level = track;
            let (alerts, _) = run(&s, duration);
            let raised = alerts
                .iter()
                .filter(|a| a.state == AlertState::Raised)
                .count();
            (track, level, seed, raised)
        })
        .collect();
    for (track, level, seed, raised) in results {
        assert_eq!(
            raised, 0,
            "{level:?} seed {seed}, {track:?} track: {raised} LOW_ADHESION alerts in {duration} s"
        );
    }
}

#[test]
fn inertial_estimates_are_not_judged() {
    let _run = tests::shared();
    // Gyros measure no yaw relative to the track, so the creepage of inertial estimates is
    // as large as the creepage itself: the monitor must not read adhesion from it (it raised
    // false alerts). The estimator smooths nothing for them (no steady state), so the
    // records go to the monitor as the filter made them.
    let p = VehicleParams::ward2011();
    let mut s = Scenario::switching();
    s.sensors.set = SensorSet::Inertial;
    let rec = simulate_and_estimate(&p, &p, &s, 40.0, &Tuning::inertial()).unwrap();
    let records =
        estimator::stage::records(&rec.design, &rec.estimates, SMOOTHING_LAG_FRAMES).unwrap();
    let mut m = Monitor::new(&p, s.rate, MonitorSettings::shipped());
    for r in &records {
        assert!(r.health().contains(EstimateHealth::CREEPAGE_UNMEASURED));
        assert_eq!(r.smoothed.status(), SmoothingStatus::Off);
        let step = m.push_estimate(r);
        assert!(
            step.alert.is_none(),
            "alert from inertial estimates: {step:?}"
        );
        if let Some(d) = step.decision {
            assert_eq!((d.level, d.informative, d.low_evidence), (None, 0, 0.0));
        }
    }
    let counts = m.counts();
    assert_eq!(counts.unassessable, records.len() as u64);
    assert_eq!(counts.smoothed + counts.not_smoothed, 0);
}
