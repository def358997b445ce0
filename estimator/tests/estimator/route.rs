//! The 36-state filter on a route: the route's curvature and cant by the vehicle's own
//! position as known inputs, the quasi-static curving forces, the odometry's correction, and
//! frames off the route (issue #21). Settings were chosen on `demo` seed 2 and `line` seed 3;
//! these tests run other seeds.

use estimator::score::FitSums;
use estimator::{EstimateHealth, EstimatorStage, StageSettings};
use vehicle_model::route::{RouteSection, SegmentKind};
use vehicle_model::route_simulation::{RouteRun, RouteSimulation};
use vehicle_model::*;

/// One run's truth and estimates, frame by frame.
#[derive(Default)]
struct Run {
    t: Vec<f64>,
    position: Vec<f64>,
    speed: Vec<f64>,
    /// F then M per wheelset: truth and estimate.
    truth: Vec<[f64; 8]>,
    estimate: Vec<[f64; 8]>,
    estimated_position: Vec<f64>,
    health: Vec<EstimateHealth>,
    off_route_frames: u64,
    /// The last record, and each axle's true r_w (1 + k) / r0 (onboard runs).
    last: Option<shm_types::ForceEstimate>,
    radius_truth: Option<[f64; 4]>,
    /// The radar's true scale, 1 + k (onboard runs).
    radar_scale: Option<f64>,
    /// Per axle, route runs: applied torque, F_x and ξ̄_x true; F_x, its σ and ξ̄_x estimated.
    torque: Vec<[f64; 4]>,
    fx_truth: Vec<[f64; 4]>,
    xi_truth: Vec<[f64; 4]>,
    fx: Vec<[f64; 4]>,
    fx_sd: Vec<[f64; 4]>,
    xi: Vec<[f64; 4]>,
    /// Tγ of each wheelset, both wheels: true and estimated.
    tgamma_truth: Vec<[f64; 4]>,
    tgamma: Vec<[f64; 4]>,
}

/// Simulate `route` with `sensors` and `seed` for `duration` s (or to its end), estimate every
/// frame with the route `installed` in the estimator, each frame's true position (when it
/// carries one) shifted by `position_error` metres.
fn run(
    route: &str,
    sensors: SensorSet,
    seed: u64,
    duration: Option<f64>,
    installed: Option<&str>,
    position_error: f64,
) -> Run {
    let sim_run = RouteRun {
        seed,
        sensors,
        duration,
        ..RouteRun::standard(Route::preset(route).unwrap())
    };
    let sim = RouteSimulation::new(&VehicleParams::ward2011(), &sim_run).unwrap();
    let r0 = VehicleParams::ward2011().geometry.rolling_radius;
    let radius_truth = sim.sensor_errors().map(|e| {
        let scale = 1.0 + e.radar_scale;
        sim.dynamics().radius().map(|r| r * scale / r0)
    });
    let mut stage = EstimatorStage::new(StageSettings {
        route: installed.map(|r| Route::preset(r).unwrap()),
        ..StageSettings::shipped()
    });
    let mut r = Run {
        radius_truth,
        radar_scale: sim.sensor_errors().map(|e| 1.0 + e.radar_scale),
        ..Run::default()
    };
    for s in sim {
        let mut frame = s.frame();
        frame.position += position_error;
        let e = stage.estimate(&frame, sensors).unwrap();
        r.t.push(s.t);
        r.position.push(s.position);
        r.speed.push(s.speed);
        let f = s.truth.force;
        let m = s.truth.moment;
        r.truth
            .push([f[0], f[1], f[2], f[3], m[0], m[1], m[2], m[3]]);
        let (f, m) = (e.force, e.moment);
        r.estimate
            .push([f[0], f[1], f[2], f[3], m[0], m[1], m[2], m[3]]);
        r.estimated_position.push(e.position);
        r.health.push(EstimateHealth::from_bits_truncate(e.health));
        if let Some(l) = &s.truth.longitudinal {
            r.torque.push(l.torque);
            r.fx_truth.push(l.longitudinal_force);
            r.xi_truth.push(l.mean_creepage_x);
            r.tgamma_truth.push(l.wear_number.map(|w| w[0] + w[1]));
        }
        r.tgamma.push(e.longitudinal.wear_number);
        r.fx.push(e.longitudinal.force);
        r.fx_sd.push(e.longitudinal.force_sd);
        // The creepage of a calibrated axle (the others' is at the nominal radius).
        let l = &e.longitudinal;
        r.xi.push(std::array::from_fn(|w| {
            if l.axle_health(w)
                .contains(shm_types::AxleHealth::NOT_CALIBRATED)
            {
                f64::NAN
            } else {
                l.creepage[w]
            }
        }));
        r.last = Some(e);
    }
    r.off_route_frames = stage.off_route_frames();
    r
}

