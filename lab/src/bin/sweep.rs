//! Exploration: simulate once, sweep classifier settings many times.
//!
//! `sweep cache <seeds>` writes the estimates and truth adhesion of the dry, wet (600 s) and
//! switching runs to /tmp/runs (about 2.7 GB for nine seeds). `sweep <seeds>` replays them
//! through the classifier for every combination of the comma-separated env lists of the
//! classifier settings in `lab::knobs::CLASSIFIER_KNOBS` (LAG, HOP, SIGF, SIGX, K, DRIFT, STEP,
//! REL, CAP, HUBER, LATFRAC, BOGIE, ALONG, MIN_FORCE, MIN_CREEPAGE) and of the alert
//! threshold THRESH. For each run it prints the largest evidence
//! before the first transition (dry, wet: the whole run), and for each threshold the delay
//! from the dry → low transition to the evidence reaching it (switching) or how often the
//! evidence crossed it (dry, wet). `SPATIAL=<m>` replaces the pooled CUSUM by the evidence
//! kept per track position (see [`SpatialEvidence`]), with bins kept `m` metres behind the rear
//! wheelset. `PERWHEEL=1` replaces it by the sum of one CUSUM per wheelset (see
//! [`PerWheelsetEvidence`]). `KNOWNX`, `SENSOR` or `ALIGN` give the classifier the longitudinal creepage ξ_x
//! from outside instead of letting it infer ξ_x from the force direction (see [`XiX`]).
//! `INFODRIFT`, `DRIFT2` and `RATIO` replace it by a variant of the per-bogie CUSUM (see
//! [`BogieVariant`]; `BOGIEVAR=1` alone rebuilds the shipped one from the classifier's steps,
//! `INFOFRACTION=1` prints the share of samples that carry evidence; `MID=<μ0>` adds an
//! intermediate level to the low side). `IGNORE_S=<s>` leaves
//! the first seconds of every run unscored: a cache made today holds the filter's start
//! unflagged (its first 15 rows unsmoothed), where the
//! evidence reaches 7–13 at 0.03–0.04 s on seeds 5 and 6; with `IGNORE_S=1` the notebook's
//! figures reproduce (largest dry/wet evidence 5.89, seed 1 at 2.08 s).
//! `RUNS=<dir>` keeps the cache elsewhere. `SMOOTH=<N>` makes `sweep cache` store, in the row
//! of frame k, the force, moment and creepage of frame k − N smoothed by
//! [`estimator::smoother::FixedLagSmoother`] (known at frame k, so delays include the lag).

use adhesion_monitor::*;
use estimator::Tuning;
use estimator::table3::simulate_and_estimate;
use rayon::prelude::*;
use std::io::{Read, Write};
use vehicle_model::contact::{ContactModel, WheelsetMotion};
use vehicle_model::*;

/// Columns of a cached row: scalars, then blocks of one value per wheelset (eq 55 order).
mod col {
    pub const T: usize = 0;
    pub const SPEED: usize = 1;
    pub const HEALTH: usize = 2;
    /// Estimated lumped force F (N).
    pub const F: usize = 3;
    /// Estimated lumped moment M (N m).
    pub const M: usize = 7;
    /// Estimated lateral creepage ξ_y.
    pub const XI_Y: usize = 11;
    /// True μ0 at the wheelset (the true Polach B follows at 19).
    pub const MU0: usize = 15;
    /// True ξ_x.
    pub const XI_X: usize = 23;
    /// ξ_x on a perfectly aligned track, from the estimated states.
    pub const XI_X_FREE: usize = 27;
    /// The yaw-rate part of the ξ_x error, l0 (ψ̇_est − ψ̇_true) / V.
    pub const PSIDOT_ERROR: usize = 31;

    /// The four wheelsets' values of the block starting at `start`.
    pub fn per(r: &[f64], start: usize) -> [f64; 4] {
        std::array::from_fn(|w| r[start + w])
    }
}

/// Values in a cached row.
const W: usize = 35;

