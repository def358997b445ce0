//! Experiment (issue #22, item 1): what the longitudinal estimates tell of the adhesion level.
//! On a route with the onboard set, the calibration and the longitudinal estimation of the
//! estimator, then `adhesion_monitor::longitudinal` on each axle's (F_x, ξ̄_x). Prints, per
//! true level at the axle (the majority of a window's samples), the axle-seconds of windows
//! judged each level, pair or unknown, the share right (a pair is right when it holds the
//! truth), and the adhesion in use |F_x| / (2 Q) per true level. Run with
//! `cargo run --release -p lab --bin longitudinal_levels -- demo 1` (`CREEP_LAW=polach2005`,
//! `DRIVER=coasting`; knobs `WINDOW`, `MARGIN`, `PER_INDEPENDENT`, `MIN_FORCE`,
//! `MAX_CURVATURE`, `TRACE`).

use adhesion_monitor::longitudinal::{LongitudinalConfig, LongitudinalEvidence, Verdict};
use rayon::prelude::*;
use vehicle_model::*;

/// Decisions: the four levels, the three neighbouring pairs, unknown.
type Tally = [[f64; 8]; 4];

const DECISIONS: [&str; 8] = [
    "dry",
    "wet",
    "low",
    "very low",
    "dry or wet",
    "wet or low",
    "low or very low",
    "unknown",
];

