//! Experiment (issue #22, dry against wet): calibrate a motored axle's radius while it brakes,
//! against the creep law at the level the trailer axles judge at the same time. The estimator
//! gives the trailer axles' (F_x, ξ̄_x) and the monitor's longitudinal evidence their level;
//! a motored axle that never rolls free has no creepage, only its apparent one at the nominal
//! radius, ξ_a = Ω r0 / v̂ − 1 ≈ ξ̄_x + δ with δ = r0 / q_w − 1 (q_w its radius in the radar's
//! units). In each 0.2 s window in which both trailer axles have held one level (dry, wet, or
//! `dry_or_wet`, read on the dry curve) for the last HOLD windows at confidence ≥ CONF, and
//! the motored axle brakes usably, δ_w = mean ξ_a + ξ_L(mean |F_x|). δ̂ is their mean.
//! Prints per run the error δ̂ − δ at checkpoints, the windows and the windows' scatter over
//! √n. `cargo run --release -p lab --bin cross_axle_calibration -- line 2,3` (LAWS,
//! SCHEDULES as `route_judgement`).

use adhesion_monitor::longitudinal::{
    LongitudinalConfig, LongitudinalEvidence, LongitudinalSample, Verdict, curvature_under,
};
use estimator::stage::{EstimatorStage, StageSettings};
use rayon::prelude::*;
use shm_types::AxleHealth;
use vehicle_model::adhesion::AdhesionSchedule;
use vehicle_model::onboard::{omega_channel, wsp_channel};
use vehicle_model::polach::{AdhesionLevel, ContactPatch};
use vehicle_model::route_simulation::{RouteRun, RouteSimulation};
use vehicle_model::*;

const CHECKPOINTS: [f64; 4] = [120.0, 240.0, 400.0, 1e9];
const MOTORED: [usize; 2] = [2, 3];

#[derive(Default, Clone, Copy)]
struct Acc {
    n: f64,
    s: f64,
    ss: f64,
    /// Σ σ_F / (dF/dξ): the force's σ as a creepage, whose gain part is common to every window.
    sd: f64,
}