/// The cache directory: `RUNS`, default /tmp/runs.
fn dir() -> String {
    std::env::var("RUNS").unwrap_or("/tmp/runs".into())
}

fn path(name: &str, track: TrackLevel, seed: u64) -> String {
    format!("{}/{name}_{track:?}_{seed}.bin", dir())
}

fn cases(seeds: &[u64]) -> Vec<(&'static str, TrackLevel, u64)> {
    let mut c = Vec::new();
    for &seed in seeds {
        c.push(("switching", TrackLevel::Low, seed));
        c.push(("switching", TrackLevel::High, seed));
        c.push(("dry", TrackLevel::Low, seed));
        c.push(("wet", TrackLevel::Low, seed));
    }
    c
}

fn cache(name: &str, track: TrackLevel, seed: u64) {
    let p = VehicleParams::ward2011();
    let mut s = Scenario::preset(name).unwrap();
    s.seed = seed;
    s.track.level = track;
    let dur = if name == "switching" { 40.0 } else { 600.0 };
    let r = simulate_and_estimate(&p, &p, &s, dur, &Tuning::tuned_default()).unwrap();
    let contact = ContactModel::new(&p);
    let smoothed = std::env::var("SMOOTH").ok().map(|v| {
        let lag: usize = v.parse().expect("SMOOTH: lag in frames");
        let smoothed = estimator::smoother::FixedLagSmoother::new(&r.design, lag)
            .expect("DARE")
            .smooth_run(&r.estimates);
        (lag, smoothed)
    });
    let mut buf = Vec::with_capacity(r.estimates.len() * W * 8);
    for (k, (e, smp)) in r.estimates.iter().zip(&r.samples).enumerate() {
        let mut row = vec![e.t, e.speed, e.health.bits() as f64];
        match &smoothed {
            // At frame k, the smoothed estimate of frame k − lag: what is known at k.
            Some((lag, sm)) if k >= *lag => {
                let o = &sm[k - lag];
                row.extend(o.force);
                row.extend(o.moment);
                row.extend(o.creepage);
            }
            _ => {
                row.extend(e.force);
                row.extend(e.moment);
                row.extend(e.creepage);
            }
        }
        row.extend(smp.truth.adhesion.map(|a| a.mu0));
        row.extend(smp.truth.adhesion.map(|a| a.b));
        row.extend(smp.truth.creepage_x);
        // ξ_x as it would be on a perfectly aligned track, from the estimated states.
        row.extend(Wheelset::ALL.map(|w| {
            contact
                .creepages(&WheelsetMotion::of_state(&e.states, w), e.speed)
                .0
        }));
        // The yaw-rate part of the ξ_x error: l0 (ψ̇_est − ψ̇_true) / V.
        row.extend(Wheelset::ALL.map(|w| {
            let i = w.body().state_psidot();
            p.geometry.half_contact_distance * (e.states[i] - smp.truth.state[i]) / e.speed
        }));
        assert_eq!(row.len(), W);
        for v in row {
            buf.extend(v.to_le_bytes());
        }
    }
    std::fs::create_dir_all(dir()).unwrap();
    std::fs::File::create(path(name, track, seed))
        .unwrap()
        .write_all(&buf)
        .unwrap();
}

fn load(name: &str, track: TrackLevel, seed: u64) -> Vec<[f64; W]> {
    let mut b = Vec::new();
    std::fs::File::open(path(name, track, seed))
        .unwrap()
        .read_to_end(&mut b)
        .unwrap();
    b.chunks(W * 8)
        .map(|c| {
            std::array::from_fn(|i| f64::from_le_bytes(c[i * 8..i * 8 + 8].try_into().unwrap()))
        })
        .collect()
}

