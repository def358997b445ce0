//! Exploration: what the classifier reads from one wheelset's samples over a stretch of a
//! run. Prints every 10th smoothed sample from t0 to t1: the true lumped force and its creep
//! and flange parts, the smoothed estimate, the force magnitude |(F, M/l0)| (true /
//! smoothed), the lateral creepage ξ_y and the combined creepage s (true / the one the
//! classifier infers from ξ_y and the force direction), and the sample's evidence step with
//! the shipped settings and without `skip_force_along_creepage`, each also summed from t0.
//! `cargo run --release -p lab --bin trace -- <seed> <t0> <t1> [wheelset 0–3]`
//! runs 10 minutes of dry rail on the high-level track, for example `-- 9 37.6 38.2`, the
//! flange contact that raised false alerts before the rule. `SCENARIO` (`dry`, `wet`,
//! `switching`, …) and `TRACK` (`high`, `low`) choose another run: `SCENARIO=dry TRACK=low
//! … -- 4 255.78 255.87 3` is the largest dry evidence of seed 4 on the low-level track.
use adhesion_monitor::*;
use estimator::Tuning;
use estimator::table3::simulate_and_estimate;
use vehicle_model::*;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let arg = |i: usize, what: &str| -> f64 {
        a.get(i)
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| panic!("argument {i}: {what}"))
    };
    let (seed, t0, t1) = (arg(1, "seed") as u64, arg(2, "t0 (s)"), arg(3, "t1 (s)"));
    let w = a
        .get(4)
        .map_or(0, |s| s.parse::<usize>().expect("wheelset 0–3"));
    let scenario = std::env::var("SCENARIO").unwrap_or("dry".into());
    let track = match std::env::var("TRACK").as_deref() {
        Ok("low") => TrackLevel::Low,
        Ok("high") | Err(_) => TrackLevel::High,
        Ok(other) => panic!("TRACK: low or high, not {other}"),
    };
    let p = VehicleParams::ward2011();
    let l0 = p.geometry.half_contact_distance;
    let mut s = Scenario::preset(&scenario).expect("SCENARIO: a scenario preset");
    s.seed = seed;
    s.track.level = track;
    let tuning = Tuning::tuned_default();
    let r = simulate_and_estimate(&p, &p, &s, t1 + 0.1, &tuning).expect("run");
    let lag = estimator::SMOOTHING_LAG_FRAMES;
    let mut smoother = estimator::stage::smoother_for(&r.design, lag)
        .expect("smoother")
        .expect("full-state sensors have one");
    let shipped = ClassifierConfig::for_smoothing_lag(lag);
    let unchecked = ClassifierConfig {
        skip_force_along_creepage: false,
        ..shipped
    };
    let classifiers = [shipped, unchecked].map(|c| AdhesionClassifier::new(&p, c, s.rate));
    let mut sums = [0.0; 2];
    println!(
        "t; F true (creep, flange) / smoothed; |(F, M/l0)| true / smoothed; xi_y true / smoothed; \
         s true / inferred; step shipped (sum); without the rule (sum)"
    );
    for e in &r.estimates {
        let Some(x) = smoother.push(e) else { continue };
        if x.t < t0 || x.t > t1 || !x.smoothed {
            continue;
        }
        let truth = &r.samples[x.seq as usize].truth;
        let input = EstimateInput {
            seq: x.seq,
            t: x.t,
            force: x.force,
            moment: x.moment,
            creepage: x.creepage,
            ..lab::input_of(e)
        };
        let steps = classifiers.each_ref().map(|c| c.sample_evidence(&input)[w]);
        for (sum, step) in sums.iter_mut().zip(steps) {
            *sum += step;
        }
        if x.seq % 10 == 0 {
            let c = &truth.contacts[w];
            let ml = x.moment[w] / l0;
            // The combined creepage as the classifier infers it (NaN where it does not).
            let inferred =
                InferredCreepage::from_force_direction(x.force[w], ml, x.creepage[w], 0.0)
                    .map_or(f64::NAN, |i| i.s);
            println!(
                "{:.2}; {:.0} ({:.0}, {:.0}) / {:.0}; {:.0} / {:.0}; {:.2e} / {:.2e}; {:.2e} / {:.2e}; {:+.2} ({:+.1}); {:+.2} ({:+.1})",
                x.t,
                truth.force[w],
                c.creep_force,
                c.flange_force,
                x.force[w],
                truth.force[w].hypot(truth.moment[w] / l0),
                x.force[w].hypot(ml),
                truth.creepage_y[w],
                x.creepage[w],
                truth.creepage_x[w].hypot(truth.creepage_y[w]),
                inferred,
                steps[0],
                sums[0],
                steps[1],
                sums[1]
            );
        }
    }
}
