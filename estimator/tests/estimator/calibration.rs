//! The radius calibration against the radar on simulated routes with the onboard set.

use estimator::calibration::{CalibrationSettings, RadiusCalibration};
use vehicle_model::route_simulation::{DriverStyle, RouteRun, RouteSimulation};
use vehicle_model::*;

/// The calibration at `at` seconds and at the end of a run of `route` with seed `seed` and
/// `driver`, and each axle's true radius in radar units, r_w (1 + k).
fn calibrate(
    route: &str,
    seed: u64,
    at: f64,
    driver: DriverStyle,
) -> (RadiusCalibration, RadiusCalibration, [f64; 4]) {
    let run = RouteRun {
        seed,
        sensors: SensorSet::Onboard,
        driver,
        ..RouteRun::standard(Route::preset(route).unwrap())
    };
    let mut sim = RouteSimulation::new(&VehicleParams::ward2011(), &run).unwrap();
    let scale = 1.0 + sim.sensor_errors().unwrap().radar_scale;
    let truth = sim.dynamics().radius().map(|r| r * scale);
    let mut c = RadiusCalibration::new(CalibrationSettings::default());
    let mut early = None;
    for s in sim.by_ref() {
        c.update(&s.frame());
        if s.t >= at && early.is_none() {
            early = Some(c.clone());
        }
    }
    (early.unwrap(), c, truth)
}

#[test]
fn free_rolling_axles_learn_their_radius_in_radar_units_to_a_ten_thousandth_within_a_minute() {
    // Settings chosen on `demo` and `line` with seed 1; the lab's `calibration` program
    // reports seeds 2–6 on `line` (docs/estimator.md).
    let (at_60, end, truth) = calibrate("demo", 1, 60.0, DriverStyle::Tracking);
    for w in [Wheelset::FF, Wheelset::FR] {
        let q = at_60
            .ratio(w)
            .expect("the trailer axles roll free under traction");
        let error = q.radius / truth[w.index()] - 1.0;
        assert!(error.abs() < 1e-4, "{w:?}: {error:.2e} after 60 s");
        // The errors learnt away are ±1 % (radius) and ±0.5 % (radar).
        assert!(q.frames > 30_000 && !q.steady, "{q:?}");
    }
    // This driver never lets the motored axles roll free (traction or brake at every frame
    // above 5 m/s): they are not calibrated, and say so.
    for w in [Wheelset::RF, Wheelset::RR] {
        assert!(end.ratio(w).is_none(), "{w:?}");
    }
}

#[test]
fn under_a_coasting_ato_the_motored_axles_are_calibrated_with_their_spin_deceleration_fitted() {
    // `demo` seed 1 with the coasting driver: the motored axles roll free while it coasts
    // (19 % of the frames). `demo` is too short for the block tier's 10 s, so this is the
    // first tier, which takes the coasting deceleration's creepage (2e-5 to 4e-5 with their
    // 1000 kg m²) for radius: within 6.2e-5 on seeds 1–6 (`DRIVER=coasting lab calibration
    // demo`); on `line` the block tier fits it (docs/estimator.md#radius-calibration).
    let (_, end, truth) = calibrate("demo", 1, 60.0, DriverStyle::Coasting);
    for w in Wheelset::ALL {
        let q = end.ratio(w).expect("every axle rolls free while coasting");
        let error = q.radius / truth[w.index()] - 1.0;
        assert!(q.is_calibrated(), "{w:?}: {q:?}");
        assert!(
            error.abs() < 1e-4 && error.abs() < 4.0 * q.sd / q.radius,
            "{w:?}: {error:.2e} ({q:?})"
        );
    }
}

#[test]
#[ignore = "long suite: a 10-minute run of the line route"]
fn on_the_line_route_the_steady_tier_removes_the_acceleration_and_curve_bias() {
    let (at_60, end, truth) = calibrate("line", 1, 60.0, DriverStyle::Tracking);
    for w in [Wheelset::FF, Wheelset::FR] {
        let early = at_60.ratio(w).unwrap();
        let q = end.ratio(w).unwrap();
        let (e0, e) = (
            early.radius / truth[w.index()] - 1.0,
            q.radius / truth[w.index()] - 1.0,
        );
        assert!(e0.abs() < 1e-4, "{w:?}: {e0:.2e} after 60 s");
        assert!(q.steady, "{q:?}");
        assert!(
            e.abs() < 4.0 * q.sd / q.radius && e.abs() < 2e-5,
            "{w:?}: {e:.2e} ({q:?})"
        );
    }
}