fn list(name: &str) -> Option<Vec<f64>> {
    std::env::var(name)
        .ok()
        .map(|v| v.split(',').map(|x| x.parse().expect("a number")).collect())
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let (mode_cache, seeds_arg) = if a.get(1).map(|s| s.as_str()) == Some("cache") {
        (true, a.get(2))
    } else {
        (false, a.get(1))
    };
    let seeds: Vec<u64> = seeds_arg
        .map(|s| s.split(',').map(|x| x.parse().unwrap()).collect())
        .unwrap_or(vec![1, 2, 3]);
    let cs = cases(&seeds);
    if mode_cache {
        cs.par_iter().for_each(|&(n, t, s)| cache(n, t, s));
        return;
    }
    let runs: Vec<_> = cs
        .iter()
        .map(|&(n, t, s)| ((n, t, s), load(n, t, s)))
        .collect();
    // Every combination of the lists given; a setting whose variable is unset keeps its default.
    let mut configs = vec![lab::knobs::Settings::of(lab::baseline())];
    for (name, set) in lab::knobs::CLASSIFIER_KNOBS {
        if let Some(values) = list(name) {
            configs = configs
                .iter()
                .flat_map(|c| {
                    values.iter().map(move |&v| {
                        let mut c = *c;
                        set(&mut c, v);
                        c
                    })
                })
                .collect();
        }
    }
    let threshes = list("THRESH").unwrap_or(vec![AlertConfig::default().evidence_threshold]);
    let p = VehicleParams::ward2011();
    let spatial: Option<f64> = std::env::var("SPATIAL")
        .ok()
        .map(|v| v.parse().expect("SPATIAL: metres of track kept"));
    let per_wheelset = std::env::var("PERWHEEL").is_ok();
    let bogie_variant = BogieVariant::from_env();
    let xi_x = XiX::from_env();
    for knobs in configs {
        let c = knobs.classifier;
        let lag = knobs.force_lag_samples(1000.0);
        let res: Vec<String> = runs
            .par_iter()
            .map(|(k, rows)| {
                let (_, track, seed) = *k;
                let xi_x = xi_x.map(|source| XiXRun::new(source, &p, seed, track));
                let mut delay = lab::CreepageDelay::new(lag);
                match spatial {
                    Some(memory) => {
                        let mut ev = SpatialEvidence::new(&p, c, memory);
                        one(&threshes, *k, rows, xi_x, |inp| ev.push(&delay.push(inp)))
                    }
                    None if bogie_variant.is_some() => {
                        let v = bogie_variant.unwrap_or_default();
                        let mut ev = BogieEvidence::new(&p, c, v);
                        let row = one(&threshes, *k, rows, xi_x, |inp| ev.push(&delay.push(inp)));
                        if std::env::var("INFOFRACTION").is_ok() {
                            eprintln!(
                                "samples carrying evidence: {:.3}",
                                ev.informative_fraction()
                            );
                        }
                        row
                    }
                    None if per_wheelset => {
                        let mut ev = PerWheelsetEvidence::new(&p, c);
                        one(&threshes, *k, rows, xi_x, |inp| ev.push(&delay.push(inp)))
                    }
                    None => {
                        let mut cl = AdhesionClassifier::new(&p, c, 1000.0);
                        one(&threshes, *k, rows, xi_x, |inp| {
                            cl.push(&delay.push(inp)).map(|d| d.low_evidence)
                        })
                    }
                }
            })
            .collect();
        println!(
            "lag {} sigf {} sigx {:e} k {} drift {} step {} rel {} pooling {:?}",
            knobs.force_lag_s,
            c.sigma_force,
            c.sigma_creepage,
            c.samples_per_independent,
            c.evidence_drift_per_s,
            c.evidence_step_limit,
            c.relative_error,
            c.evidence_pooling
        );
        for r in res {
            println!("  {r}");
        }
    }
}