const COLUMNS: [&str; 8] = [
    "F_FF", "F_FR", "F_RF", "F_RR", "M_FF", "M_FR", "M_RF", "M_RR",
];

impl Run {
    /// Frames of `section` after 2 s above 5 m/s.
    fn members(&self, section: &RouteSection) -> Vec<usize> {
        (0..self.t.len())
            .filter(|&i| {
                self.t[i] >= 2.0
                    && self.speed[i] >= 5.0
                    && (section.from_m..section.to_m).contains(&self.position[i])
            })
            .collect()
    }

    /// R² (its own means removed) of each column in `section`.
    fn section_r2(&self, section: &RouteSection) -> [f64; 8] {
        let m = self.members(section);
        std::array::from_fn(|c| {
            let e: Vec<f64> = self.estimate.iter().map(|v| v[c]).collect();
            let t: Vec<f64> = self.truth.iter().map(|v| v[c]).collect();
            FitSums::of(&e, &t, &m).fit().r2
        })
    }

    /// Mean of truth and estimate of each column in `section`.
    fn section_means(&self, section: &RouteSection) -> ([f64; 8], [f64; 8]) {
        let m = self.members(section);
        let mean =
            |v: &Vec<[f64; 8]>, c: usize| m.iter().map(|&i| v[i][c]).sum::<f64>() / m.len() as f64;
        (
            std::array::from_fn(|c| mean(&self.truth, c)),
            std::array::from_fn(|c| mean(&self.estimate, c)),
        )
    }

    /// Frames after 2 s above 5 m/s where axle `w` brakes or drives (|torque| > 100 N m).
    fn loaded(&self, w: usize) -> Vec<usize> {
        (0..self.torque.len())
            .filter(|&i| {
                self.t[i] >= 2.0 && self.speed[i] >= 5.0 && self.torque[i][w].abs() > 100.0
            })
            .collect()
    }

    /// Axle `w`'s F_x over its loaded frames: R², and the rms of error over σ.
    fn longitudinal_force_fit(&self, w: usize) -> (f64, f64) {
        let m = self.loaded(w);
        let e: Vec<f64> = m.iter().map(|&i| self.fx[i][w]).collect();
        let t: Vec<f64> = m.iter().map(|&i| self.fx_truth[i][w]).collect();
        let z = m
            .iter()
            .map(|&i| ((self.fx[i][w] - self.fx_truth[i][w]) / self.fx_sd[i][w]).powi(2))
            .sum::<f64>()
            / m.len() as f64;
        (estimator::score::fit(&e, &t).r2, z.sqrt())
    }

    /// Axle `w`'s ξ̄_x over its loaded frames where estimated: rms error and frame count.
    fn longitudinal_creepage_error(&self, w: usize) -> (f64, usize) {
        let m: Vec<usize> = self
            .loaded(w)
            .into_iter()
            .filter(|&i| self.xi[i][w].is_finite())
            .collect();
        let sum = m
            .iter()
            .map(|&i| (self.xi[i][w] - self.xi_truth[i][w]).powi(2))
            .sum::<f64>();
        ((sum / m.len().max(1) as f64).sqrt(), m.len())
    }

    /// rms error of column `c` over the frames `m`.
    fn rms_error(&self, c: usize, m: &[usize]) -> f64 {
        (m.iter()
            .map(|&i| (self.estimate[i][c] - self.truth[i][c]).powi(2))
            .sum::<f64>()
            / m.len() as f64)
            .sqrt()
    }
}

