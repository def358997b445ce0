//! Experiment: how far apart the levels' creep curves are at the forces a route really
//! carries: a bound on telling one level from the others by the longitudinal evidence, for
//! any classifier. First the creepage of each level at 0.5–12 kN per axle (20 and 33 m/s). Then, over
//! each seed's braked and traction time above 5 m/s (true |F_x| ≥ 1 kN, the evaluation's
//! "excited" time), the gap from the true level's creepage at the true force to the nearest
//! other level's (a level that cannot carry the force is infinitely far): the share of that
//! time whose gap exceeds 1e-5 … 4e-4, on straight track (|κ| ≤ 2e-4) and in curves. An
//! observer that knew the force exactly and the creepage to σ needs a gap of z σ to tell the
//! level in one window (z = √(2 × margin) = 2.45 at the monitor's margin 3). The same in
//! force: at the true level's creepage, each other level's force against the true one,
//! relative; an observer that knew the creepage exactly but the law only to a relative σ
//! (the monitor's model error, 5 %) needs z σ of it: the share above 12.2 %.
//! And the same observer at the creepage errors the estimator and the monitor really have,
//! per kind of axle (`MOTORED_SD`, default 1.0e-4: a motored axle's window-mean error,
//! 6.5–9.3e-5 by `traction_reference`, beside its law offset's, carried from a dry day and
//! off by 1.3–9.2e-5 (`OFFSETS=1 … route_judgement`); `TRAILER_SD`, default 6.0e-5: the speed's part, the trailers' radius being
//! calibrated): the share of straight-track time whose gap exceeds z = 2.45 of the axle's σ,
//! per kind, and for the motored axles by force (0.5 kN bins). That share bounds the time
//! any window classifier at the monitor's margin can give one level there.
//! Every 10th frame. `CREEP_LAW=polach2005 SCHEDULE=wet cargo run --release -p lab --bin
//! level_gaps -- line 2,3`.

use vehicle_model::polach::{AdhesionLevel, ContactPatch};
use vehicle_model::*;

const GAPS: [f64; 7] = [1e-5, 2e-5, 5e-5, 1e-4, 1.5e-4, 2e-4, 4e-4];
/// Relative force gaps.
const FORCE_GAPS: [f64; 4] = [0.05, 0.1, 0.122, 0.2];