/// Max evidence before the first transition (dry/wet: the whole run), and for each
/// threshold the delay from the first transition to the first time the evidence reaches it
/// (switching) or the number of separate crossings (dry/wet). `xi_x`, when given, supplies
/// each estimate's ξ_x; `evidence` is fed every estimate and returns the low-adhesion
/// evidence whenever it decides.
fn one(
    threshes: &[f64],
    (name, track, seed): (&str, TrackLevel, u64),
    rows: &[[f64; W]],
    mut xi_x: Option<XiXRun>,
    mut evidence: impl FnMut(&EstimateInput) -> Option<f64>,
) -> String {
    let mut enter = None;
    let mut max_before = 0.0f64;
    let mut max_at = f64::NAN;
    // `IGNORE_S=<s>`: the first seconds (the filter's start) are not scored.
    let ignore_s = lab::env_option("IGNORE_S").unwrap_or(0.0);
    let mut reach: Vec<Option<f64>> = vec![None; threshes.len()];
    let mut crossings = vec![0usize; threshes.len()];
    let mut above = vec![false; threshes.len()];
    for (i, r) in rows.iter().enumerate() {
        let t = r[col::T];
        if name == "switching" && enter.is_none() && r[col::MU0] < 0.549 {
            enter = Some(t);
        }
        let inp = EstimateInput {
            seq: i as u64,
            t,
            speed: r[col::SPEED],
            position: f64::NAN,
            health: shm_types::EstimateHealth::from_bits_truncate(r[col::HEALTH] as u32),
            not_smoothed: false,
            force: col::per(r, col::F),
            moment: col::per(r, col::M),
            creepage: col::per(r, col::XI_Y),
            creepage_x: xi_x.as_mut().map(|x| x.give(r)),
        };
        let Some(ev) = evidence(&inp) else { continue };
        if t < ignore_s {
            continue;
        }
        if enter.is_none() && ev > max_before {
            max_before = ev;
            max_at = t;
        }
        for (j, h) in threshes.iter().enumerate() {
            if ev >= *h && !above[j] {
                crossings[j] += 1;
            }
            above[j] = ev >= *h;
            if let Some(t0) = enter
                && reach[j].is_none()
                && ev >= *h
            {
                reach[j] = Some(((t - t0) * 1000.0).round() / 1000.0);
            }
        }
    }
    if let Some(x) = &xi_x {
        eprintln!("{name} {track:?} {seed}: {}", x.errors());
    }
    if name == "switching" {
        format!(
            "{name} {track:?} {seed}: max before {max_before:.2} at {max_at:.2} s; low reach {reach:?}"
        )
    } else {
        format!(
            "{name} {track:?} {seed}: max {max_before:.2} at {max_at:.2} s; crossings {crossings:?}"
        )
    }
}

/// The evidence kept per track position instead of pooled in time: each wheelset's evidence
/// step (less its share of the drift) goes to the 0.2 m bin of track where that wheelset is,
/// and the statistic is the largest sum over the bins ahead of any start x0 (a GLR over where
/// a patch begins). A wheelset still behind x0, on dry rail, then counts for nothing. Bins
/// more than `memory` m behind the rear wheelset are dropped. Decides every 10 estimates.
struct SpatialEvidence {
    classifier: AdhesionClassifier,
    /// Along-track offset of each wheelset from the body centre (m).
    offsets: [f64; 4],
    /// How far behind the rear wheelset bins are kept (m).
    keep_behind: f64,
    /// Drift per wheelset sample.
    drift: f64,
    bins: std::collections::BTreeMap<i64, f64>,
    /// Body-centre position from the integrated speed (m).
    x: f64,
    n: u64,
}

impl SpatialEvidence {
    const BIN: f64 = 0.2;

    fn new(p: &VehicleParams, c: ClassifierConfig, memory: f64) -> Self {
        let offsets = p.wheelset_x();
        let rear = offsets.iter().copied().fold(f64::INFINITY, f64::min);
        SpatialEvidence {
            classifier: AdhesionClassifier::new(p, c, 1000.0),
            offsets,
            keep_behind: memory - rear,
            drift: c.evidence_drift_per_s / 1000.0 / 4.0,
            bins: Default::default(),
            x: 0.0,
            n: 0,
        }
    }