fn list(name: &str, default: &str) -> Vec<String> {
    std::env::var(name)
        .unwrap_or_else(|_| default.into())
        .split(',')
        .map(|s| s.trim().to_string())
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (route, seeds) = lab::route_and_seeds(&args);
    let hold = lab::env_number("HOLD", 5.0) as usize;
    let conf = lab::env_number("CONF", 0.9);
    let mut jobs = Vec::new();
    for law in list("LAWS", "table1,polach2005") {
        for schedule in list("SCHEDULES", "route,dry,wet") {
            for &seed in &seeds {
                jobs.push((law.clone(), schedule.clone(), seed));
            }
        }
    }
    let params = VehicleParams::ward2011();
    let r0 = params.geometry.rolling_radius;
    let rows: Vec<String> = jobs
        .par_iter()
        .map(|(law, schedule, seed)| {
            let law_v = CreepLaw::from_name(law).unwrap();
            let mut simulated = route.with_creep_law(law_v).unwrap();
            if schedule != "route" {
                let level = AdhesionLevel::from_name(schedule).unwrap();
                simulated = simulated.with_adhesion(AdhesionSchedule::constant(level)).unwrap();
            }
            let run = RouteRun {
                seed: *seed,
                sensors: SensorSet::Onboard,
                driver: lab::env_driver(),
                ..RouteRun::standard(simulated)
            };
            let sim = RouteSimulation::new(&params, &run).unwrap();
            let scale = 1.0 + sim.sensor_errors().unwrap().radar_scale;
            let truth = sim.dynamics().radius().map(|r| r0 / (r * scale) - 1.0);
            let mut stage = EstimatorStage::new(StageSettings {
                route: Some(route.clone()),
                ..StageSettings::shipped()
            });
            let mut evidence = LongitudinalEvidence::new(&params, law_v, LongitudinalConfig::default());
            let config = *evidence.config();
            let patch = ContactPatch::new(&params);
            let levels = AdhesionLevel::ALL.map(|l| law_v.params(l));
            let mut history: Vec<Option<AdhesionLevel>> = Vec::new();
            let mut window = [(0.0f64, 0.0f64, 0.0f64, 0u32, 0.0f64); 2]; // Σξ_a, Σ|F|, Σv, n, Σσ_F
            let mut acc = [Acc::default(); 2];
            let mut errors = [[f64::NAN; CHECKPOINTS.len()]; 2];
            let mut next = 0;
            for s in sim {
                let frame = s.frame();
                let rec = stage.estimate(&frame, SensorSet::Onboard).unwrap();
                let curvature = if rec.position.is_finite() {
                    curvature_under(&route, rec.position, 15.0 + 3.0 * rec.position_sd.max(0.0))
                } else {
                    f64::NAN
                };
                let sample = LongitudinalSample::from_record(&rec, curvature);
                for (k, &i) in MOTORED.iter().enumerate() {
                    let w = Wheelset::ALL[i];
                    let (Some(omega), Some(wsp)) =
                        (frame.channel(omega_channel(w)), frame.channel(wsp_channel(w)))
                    else {
                        continue;
                    };
                    let f = sample.force[i];
                    let ok = wsp == 0.0
                        && sample.speed >= config.min_speed
                        && f <= -config.min_force
                        && curvature.abs() <= config.max_curvature
                        && !sample.health.intersects(adhesion_monitor::longitudinal::UNUSABLE)
                        && !sample.axle_health[i]
                            .intersects(AxleHealth::TACHOMETER_FAILED.union(AxleHealth::TORQUE_MISSING));
                    if ok {
                        let x = &mut window[k];
                        x.0 += omega * r0 / sample.speed - 1.0;
                        x.1 += f.abs();
                        x.2 += sample.speed;
                        x.3 += 1;
                        x.4 += sample.force_sd[i];
                    }
                }
                if let Some(j) = evidence.push(&sample) {
                    let level_of = |v: Verdict| match v {
                        Verdict::Level(l @ (AdhesionLevel::Dry | AdhesionLevel::Wet)) => Some(l),
                        Verdict::Pair(AdhesionLevel::Dry) => Some(AdhesionLevel::Dry),
                        _ => None,
                    };
                    let trailer = match (level_of(j[0].verdict), level_of(j[1].verdict)) {
                        (Some(a), Some(b)) if a == b && j[0].confidence >= conf && j[1].confidence >= conf => Some(a),
                        _ => None,
                    };
                    history.push(trailer);
                    let n = history.len();
                    let held = n >= hold && history[n - hold..].iter().all(|h| *h == trailer) && trailer.is_some();
                    for k in 0..2 {
                        let x = std::mem::take(&mut window[k]);
                        if !held || x.3 < config.min_samples {
                            continue;
                        }
                        let m = f64::from(x.3);
                        let level = trailer.unwrap();
                        let adh = &levels[level as usize];
                        if let Some(xi) = patch.axle_creepage(x.1 / m, x.2 / m, adh) {
                            let d = x.0 / m + xi;
                            let h = 1e-6;
                            let slope = 2.0
                                * (patch.force(xi + h, 0.0, x.2 / m, adh)
                                    - patch.force((xi - h).max(0.0), 0.0, x.2 / m, adh))
                                / (xi + h - (xi - h).max(0.0));
                            acc[k].sd += x.4 / m / slope;
                            acc[k].n += 1.0;
                            acc[k].s += d;
                            acc[k].ss += d * d;
                        }
                    }
                }
                while next < CHECKPOINTS.len() && s.t >= CHECKPOINTS[next] {
                    for k in 0..2 {
                        errors[k][next] = acc[k].s / acc[k].n - truth[MOTORED[k]];
                    }
                    next += 1;
                }
            }
            let mut out = String::new();
            for k in 0..2 {
                let a = acc[k];
                let mean = a.s / a.n;
                let sd = ((a.ss / a.n - mean * mean).max(0.0) / a.n).sqrt();
                let end = mean - truth[MOTORED[k]];
                let force_sd = a.sd / a.n;
                let cols: Vec<String> = errors[k][..3].iter().map(|e| format!("{e:+.1e}")).collect();
                out.push_str(&format!(
                    "| {law} | {schedule} | {seed} | {} | {} | {end:+.1e} | {sd:.1e} | {force_sd:.1e} | {:.1} | {:.0} |\n",
                    Wheelset::ALL[MOTORED[k]].name(),
                    cols.join(" | "),
                    end / sd.hypot(force_sd),
                    a.n
                ));
            }
            eprint!("{out}");
            out
        })
        .collect();
    println!("HOLD {hold} windows, confidence ≥ {conf}");
    println!(
        "| law | schedule | seed | axle | 120 s | 240 s | 400 s | end | scatter/√n | σ_F/slope | end/σ | windows |\n|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for r in rows {
        print!("{r}");
    }
}
