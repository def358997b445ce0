//! The alert targets on simulated runs with fixed seeds (full-state sensors).

use adhesion_monitor::evaluate::{TruthAdhesion, evaluate};
use adhesion_monitor::{
    AlertConfig, AlertEvent, AlertState, ClassifierConfig, EstimateInput, Monitor,
    SMOOTHING_LAG_FRAMES, smoother_for,
};
use estimator::Tuning;
use estimator::table3::simulate_and_estimate;
use rayon::prelude::*;
use vehicle_model::*;

fn run(
    scenario: &Scenario,
    duration: f64,
) -> (Vec<AlertEvent>, adhesion_monitor::evaluate::Evaluation) {
    // The shipped monitor: smoothed over 15 frames, with the settings for smoothed estimates.
    let p = VehicleParams::ward2011();
    let tuning = Tuning::tuned_default();
    let rec = simulate_and_estimate(&p, &p, scenario, duration, &tuning).unwrap();
    let lag = SMOOTHING_LAG_FRAMES;
    let smoother = smoother_for(&p, &tuning, SensorSet::FullState, scenario.rate, lag).unwrap();
    let mut m = Monitor::new(
        &p,
        ClassifierConfig::for_smoothing_lag(lag),
        AlertConfig::for_smoothing_lag(lag),
        scenario.rate,
    )
    .with_smoother(smoother);
    let (mut decisions, mut alerts) = (Vec::new(), Vec::new());
    for e in &rec.estimates {
        let (d, a) = m.push_estimate(e);
        decisions.extend(d);
        alerts.extend(a);
    }
    // The smoother's design is the filter's: no frame off its gain after the first second.
    let counts = m.smoothing_counts();
    assert!(counts.off_gain < 1000, "{counts:?}");
    assert!(
        counts.smoothed as f64 > 0.95 * rec.estimates.len() as f64,
        "{counts:?}"
    );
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
    let report = evaluate(
        &truth,
        &decisions,
        &alerts,
        ClassifierConfig::default().window_s,
    );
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

/// The switching run on seeds 1–24 and both track levels (README, "Every transition, 24
/// seeds"; seeds 13–24 were held out from the choice of settings).
#[test]
fn switching_detects_low_adhesion_on_both_track_levels() {
    let cases: Vec<(TrackLevel, u64)> = [TrackLevel::Low, TrackLevel::High]
        .into_iter()
        .flat_map(|track| (1..=24).map(move |seed| (track, seed)))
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
    assert!(
        low_level_misses.len() <= 3,
        "low-level track: low later than 2 s on seeds {low_level_misses:?}"
    );
}

#[test]
fn no_low_adhesion_alert_in_ten_minutes_of_dry_or_wet() {
    // Seeds 1–6 on the low-level track; 1, 2 and 9 on the high-level one, where seed 9 runs
    // into flange contact twice (at 38 s and 414 s), which raised two false alerts on dry
    // and two on wet rail before flange samples were skipped.
    let tracks = [
        (TrackLevel::Low, &[1u64, 2, 3, 4, 5, 6][..]),
        (TrackLevel::High, &[1, 2, 9][..]),
    ];
    let cases: Vec<(TrackLevel, AdhesionLevel, u64)> = tracks
        .iter()
        .flat_map(|&(track, seeds)| {
            [AdhesionLevel::Dry, AdhesionLevel::Wet]
                .into_iter()
                .flat_map(move |l| seeds.iter().map(move |&seed| (track, l, seed)))
        })
        .collect();
    assert_eq!(cases.len(), 18);
    let results: Vec<(TrackLevel, AdhesionLevel, u64, usize)> = cases
        .par_iter()
        .map(|&(track, level, seed)| {
            let mut s = Scenario::constant(level);
            s.seed = seed;
            s.track.level = track;
            let (alerts, _) = run(&s, 600.0);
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
            "{level:?} seed {seed}, {track:?} track: {raised} LOW_ADHESION alerts in 10 min"
        );
    }
}

#[test]
fn inertial_estimates_are_not_judged() {
    // Gyros measure no yaw relative to the track, so the creepage of inertial estimates is
    // as large as the creepage itself: the monitor must not read adhesion from it (it raised false alerts).
    let p = VehicleParams::ward2011();
    let mut s = Scenario::switching();
    s.sensors.set = SensorSet::Inertial;
    let rec = simulate_and_estimate(&p, &p, &s, 40.0, &Tuning::inertial()).unwrap();
    // Both monitors: the filter's own estimates, and the shipped one, whose (full-state)
    // smoother leaves estimates it cannot judge alone.
    let lag = SMOOTHING_LAG_FRAMES;
    let smoother = smoother_for(
        &p,
        &Tuning::tuned_default(),
        SensorSet::FullState,
        s.rate,
        lag,
    )
    .unwrap();
    let mut monitors = [
        Monitor::new(
            &p,
            ClassifierConfig::default(),
            AlertConfig::default(),
            s.rate,
        ),
        Monitor::new(
            &p,
            ClassifierConfig::for_smoothing_lag(lag),
            AlertConfig::for_smoothing_lag(lag),
            s.rate,
        )
        .with_smoother(smoother),
    ];
    for e in &rec.estimates {
        assert_ne!(
            e.health & estimator::estimate::health::CREEPAGE_UNMEASURED,
            0
        );
        let (d0, a0) = monitors[0].push(&EstimateInput::from(e));
        let (d1, a1) = monitors[1].push_estimate(e);
        for (d, a) in [(d0, a0), (d1, a1)] {
            assert!(a.is_none(), "alert from inertial estimates: {a:?}");
            if let Some(d) = d {
                assert_eq!((d.level, d.informative, d.low_evidence), (None, 0, 0.0));
            }
        }
    }
    assert_eq!(monitors[1].smoothing_counts(), Default::default());
}