    fn push(&mut self, inp: &EstimateInput) -> Option<f64> {
        self.x += inp.speed / 1000.0;
        let decides = self.n.is_multiple_of(10);
        self.n += 1;
        if inp.health.intersects(classifier::UNUSABLE) {
            return None;
        }
        let steps = self.classifier.sample_evidence(inp);
        for (step, offset) in steps.iter().zip(self.offsets) {
            let b = ((self.x + offset) / Self::BIN).floor() as i64;
            *self.bins.entry(b).or_insert(0.0) += step - self.drift;
        }
        let oldest = ((self.x - self.keep_behind) / Self::BIN).floor() as i64;
        self.bins = self.bins.split_off(&oldest);
        if !decides {
            return None;
        }
        let mut suffix = 0.0f64;
        let mut ev = 0.0f64;
        for v in self.bins.values().rev() {
            suffix += v;
            ev = ev.max(suffix);
        }
        Some(ev)
    }
}

/// One CUSUM per wheelset, each with a quarter of the drift, and the statistic their sum: a
/// wheelset on dry rail then stays at 0 instead of cancelling the evidence of the one on a
/// patch. Decides every 10 estimates.
struct PerWheelsetEvidence {
    classifier: AdhesionClassifier,
    drift: f64,
    cap: f64,
    evidence: [f64; 4],
    n: u64,
}

impl PerWheelsetEvidence {
    fn new(p: &VehicleParams, c: ClassifierConfig) -> Self {
        PerWheelsetEvidence {
            classifier: AdhesionClassifier::new(p, c, 1000.0),
            drift: c.evidence_drift_per_s / 1000.0 / 4.0,
            cap: c.evidence_cap,
            evidence: [0.0; 4],
            n: 0,
        }
    }

    fn push(&mut self, inp: &EstimateInput) -> Option<f64> {
        let decides = self.n.is_multiple_of(10);
        self.n += 1;
        if !inp.health.intersects(classifier::UNUSABLE) {
            let steps = self.classifier.sample_evidence(inp);
            for (s, step) in self.evidence.iter_mut().zip(steps) {
                *s = (*s + step - self.drift).clamp(0.0, self.cap);
            }
        }
        decides.then(|| self.evidence.iter().sum())
    }
}

/// A variant of the shipped per-bogie CUSUM, chosen by the environment:
/// - `INFODRIFT=<d>`: the drift is charged per wheelset sample that carries evidence (a
///   non-zero step), `d` per such sample, instead of per second: a stretch of samples without
///   information then holds the evidence instead of decaying it;
/// - `DRIFT2=<per s>` and `RATIO=<r>`: a second, slower per-bogie CUSUM beside the first,
///   the statistic being the larger of the first and the second divided by `r` (so a
///   threshold h means h for the fast one and r·h for the slow one).
/// - `MID=<μ0>`: one more level on the low side of the evidence, between wet and low
///   (wet's and low's parameters interpolated to that μ0), so that the end of a
///   transition, where the adhesion is already below wet but not yet low, counts for low.
#[derive(Clone, Copy, Default)]
struct BogieVariant {
    info_drift: Option<f64>,
    slow: Option<(f64, f64)>,
    mid: Option<f64>,
}

impl BogieVariant {
    fn from_env() -> Option<Self> {
        let var = lab::env_option;
        let info_drift = var("INFODRIFT");
        let slow = var("DRIFT2").map(|d| (d, var("RATIO").unwrap_or(1.5)));
        let mid = var("MID");
        let any = info_drift.is_some() || slow.is_some() || mid.is_some();
        (any || std::env::var("BOGIEVAR").is_ok()).then_some(BogieVariant {
            info_drift,
            slow,
            mid,
        })
    }
}

/// The per-bogie CUSUM rebuilt from the classifier's evidence steps (with neither option of
/// [`BogieVariant`] it is the shipped evidence), deciding every 10 estimates.
struct BogieEvidence {
    classifier: AdhesionClassifier,
    /// With `MID`: the classifier with the intermediate level in place of low.
    mid: Option<AdhesionClassifier>,
    variant: BogieVariant,
    /// Drift per estimate and bogie (time drift).
    drift: f64,
    cap: f64,
    fast: [f64; 2],
    slow: [f64; 2],
    n: u64,
    informative: u64,
    samples: u64,
}