fn sections(route: &str) -> Vec<RouteSection> {
    Route::preset(route).unwrap().sections()
}

/// Every section's R² of every F and M at least `bound`.
fn assert_every_section(r: &Run, route: &str, bound: f64, what: &str) {
    for section in sections(route) {
        let r2 = r.section_r2(&section);
        for (c, v) in COLUMNS.iter().zip(r2) {
            assert!(
                v >= bound,
                "{what}: {} {c}: R² {v:.3} < {bound}",
                section.name()
            );
        }
    }
}

#[test]
fn on_the_demo_route_onboard_estimates_need_the_route_and_score_090_in_every_section_with_it() {
    let with = run("demo", SensorSet::Onboard, 5, None, Some("demo"), 0.0);
    assert_every_section(&with, "demo", 0.90, "onboard, seed 5");
    // In the steady 800 m curve the inertial sensors carry the sum of the wheelsets' forces,
    // m a_cd, and the estimates add up to it; the split between them is the model's.
    let curve = &sections("demo")[2];
    assert_eq!(curve.kind, SegmentKind::Curve);
    let (truth, estimate) = with.section_means(curve);
    let sum = |v: &[f64; 8]| v[..4].iter().sum::<f64>();
    assert!(
        (sum(&estimate) - sum(&truth)).abs() < 0.02 * sum(&truth).abs(),
        "ΣF {} against {}",
        sum(&estimate),
        sum(&truth)
    );
    // The wheelsets that carry the curve (the trailing ones, 4.4 kN) within 15 %.
    for c in [1, 3] {
        assert!(
            (estimate[c] - truth[c]).abs() < 0.15 * truth[c].abs(),
            "{}: {} against {}",
            COLUMNS[c],
            estimate[c],
            truth[c]
        );
    }
    // Without the route the same frames read the curve's a_cd and V κ as forces.
    let without = run("demo", SensorSet::Onboard, 5, None, None, 0.0);
    let m = without.members(curve);
    for c in 0..4 {
        assert!(with.rms_error(c, &m) < 600.0, "{}", with.rms_error(c, &m));
        assert!(
            without.rms_error(c, &m) > 5_000.0,
            "{}",
            without.rms_error(c, &m)
        );
    }
    // The odometry, 0.9 % off, is corrected in the first transition: within a metre after
    // it, where the odometer alone has drifted by several.
    let after = (0..with.t.len())
        .find(|&i| with.position[i] > 520.0)
        .unwrap();
    let error = with.estimated_position[after] - with.position[after];
    assert!(
        error.abs() < 1.0,
        "{error} m off at {} m",
        with.position[after]
    );
    // The radius calibration on the wire: the trailer axles within 1e-4 and converged, the
    // motored ones (never free under this driver) NaN and not.
    let last = with.last.unwrap().longitudinal;
    let truth = with.radius_truth.unwrap();
    for w in [0, 1] {
        let e = last.radius_ratio[w] / truth[w] - 1.0;
        assert!(e.abs() < 1e-4, "axle {w}: {e:e}");
        assert_ne!(last.calibrated & (1 << w), 0, "axle {w} converged");
    }
    for w in [2, 3] {
        assert!(last.radius_ratio[w].is_nan());
        assert_eq!(last.calibrated & (1 << w), 0);
    }
    check_longitudinal(&with, "demo, onboard, seed 5", 0.90, 6e-4);
    let last = with.last.unwrap();
    assert!(
        last.health()
            .contains(EstimateHealth::WEAR_NUMBER_UNOBSERVED)
    );
    assert!(last.longitudinal.wear_number.iter().all(|t| t.is_nan()));
}