fn main() {
    let args: Vec<String> = std::env::args().collect();
    // z = √(2 × margin) at the longitudinal evidence's margin (3: 2.45).
    let z = (2.0 * adhesion_monitor::longitudinal::LongitudinalConfig::default().margin).sqrt();
    let motored_sd = lab::env_number("MOTORED_SD", 1.0e-4);
    let trailer_sd = lab::env_number("TRAILER_SD", 6.0e-5);
    let motored = vehicle_model::longitudinal::Equipment::standard().motored;
    let (route, seeds, levels) = lab::env_route_and_levels(&args);
    let law = route.creep_law();
    let patch = ContactPatch::new(&VehicleParams::ward2011());
    let creepages =
        |f: f64, v: f64| levels.map(|adh| patch.axle_creepage(f, v, &adh).unwrap_or(f64::INFINITY));
    for v in [20.0, 33.0] {
        println!("creepage per axle force at {v} m/s under {}:", law.name());
        for f in [500.0, 1e3, 2e3, 2.5e3, 4e3, 8e3, 12e3] {
            let xi = creepages(f, v);
            let cells: Vec<String> = AdhesionLevel::ALL
                .iter()
                .zip(xi)
                .map(|(l, x)| format!("{} {x:.3e}", l.name()))
                .collect();
            println!("  F_x {f:>6.0} N: {}", cells.join(", "));
        }
    }
    for seed in seeds {
        let mut sim = lab::onboard_simulation(&route, seed);
        // [straight, curve]: excited samples, and those whose gap exceeds each of GAPS.
        let mut total = [0u64; 2];
        let mut above = [[0u64; GAPS.len()]; 2];
        let mut force_above = [[0u64; FORCE_GAPS.len()]; 2];
        // Straight track: which level is the nearest, per true level.
        let mut nearest = [[0u64; 4]; 4];
        // Straight track, [trailer, motored]: samples, and those separable at Z σ.
        let mut kind = [(0u64, 0u64); 2];
        // Motored axles on straight track by force bin (0.5 kN): samples, separable.
        let mut by_force = std::collections::BTreeMap::<u32, (u64, u64)>::new();
        for (k, s) in sim.by_ref().enumerate() {
            if k % 10 != 0 || s.speed < 5.0 {
                continue;
            }
            let lt = s.truth.longitudinal.as_ref().expect("a route run");
            let track = usize::from(lt.curvature.abs() > 2e-4);
            for w in Wheelset::ALL {
                let i = w.index();
                let f = lt.longitudinal_force[i].abs();
                if f < 1000.0 {
                    continue;
                }
                let Some(truth) = levels.iter().position(|p| *p == s.truth.adhesion[i]) else {
                    continue;
                };
                let xi = creepages(f, s.speed);
                let (near, gap) = (0..4)
                    .filter(|&l| l != truth)
                    .map(|l| (l, (xi[l] - xi[truth]).abs()))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .expect("three other levels");
                let force_gap = (0..4)
                    .filter(|&l| l != truth)
                    .map(|l| {
                        let other = 2.0 * patch.force(xi[truth], 0.0, s.speed, &levels[l]);
                        (other - f).abs() / f
                    })
                    .fold(f64::INFINITY, f64::min);
                for (g, n) in FORCE_GAPS.iter().zip(&mut force_above[track]) {
                    *n += u64::from(force_gap > *g);
                }
                total[track] += 1;
                for (g, n) in GAPS.iter().zip(&mut above[track]) {
                    *n += u64::from(gap > *g);
                }
                if track == 0 {
                    nearest[truth][near] += 1;
                    let m = usize::from(motored[i]);
                    let separable = gap > z * [trailer_sd, motored_sd][m];
                    kind[m].0 += 1;
                    kind[m].1 += u64::from(separable);
                    if motored[i] {
                        let bin = by_force.entry((f / 500.0) as u32).or_default();
                        bin.0 += 1;
                        bin.1 += u64::from(separable);
                    }
                }
            }
        }
        for (track, name) in ["straight", "curve"].iter().enumerate() {
            let n = total[track].max(1) as f64;
            let shares: Vec<String> = GAPS
                .iter()
                .zip(above[track])
                .map(|(g, a)| format!("> {g:.1e}: {:.1} %", 100.0 * a as f64 / n))
                .collect();
            let force_shares: Vec<String> = FORCE_GAPS
                .iter()
                .zip(force_above[track])
                .map(|(g, a)| format!("> {:.1} %: {:.1} %", 100.0 * g, 100.0 * a as f64 / n))
                .collect();
            println!(
                "seed {seed} {name}: {:.0} axle-s excited; creepage gap {}; relative force gap {}",
                total[track] as f64 * 0.01,
                shares.join(", "),
                force_shares.join(", ")
            );
        }
        let share = |(n, a): (u64, u64)| 100.0 * a as f64 / n.max(1) as f64;
        let bins: Vec<String> = by_force
            .iter()
            .filter(|(_, c)| c.0 >= 100)
            .map(|(b, c)| {
                format!(
                    "{:.1}–{:.1} kN {:.0} s {:.0} %",
                    f64::from(*b) * 0.5,
                    f64::from(*b + 1) * 0.5,
                    c.0 as f64 * 0.01,
                    share(*c)
                )
            })
            .collect();
        println!(
            "seed {seed} straight, separable at {z:.2} σ: trailers (σ {trailer_sd:.1e}) {:.1} % of {:.0} axle-s, motored (σ {motored_sd:.1e}) {:.1} % of {:.0} axle-s, all {:.1} %; motored by force: {}",
            share(kind[0]),
            kind[0].0 as f64 * 0.01,
            share(kind[1]),
            kind[1].0 as f64 * 0.01,
            share((kind[0].0 + kind[1].0, kind[0].1 + kind[1].1)),
            bins.join(", ")
        );
        for (truth, row) in nearest.iter().enumerate() {
            let n: u64 = row.iter().sum();
            if n == 0 {
                continue;
            }
            let cells: Vec<String> = AdhesionLevel::ALL
                .iter()
                .zip(row)
                .filter(|(_, c)| **c > 0)
                .map(|(l, c)| format!("{} {:.1} %", l.name(), 100.0 * *c as f64 / n as f64))
                .collect();
            println!(
                "seed {seed} straight, true {}: nearest {}",
                AdhesionLevel::ALL[truth].name(),
                cells.join(", ")
            );
        }
    }
}