impl BogieEvidence {
    fn new(p: &VehicleParams, c: ClassifierConfig, variant: BogieVariant) -> Self {
        BogieEvidence {
            classifier: AdhesionClassifier::new(p, c, 1000.0),
            mid: variant.mid.map(|mu0| {
                let (wet, low) = (AdhesionLevel::Wet.params(), AdhesionLevel::Low.params());
                let mid = wet.lerp(&low, (wet.mu0 - mu0) / (wet.mu0 - low.mu0));
                let [dry, wet, _, very_low] = AdhesionLevel::ALL.map(|l| l.params());
                AdhesionClassifier::new(p, c, 1000.0).with_levels([dry, wet, mid, very_low])
            }),
            variant,
            drift: c.evidence_drift_per_s / 1000.0 / 2.0,
            cap: c.evidence_cap / 2.0,
            fast: [0.0; 2],
            slow: [0.0; 2],
            n: 0,
            informative: 0,
            samples: 0,
        }
    }

    /// The share of the per-wheelset samples whose evidence step is not zero
    /// (`INFOFRACTION`).
    fn informative_fraction(&self) -> f64 {
        self.informative as f64 / self.samples.max(1) as f64
    }

    fn push(&mut self, inp: &EstimateInput) -> Option<f64> {
        let decides = self.n.is_multiple_of(10);
        self.n += 1;
        let steps = if inp.health.intersects(classifier::UNUSABLE) {
            [0.0; 4]
        } else {
            let steps = self.classifier.sample_evidence(inp);
            // The step against the best of low, very low and the intermediate level is the
            // larger of the two banks' steps (both select the same samples).
            match &self.mid {
                Some(mid) => {
                    let with_mid = mid.sample_evidence(inp);
                    std::array::from_fn(|w| steps[w].max(with_mid[w]))
                }
                None => steps,
            }
        };
        for (b, pair) in steps.chunks(2).enumerate() {
            let (step, carried) = pair
                .iter()
                .fold((0.0, 0u32), |(s, n), &v| (s + v, n + u32::from(v != 0.0)));
            self.samples += 2;
            self.informative += u64::from(carried);
            let drift = match self.variant.info_drift {
                Some(d) => d * f64::from(carried),
                None => self.drift,
            };
            self.fast[b] = (self.fast[b] + step - drift).clamp(0.0, self.cap);
            if let Some((d2, _)) = self.variant.slow {
                self.slow[b] = (self.slow[b] + step - d2 / 2000.0).clamp(0.0, 2.0 * self.cap);
            }
        }
        decides.then(|| {
            let fast: f64 = self.fast.iter().sum();
            match self.variant.slow {
                Some((_, ratio)) => fast.max(self.slow.iter().sum::<f64>() / ratio),
                None => fast,
            }
        })
    }
}

/// Where the longitudinal creepage ξ_x given to the classifier comes from (default: none,
/// the classifier infers it from the force direction). Chosen by the environment:
/// - `KNOWNX=<sd>`: the true ξ_x, the classifier told its σ is `sd` (an upper bound);
/// - `SENSOR=<σ>` (`SENSOR_SD=<sd>`, default 1.4e-5): a rail-relative lateral displacement y_r
///   measured per wheelset with white noise σ (m), ξ_x = l0 ψ̇_est / V + λ y_r / r0, ψ̇_est the
///   filter's estimate;
/// - `ALIGN=<h>`: the track alignment estimated from the wheelsets' own force directions
///   ([`AlignmentEstimate`], a local line fit over ±h m).
#[derive(Clone, Copy)]
enum XiX {
    Known { sd: f64 },
    Sensor { sigma: f64, sd: f64 },
    Align { half_width: f64 },
}

impl XiX {
    fn from_env() -> Option<XiX> {
        let var = lab::env_option;
        if let Some(sd) = var("KNOWNX") {
            Some(XiX::Known { sd })
        } else if let Some(sigma) = var("SENSOR") {
            let sd = var("SENSOR_SD").unwrap_or(1.4e-5);
            Some(XiX::Sensor { sigma, sd })
        } else {
            var("ALIGN").map(|half_width| XiX::Align { half_width })
        }
    }
}