#[test]
fn on_the_demo_route_full_state_with_the_longitudinal_channels_estimates_the_wear_number() {
    // The reference set: full-state's 28 channels and onboard's longitudinal ones. The
    // lateral creepage is measured, so Tγ is estimated where ξ̄_x is (the trailer axles).
    let r = run(
        "demo",
        SensorSet::FullStateOnboard,
        5,
        None,
        Some("demo"),
        0.0,
    );
    assert_every_section(&r, "demo", 0.95, "full-state-onboard, seed 5");
    check_longitudinal(&r, "demo, full-state-onboard, seed 5", 0.90, 6e-4);
    let last = r.last.unwrap();
    assert!(
        !last
            .health()
            .contains(EstimateHealth::WEAR_NUMBER_UNOBSERVED)
    );
    // In the 800 m curve (truth 7.9 and 2.5 J/m on the trailer axles) the mean within 5 %.
    let curve = r.members(&sections("demo")[2]);
    for w in 0..4 {
        let estimated: Vec<usize> = curve
            .iter()
            .copied()
            .filter(|&i| r.tgamma[i][w].is_finite())
            .collect();
        if w >= 2 {
            assert!(estimated.is_empty(), "axle {w}: Tγ without a calibration");
            continue;
        }
        assert_eq!(estimated.len(), curve.len(), "axle {w}");
        let mean = |v: &Vec<[f64; 4]>| {
            estimated.iter().map(|&i| v[i][w]).sum::<f64>() / estimated.len() as f64
        };
        let (t, e) = (mean(&r.tgamma_truth), mean(&r.tgamma));
        assert!(
            t > 1.0 && (e - t).abs() < 0.05 * t,
            "axle {w}: Tγ {e} against {t} J/m"
        );
    }
}

/// The longitudinal estimate of an onboard run, while an axle brakes or drives above 5 m/s:
/// F_x R² ≥ `trailer_r2` on the trailer axles (0.98 on the motored bogie, whose torque
/// dominates its force), its σ honest to a factor of 2, and ξ̄_x only where the axle is
/// calibrated (the trailer axles; the motored ones never roll free under this driver), within
/// `creepage_rms` there (docs/estimator.md#longitudinal-estimation says what bounds it).
fn check_longitudinal(r: &Run, what: &str, trailer_r2: f64, creepage_rms: f64) {
    let last = r.last.unwrap();
    assert!(
        !last
            .health()
            .contains(EstimateHealth::LONGITUDINAL_UNOBSERVED)
    );
    for w in 0..4 {
        let (r2, z) = r.longitudinal_force_fit(w);
        let bound = if w < 2 { trailer_r2 } else { 0.98 };
        assert!(r2 >= bound, "{what}: axle {w} F_x R² {r2}");
        assert!(
            (0.3..2.0).contains(&z),
            "{what}: axle {w} F_x error / σ rms {z}"
        );
        let (rms, n) = r.longitudinal_creepage_error(w);
        if w < 2 {
            assert!(
                n > 10_000 && rms < creepage_rms,
                "{what}: axle {w} ξ̄_x rms {rms:e} over {n}"
            );
        } else {
            assert_eq!(n, 0, "{what}: axle {w} has a creepage but no calibration");
        }
    }
}

#[test]
fn on_the_demo_route_full_state_estimates_score_095_in_every_section_and_see_the_split() {
    let r = run("demo", SensorSet::FullState, 5, None, Some("demo"), 0.0);
    assert_every_section(&r, "demo", 0.95, "full-state, seed 5");
    // The full-state set measures the wheelsets' displacements: it sees how the curve's load
    // is split between them, each within 2 % of the curve's load per wheelset.
    let (truth, estimate) = r.section_means(&sections("demo")[2]);
    let load = truth[..4].iter().sum::<f64>().abs() / 4.0;
    for c in 0..8 {
        assert!(
            (estimate[c] - truth[c]).abs() < 0.02 * load,
            "{}: {} against {}",
            COLUMNS[c],
            estimate[c],
            truth[c]
        );
    }
}