/// One seed's tally, its (μ0, adhesion in use) samples and the axle-seconds left out in blends.
struct SeedResult {
    tally: Tally,
    used: Vec<(f64, f64)>,
    blended: f64,
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (route, seeds) = lab::route_and_seeds(&args);
    // CREEP_LAW=polach2005 runs the route under the other creep-law preset (MODEL.md §12).
    let route = lab::route_with_env_creep_law(route);
    let law = route.creep_law();
    let d = LongitudinalConfig::default();
    let config = LongitudinalConfig {
        window_s: lab::env_number("WINDOW", d.window_s),
        margin: lab::env_number("MARGIN", d.margin),
        samples_per_independent: lab::env_number("PER_INDEPENDENT", d.samples_per_independent),
        min_force: lab::env_number("MIN_FORCE", d.min_force),
        max_curvature: lab::env_number("MAX_CURVATURE", d.max_curvature),
        ..d
    };
    let results: Vec<SeedResult> = seeds
        .par_iter()
        .map(|&seed| {
            let params = VehicleParams::ward2011();
            let mut sim = lab::onboard_simulation(&route, seed);
            let mut estimation = lab::OnboardEstimation::new(&params);
            let mut evidence = LongitudinalEvidence::new(&params, law, config);
            let mut tally: Tally = [[0.0; 8]; 4];
            let mut truth_level = [[0usize; 4]; N_WHEELSETS];
            // A window with a sample in one of the schedule's blends between levels (20 m
            // where μ0 ramps from one level to the next) has no true level: left out.
            let mut blend = [false; N_WHEELSETS];
            let mut blended = 0.0;
            let mut used = Vec::new();
            for s in sim.by_ref() {
                let Some((_, _, out)) = estimation.step(&s) else { continue };
                let Some(lt) = s.truth.longitudinal else { continue };
                let trace_from = lab::env_number("TRACE_T", f64::INFINITY);
                if s.t >= trace_from && s.t < trace_from + 3.0 && s.seq % 100 == 0 {
                    let k = lab::env_number("TRACE_AXLE", 0.0) as usize;
                    let a = &out[k];
                    eprintln!(
                        "t {:.1} s {:.0} V {:.2} Fx {:.0}/{:.0} sd {:.0} xi {:.2e}/{:.2e} sd {:.1e} mu0 {:.2} T {:.0} protection {}",
                        s.t, s.position, s.speed, a.force, lt.longitudinal_force[k], a.force_sd,
                        a.creepage, lt.mean_creepage_x[k], a.creepage_sd, s.truth.adhesion[k].mu0,
                        lt.torque[k], lt.protection_active[k]
                    );
                }
                let sample = lab::longitudinal_sample(&route, &s, &out, &estimation.longitudinal);
                for w in Wheelset::ALL {
                    let i = w.index();
                    if evidence.usable(&sample, w).is_ok() {
                        let mu0 = s.truth.adhesion[i].mu0;
                        let level = AdhesionLevel::nearest(mu0);
                        if (mu0 - level.params().mu0).abs() > 0.005 {
                            blend[i] = true;
                        }
                        truth_level[i][level as usize] += 1;
                        if s.seq % 100 == 0 {
                            used.push((mu0, out[i].force.abs() / (2.0 * params.wheel_load())));
                        }
                    }
                }
                let Some(judged) = evidence.push(&sample) else { continue };
                for w in Wheelset::ALL {
                    let i = w.index();
                    let j = judged[i];
                    if j.samples == 0 {
                        continue;
                    }
                    if std::mem::take(&mut blend[i]) {
                        blended += f64::from(j.samples) * 1e-3;
                        truth_level[i] = [0; 4];
                        continue;
                    }
                    let truth = (0..4).max_by_key(|&k| truth_level[i][k]).unwrap_or(0);
                    let decided = match j.verdict {
                        Verdict::Level(l) => l as usize,
                        Verdict::Pair(l) => 4 + l as usize,
                        Verdict::Unknown(_) => 7,
                    };
                    tally[truth][decided] += f64::from(j.samples) * 1e-3;
                    let wrong = !j.verdict.holds(AdhesionLevel::ALL[truth]) && decided != 7;
                    if wrong && std::env::var("TRACE").is_ok() {
                        eprintln!(
                            "seed {seed} {} t {:.1} s {:.0} m: true {:?} decided {}",
                            w.name(),
                            s.t,
                            s.position,
                            truth_level[i],
                            DECISIONS[decided]
                        );
                    }
                    truth_level[i] = [0; 4];
                }
            }
            SeedResult {
                tally,
                used,
                blended,
            }
        })
        .collect();
    let mut total: Tally = [[0.0; 8]; 4];
    for t in results.iter().map(|r| &r.tally) {
        for (row, r) in total.iter_mut().zip(t) {
            for (x, y) in row.iter_mut().zip(r) {
                *x += y;
            }
        }
    }
    println!(
        "creep law {}, driver {}, {config:?}; axle-seconds of judged windows ({:.1} s in the schedule's blends left out)",
        law.name(),
        lab::env_driver().name(),
        results.iter().map(|r| r.blended).sum::<f64>()
    );
    println!("| true level | {} | right |", DECISIONS.join(" | "));
    println!("|---{}|---|", "|---".repeat(DECISIONS.len()));
    for (k, row) in total.iter().enumerate() {
        let holds = |d: usize| d == k || (4..7).contains(&d) && (d - 4 == k || d - 3 == k);
        let decided: f64 = row[..7].iter().sum();
        let right: f64 = (0..7).filter(|&d| holds(d)).map(|d| row[d]).sum();
        let cells: Vec<String> = row.iter().map(|x| format!("{x:.1}")).collect();
        println!(
            "| {} | {} | {:.0} % of {decided:.1} s decided |",
            AdhesionLevel::ALL[k].name(),
            cells.join(" | "),
            100.0 * right / decided.max(1e-9)
        );
    }
    for level in AdhesionLevel::ALL {
        let mu: Vec<f64> = results
            .iter()
            .flat_map(|r| r.used.iter())
            .filter(|(mu0, _)| AdhesionLevel::nearest(*mu0) == level)
            .map(|(_, m)| *m)
            .collect();
        if !mu.is_empty() {
            let max = mu.iter().copied().fold(0.0, f64::max);
            let mean = mu.iter().sum::<f64>() / mu.len() as f64;
            println!(
                "{}: adhesion in use |F_x| / 2Q mean {mean:.3}, largest {max:.3} ({} samples)",
                level.name(),
                mu.len()
            );
        }
    }
}
