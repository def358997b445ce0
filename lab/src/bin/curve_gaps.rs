//! Experiment: can a curve's unobserved creepages be predicted well enough to tell one
//! level from another there by the longitudinal evidence? In a curve each wheel carries the
//! curving creepage ±d and the lateral ξ_y besides the axle's mean ξ̄_x, and the cant
//! deficiency moves load to the outer wheel. Over each seed's excited curve time (|κ| > 2e-4,
//! true |F_x| ≥ 1 kN, above 5 m/s), at the true ξ̄_x and the true level, the axle force
//! predicted five ways against the truth's F_x, relative error (median and 90th percentile of
//! its magnitude): as on straight track, 2 F(ξ̄_x); with the true d and ξ_y at equal wheel
//! loads; with them and the quasi-static load transfer (`Curving::axle_force`, what the
//! monitor scores; it should give the truth's force back); with the quasi-static curving
//! solution's creepages (`RouteCurving`, the estimator's known input: d = l0 κ + λ y / r0,
//! ξ_y = −ψ); with the 36-state filter's estimate of them for the sensor set `SET`
//! (`onboard`, the default, or `full-state-onboard`: d = l0 (ψ̇/V + κ) + λ y / r0 of the
//! estimated states, ξ_y the estimated ẏ/V − ψ, as `CurvingObserver` takes them). Then, with
//! the quasi-static and the estimated creepages, the relative force gap to the nearest other
//! level: the share of the time above 12.2 % (what the monitor's 5 % model error needs at its
//! margin). Every 10th frame; `TRACE_FROM=t` prints RF for 4 s from t. `CREEP_LAW=polach2005
//! SCHEDULE=wet SET=onboard cargo run --release -p lab --bin curve_gaps -- line 2,3`.

use adhesion_monitor::classifier::Curving;
use estimator::stage::{EstimatorStage, StageSettings};
use vehicle_model::polach::{ContactPatch, PolachParams};
use vehicle_model::quasi_static::RouteCurving;
use vehicle_model::route_simulation::{RouteRun, RouteSimulation};
use vehicle_model::*;