/// One run's ξ_x source with its state, and the error tallies of what it gives and of the
/// direction-inferred ξ_x (where the classifier would use it) against the truth.
struct XiXRun {
    source: XiXState,
    geometry: vehicle_model::params::Geometry,
    min_lateral_fraction: f64,
    given: [(f64, usize); 4],
    inferred: [(f64, usize); 4],
}

enum XiXState {
    Known {
        sd: f64,
    },
    Sensor {
        noise: rand_distr::Normal<f64>,
        rng: Box<rand_chacha::ChaCha8Rng>,
        sd: f64,
    },
    Align(AlignmentEstimate),
}

impl XiXRun {
    fn new(source: XiX, p: &VehicleParams, seed: u64, track: TrackLevel) -> Self {
        use rand::SeedableRng;
        let source = match source {
            XiX::Known { sd } => XiXState::Known { sd },
            XiX::Sensor { sigma, sd } => XiXState::Sensor {
                noise: rand_distr::Normal::new(0.0, sigma).expect("a finite σ"),
                rng: Box::new(rand_chacha::ChaCha8Rng::seed_from_u64(
                    seed * 2 + u64::from(track == TrackLevel::High),
                )),
                sd,
            },
            XiX::Align { half_width } => XiXState::Align(AlignmentEstimate::new(p, half_width)),
        };
        XiXRun {
            source,
            geometry: p.geometry.clone(),
            min_lateral_fraction: lab::baseline().min_lateral_fraction,
            given: [(0.0, 0); 4],
            inferred: [(0.0, 0); 4],
        }
    }

    /// ξ_x and its σ for each wheelset of one cached row (NaN where not given).
    fn give(&mut self, r: &[f64; W]) -> KnownCreepageX {
        let truth = col::per(r, col::XI_X);
        let g = &self.geometry;
        let (x, sd) = match &mut self.source {
            XiXState::Known { sd } => (truth, [*sd; 4]),
            XiXState::Sensor { noise, rng, sd } => {
                use rand_distr::Distribution;
                let x = std::array::from_fn(|w| {
                    truth[w]
                        + r[col::PSIDOT_ERROR + w]
                        + g.conicity * noise.sample(rng.as_mut()) / g.rolling_radius
                });
                (x, [*sd; 4])
            }
            XiXState::Align(alignment) => alignment.push(r),
        };
        for w in 0..4 {
            if x[w].is_finite() {
                self.given[w].0 += (x[w] - truth[w]).powi(2);
                self.given[w].1 += 1;
            }
            if let Some(inferred) = InferredCreepage::from_force_direction(
                r[col::F + w],
                r[col::M + w] / g.half_contact_distance,
                r[col::XI_Y + w],
                self.min_lateral_fraction,
            ) {
                self.inferred[w].0 += (inferred.xi_x - truth[w]).powi(2);
                self.inferred[w].1 += 1;
            }
        }
        KnownCreepageX { value: x, sd }
    }

    fn errors(&self) -> String {
        let rms = |t: &[(f64, usize); 4]| t.map(|(e, n)| format!("{:.2e}", (e / n as f64).sqrt()));
        format!(
            "ξ_x error rms per wheelset: given {:?}, inferred from the force direction {:?}",
            rms(&self.given),
            rms(&self.inferred)
        )
    }
}

/// The track alignment estimated from every wheelset that has passed (`ALIGN`). For each
/// wheelset, z = ξ_x,free − ξ_x,inferred = λ y_t / r0 + error (ξ_x,free = l0 ψ̇ / V + λ y_w / r0
/// from the estimated states, ξ_x,inferred from the force direction), weighted by 1/σ² with
/// σ = σ_ξ |M/l0| / |F|, goes to the 5 cm bin of track where the wheelset is. Each wheelset's
/// ξ_x is then ξ_x,free − z at its position from a weighted line fit over the bins within ±h,
/// before its own current sample is added: the leading wheelset extrapolates its own past,
/// the others also use what the wheelsets ahead saw at the same place.
struct AlignmentEstimate {
    offsets: [f64; 4],
    half_width: f64,
    l0: f64,
    sigma_creepage: f64,
    per_independent: f64,
    bins: std::collections::BTreeMap<i64, (f64, f64)>,
    x: f64,
}