#[test]
fn a_position_error_shows_in_the_transitions_and_a_position_off_the_route_is_flagged() {
    // The inertial set with the true position, then 5 m ahead of it: in the transitions the
    // quasi-static force ramps (8 kN over 80 m here), so the error grows there and only there.
    let exact = run(
        "demo",
        SensorSet::Inertial,
        6,
        Some(60.0),
        Some("demo"),
        0.0,
    );
    let ahead = run(
        "demo",
        SensorSet::Inertial,
        6,
        Some(60.0),
        Some("demo"),
        5.0,
    );
    let transition = exact.members(&sections("demo")[1]);
    let tangent = exact.members(&sections("demo")[0]);
    // The wheelsets' forces: the inertial sensors carry their sum, m a_cd, whatever the
    // position; the split is the model's, at the position the estimator believes.
    let rms_f = |r: &Run, m: &[usize]| (0..4).map(|c| r.rms_error(c, m)).sum::<f64>() / 4.0;
    let (e0, e5) = (rms_f(&exact, &transition), rms_f(&ahead, &transition));
    eprintln!("F rms error in the transition: {e0:.0} → {e5:.0} N");
    assert!(
        e5 > 1.5 * e0 && e5 > 200.0,
        "F error in the transition: {e0:.0} → {e5:.0} N"
    );
    let (t0, t5) = (rms_f(&exact, &tangent), rms_f(&ahead, &tangent));
    eprintln!("F rms error on the tangent: {t0:.0} → {t5:.0} N");
    assert!(
        (t5 - t0).abs() < 0.05 * t0,
        "on the tangent: {t0:.0} → {t5:.0} N"
    );
    assert_eq!(exact.off_route_frames, 0);
    // 2 km off a 1.6 km route: every frame is flagged and counted, and estimated as on
    // tangent track.
    let off = run(
        "demo",
        SensorSet::Inertial,
        6,
        Some(5.0),
        Some("demo"),
        2000.0,
    );
    assert_eq!(off.off_route_frames, off.t.len() as u64);
    assert!(
        off.health
            .iter()
            .all(|h| h.contains(EstimateHealth::OFF_ROUTE))
    );
    assert!(
        exact
            .health
            .iter()
            .all(|h| !h.contains(EstimateHealth::OFF_ROUTE))
    );
}

#[test]
#[ignore = "long suite: the 12 km line route, four seeds, two sensor sets"]
fn on_the_line_route_the_filter_scores_by_section_on_four_held_out_seeds() {
    // Held-out seeds (settings were chosen on seed 3); the measured R² of every section are
    // in docs/estimator.md. The full-state set meets 0.95 everywhere but in the 400 m curve
    // (0.942 at worst, seed 4): asserted at 0.94. The onboard set's exceptions, where the
    // split of the curve's load between the wheelsets rests on a model that knows neither the
    // adhesion (very low on the 600 m curve, wet on the 1200 m one) nor the traction's yaw
    // moment on the motored bogie in a tight curve: the 400 m curve and its transitions
    // (sections 5–7), the 600 m curve and its exit (18, 19), M in the 1200 m curve and its
    // exit (2, 3).
    let line = sections("line");
    for seed in [4, 5, 6, 7] {
        let full = run("line", SensorSet::FullState, seed, None, Some("line"), 0.0);
        assert_every_section(&full, "line", 0.94, &format!("full-state seed {seed}"));
        let onboard = run("line", SensorSet::Onboard, seed, None, Some("line"), 0.0);
        // Longitudinal: F_x R² 0.957–0.973 on the trailer axles and ξ̄_x 2.5e-4 rms on
        // seeds 2–6 (lab longitudinal); the radar's scale within the 0.2 % at the end.
        let what = format!("line, onboard, seed {seed}");
        check_longitudinal(&onboard, &what, 0.93, 3.5e-4);
        let scale = onboard.last.unwrap().longitudinal.speed_scale;
        let truth = onboard.radar_scale.unwrap();
        assert!(
            (scale / truth - 1.0).abs() < 2e-3,
            "{what}: radar scale {scale} against {truth}"
        );
        for s in &line {
            let exempt = |c: usize| match s.index {
                5..=7 | 18 | 19 => true,
                2 | 3 => c >= 4,
                _ => false,
            };
            for (c, v) in onboard.section_r2(s).iter().enumerate() {
                if !exempt(c) {
                    assert!(
                        *v >= 0.90,
                        "onboard seed {seed}: {} {}: R² {v:.3}",
                        s.name(),
                        COLUMNS[c]
                    );
                }
            }
        }
    }
}