/// The axle's longitudinal force (N, magnitude) at mean creepage `mean` with the curving
/// creepage `d`, lateral `xi_y` and load transfer `dq` (N).
fn axle_force(
    patch: &ContactPatch,
    mean: f64,
    (d, xi_y, dq): (f64, f64, f64),
    v: f64,
    adh: &PolachParams,
) -> f64 {
    Curving {
        differential: d,
        lateral: xi_y,
        load_transfer: dq,
    }
    .axle_force(patch, mean, v, adh)
    .abs()
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (route, seeds, levels) = lab::env_route_and_levels(&args);
    let params = VehicleParams::ward2011();
    let patch = ContactPatch::new(&params);
    let curving = RouteCurving::new(&params, &route);
    let g = params.geometry.clone();
    let transfer = vehicle_model::curving::load_transfer_per_acd(&params);
    let set = SensorSet::from_name(&std::env::var("SET").unwrap_or("onboard".into()))
        .expect("SET: onboard or full-state");
    for seed in seeds {
        let run = RouteRun {
            seed,
            sensors: set,
            driver: lab::env_driver(),
            ..RouteRun::standard(route.clone())
        };
        let sim = RouteSimulation::new(&params, &run).expect("a preset route runs");
        let mut stage = EstimatorStage::new(StageSettings {
            route: Some(route.clone()),
            ..StageSettings::shipped()
        });
        // Relative errors: straight-track law, true curving creepages, quasi-static ones,
        // estimated ones.
        let mut errors: [Vec<f64>; 5] = Default::default();
        let mut gaps: [Vec<f64>; 2] = Default::default();
        let mut excited = [0u64; 2];
        // d and ξ_y: truth against the quasi-static solution and against the filter's.
        let mut d_error: [Vec<f64>; 2] = Default::default();
        let mut y_error: [Vec<f64>; 2] = Default::default();
        let mut dt = f64::NAN;
        let mut last_t = f64::NAN;
        for (k, s) in sim.enumerate() {
            let e = stage
                .estimate(&s.frame(), set)
                .expect("the shipped smoother");
            if k % 10 != 0 || s.speed < 5.0 {
                continue;
            }
            if dt.is_nan() && last_t.is_finite() {
                dt = s.t - last_t;
            }
            last_t = s.t;
            let lt = s.truth.longitudinal.as_ref().expect("a route run");
            let qs = curving.at(&route, lt.distance, s.speed, lt.acceleration);
            let geometry = vehicle_model::curving::TrackGeometry::at(
                &route,
                lt.distance,
                s.speed,
                curving.linear().body_x(),
            );
            let in_curve = lt.curvature.abs() > 2e-4;
            for w in Wheelset::ALL {
                let i = w.index();
                let f = lt.longitudinal_force[i].abs();
                if f < 1000.0 {
                    continue;
                }
                excited[usize::from(in_curve)] += 1;
                if !in_curve {
                    continue;
                }
                let Some(truth) = levels.iter().position(|p| *p == s.truth.adhesion[i]) else {
                    continue;
                };
                let b = w.body();
                let kappa = geometry.point[b.index()].curvature;
                let d_qs = g.half_contact_distance * kappa
                    + g.conicity * qs.coordinates[b.dof_y()] / g.rolling_radius;
                let y_qs = -qs.coordinates[b.dof_psi()];
                let d_est = g.half_contact_distance
                    * (e.states[b.state_psidot()] / s.speed + kappa)
                    + g.conicity * e.states[b.state_y()] / g.rolling_radius;
                let y_est = e.creepage[i];
                let dq = transfer * geometry.point[b.index()].cant_deficiency_acceleration(s.speed);
                let c = &s.truth.contacts[i];
                let window = lab::env_number("TRACE_FROM", f64::INFINITY);
                if s.t >= window && s.t < window + 4.0 && k % 100 == 0 && w == Wheelset::RF {
                    let l = &e.longitudinal;
                    let at = |level: usize| {
                        axle_force(
                            &patch,
                            l.creepage[i],
                            (d_est, y_est, dq),
                            s.speed,
                            &levels[level],
                        )
                    };
                    println!(
                        "t {:.2} κ {kappa:.2e} F true {:.0} est {:.0}±{:.0}; ξ̄ true {:.2e} est {:.2e}±{:.1e}; d true {:.2e} est {:.2e}; ξ_y true {:.2e} est {:.2e}; at est: dry {:.0} wet {:.0} low {:.0}",
                        s.t,
                        lt.longitudinal_force[i],
                        l.force[i],
                        l.force_sd[i],
                        lt.mean_creepage_x[i],
                        l.creepage[i],
                        l.creepage_sd[i],
                        s.truth.contacts[i].creepage_x,
                        d_est,
                        s.truth.contacts[i].creepage_y,
                        y_est,
                        at(0),
                        at(1),
                        at(2)
                    );
                }
                d_error[0].push((d_qs - c.creepage_x).abs());
                y_error[0].push((y_qs - c.creepage_y).abs());
                d_error[1].push((d_est - c.creepage_x).abs());
                y_error[1].push((y_est - c.creepage_y).abs());
                let mean = lt.mean_creepage_x[i];
                let adh = &levels[truth];
                let predicted = [
                    2.0 * patch.force(mean.abs(), 0.0, s.speed, adh),
                    axle_force(
                        &patch,
                        mean,
                        (c.creepage_x, c.creepage_y, 0.0),
                        s.speed,
                        adh,
                    ),
                    axle_force(&patch, mean, (c.creepage_x, c.creepage_y, dq), s.speed, adh),
                    axle_force(&patch, mean, (d_qs, y_qs, dq), s.speed, adh),
                    axle_force(&patch, mean, (d_est, y_est, dq), s.speed, adh),
                ];
                for (e, p) in errors.iter_mut().zip(predicted) {
                    e.push((p - f) / f);
                }
                for (gaps, (d, y)) in gaps.iter_mut().zip([(d_qs, y_qs), (d_est, y_est)]) {
                    let own = axle_force(&patch, mean, (d, y, dq), s.speed, adh);
                    let gap = (0..4)
                        .filter(|&l| l != truth)
                        .map(|l| {
                            (axle_force(&patch, mean, (d, y, dq), s.speed, &levels[l]) - own).abs()
                                / own
                        })
                        .fold(f64::INFINITY, f64::min);
                    gaps.push(gap);
                }
            }
        }
        let seconds = dt;
        println!(
            "seed {seed}, {}: excited axle-s straight {:.0}, curve {:.0} ({:.1} % in curves)",
            set.name(),
            excited[0] as f64 * seconds,
            excited[1] as f64 * seconds,
            100.0 * excited[1] as f64 / (excited[0] + excited[1]).max(1) as f64
        );
        for (name, e) in [
            "straight law",
            "true d, ξ_y, equal loads",
            "true d, ξ_y",
            "quasi-static d, ξ_y",
            "estimated d, ξ_y",
        ]
        .iter()
        .zip(errors.iter_mut())
        {
            let signed = quantile(e, 0.5);
            let mut magnitude: Vec<f64> = e.iter().map(|x| x.abs()).collect();
            println!(
                "  force error, {name}: median {:.1} %, p90 {:.1} % (signed median {:+.1} %)",
                100.0 * quantile(&mut magnitude, 0.5),
                100.0 * quantile(&mut magnitude, 0.9),
                100.0 * signed
            );
        }
        for (k, name) in ["quasi-static", "estimated"].iter().enumerate() {
            println!(
                "  {name} against truth: |Δd| median {:.2e} p90 {:.2e}; |Δξ_y| median {:.2e} p90 {:.2e}",
                quantile(&mut d_error[k], 0.5),
                quantile(&mut d_error[k], 0.9),
                quantile(&mut y_error[k], 0.5),
                quantile(&mut y_error[k], 0.9)
            );
            let n = gaps[k].len().max(1) as f64;
            let above = |t: f64| 100.0 * gaps[k].iter().filter(|g| **g > t).count() as f64 / n;
            println!(
                "  gap to the nearest other level ({name} creepages): > 5 %: {:.1} %, > 12.2 %: {:.1} %, > 20 %: {:.1} %",
                above(0.05),
                above(0.122),
                above(0.2)
            );
        }
    }
}