impl AlignmentEstimate {
    /// Length of a bin of track (m).
    const BIN: f64 = 0.05;
    /// Smallest force magnitude |(F, M/l0)| of a sample used (N).
    const MIN_FORCE: f64 = 300.0;
    /// Smallest |F| / |(F, M/l0)| of a sample used (the direction's conditioning).
    const MIN_LATERAL_FRACTION: f64 = 0.1;
    /// Bins further behind the body centre than this are dropped (m); the rear wheelset is
    /// 9.25 m behind it.
    const KEEP_BEHIND: f64 = 12.0;

    fn new(p: &VehicleParams, half_width: f64) -> Self {
        let c = lab::baseline();
        AlignmentEstimate {
            offsets: p.wheelset_x(),
            half_width,
            l0: p.geometry.half_contact_distance,
            sigma_creepage: c.sigma_creepage,
            per_independent: c.samples_per_independent,
            bins: Default::default(),
            x: 0.0,
        }
    }

    fn push(&mut self, r: &[f64; W]) -> ([f64; 4], [f64; 4]) {
        self.x += r[col::SPEED] / 1000.0;
        let mut x = [f64::NAN; 4];
        let mut sd = [f64::NAN; 4];
        for w in 0..4 {
            let xw = self.x + self.offsets[w];
            let lo = ((xw - self.half_width) / Self::BIN).floor() as i64;
            let hi = ((xw + self.half_width) / Self::BIN).floor() as i64;
            // Weighted least-squares line z = a + b (x − x_w) over the bins; a is z at x_w.
            let (mut s0, mut s1, mut s2, mut t0, mut t1) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for (&b, v) in self.bins.range(lo..=hi) {
                let d = (b as f64 + 0.5) * Self::BIN - xw;
                let (wz, wt) = *v;
                s0 += wt;
                s1 += wt * d;
                s2 += wt * d * d;
                t0 += wz;
                t1 += wz * d;
            }
            let det = s0 * s2 - s1 * s1;
            if s0 > 0.0 && det > 1e-12 * s0 * s0 * self.half_width.powi(2) {
                let a = (t0 * s2 - t1 * s1) / det;
                x[w] = r[col::XI_X_FREE + w] - a;
                // Variance of the intercept of a weighted line fit, inflated for correlation.
                sd[w] = (self.per_independent * s2 / det).sqrt();
            }
        }
        if !shm_types::EstimateHealth::from_bits_truncate(r[col::HEALTH] as u32)
            .intersects(classifier::UNUSABLE)
        {
            for w in 0..4 {
                let (f, ml, xi_y) = (r[col::F + w], r[col::M + w] / self.l0, r[col::XI_Y + w]);
                let Some(inferred) =
                    InferredCreepage::from_force_direction(f, ml, xi_y, Self::MIN_LATERAL_FRACTION)
                else {
                    continue;
                };
                if f.hypot(ml) <= Self::MIN_FORCE {
                    continue;
                }
                let sigma = self.sigma_creepage * ml.abs() / f.abs();
                let z = r[col::XI_X_FREE + w] - inferred.xi_x;
                let weight = 1.0 / (sigma * sigma).max(1e-12);
                let b = ((self.x + self.offsets[w]) / Self::BIN).floor() as i64;
                let e = self.bins.entry(b).or_insert((0.0, 0.0));
                e.0 += weight * z;
                e.1 += weight;
            }
        }
        let oldest = ((self.x - Self::KEEP_BEHIND - self.half_width) / Self::BIN).floor() as i64;
        self.bins = self.bins.split_off(&oldest);
        (x, sd)
    }
}
