//! The adhesion classifier: a bank of Polach models fitted over a sliding window.
//!
//! Physics: the initial slope of the Polach curve is the same at every level, so adhesion
//! shows only through saturation. For each wheelset the lumped creep force vector (F, M/l0)
//! is −2 F(s)/s · (ξ_y, ξ_x): its direction gives ξ_x/ξ_y = (M/l0)/F, so from the estimated
//! lateral creepage ξ_y the combined creepage s = |ξ_y|·|(F, M/l0)|/|F| follows without
//! knowing the track, and each level predicts the magnitude 2 F_level(s). A sample is
//! used when the force is not nearly perpendicular to the lateral direction (the creepage
//! direction is then well conditioned) and, in the shipped settings, when it opposes the
//! lateral creepage as a creep force must (in flange contact it does not). When an input
//! carries ξ_x itself
//! ([`EstimateInput::creepage_x`]), the creepage vector is taken from it instead, and every
//! sample above the smallest creepage is used.
//!
//! Both coordinates of a sample are uncertain: |F| by σ_F² + (r·|F|)² (estimation error and a
//! relative model error: the gravitational terms of the lumped force are not modelled here),
//! s by σ_ξ·|(F, M/l0)|/|F| (the creepage estimation error). A plain force residual at the
//! noisy s is biased (the curves are concave), so the residual of a level is the normalised
//! distance from the point to the level's curve, minimised along the curve (orthogonal
//! distance regression, by Brent's method). Samples at small creepage weigh little,
//! because the curves differ there by less than the noise. The score of a level is the sum of Huber losses of the
//! normalised residuals (robust to flange impacts), divided by the number of estimates per
//! independent sample (estimates are correlated over the filter's ~10 Hz bandwidth); the
//! probabilities are p_L ∝ exp(−score_L), a tempered likelihood with a uniform prior.
//!
//! Beside the window, the low-adhesion evidence accumulates each sample's tempered
//! log-likelihood ratio of low against not low in Page's CUSUM, one for the vehicle or one
//! per bogie ([`EvidencePooling`]).

use serde::{Deserialize, Serialize};
use shm_types::{EstimateHealth, ForceEstimate, SmoothingStatus};
use vehicle_model::body::{Body, N_WHEELSETS, Wheelset};
use vehicle_model::{AdhesionLevel, ContactPatch, CreepCurve, PolachParams, VehicleParams};

/// Settings of the classifier.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClassifierConfig {
    /// Length of the sliding window (s).
    pub window_s: f64,
    /// Time between decisions (s).
    pub hop_s: f64,
    /// Smallest combined creepage s of a sample used at all.
    pub min_creepage: f64,
    /// Smallest force magnitude |(F, M/l0)| of a sample used in the window (N); the evidence
    /// uses every sample. On quiet track, samples whose creepage noise alone pushed them over
    /// `min_creepage` sit below every curve and read as low adhesion (a truncation bias);
    /// selecting on the force as well keeps them out of the window's decision.
    pub min_force: f64,
    /// σ_F: uncertainty of the estimated force magnitude (N).
    pub sigma_force: f64,
    /// σ_ξ: uncertainty of the estimated creepage (dimensionless).
    pub sigma_creepage: f64,
    /// Relative model error of the predicted force magnitude (dimensionless).
    pub relative_error: f64,
    /// Huber threshold of the normalised residuals.
    pub huber: f64,
    /// Smallest |F| / |(F, M/l0)| of an informative sample (direction well conditioned).
    pub min_lateral_fraction: f64,
    /// Skip samples whose lateral force points along the lateral creepage (F ξ_y > 0). A creep
    /// force opposes its creepage (F = −2 F(s) ξ_y / s); a lumped force along it is the flange
    /// force (up to 12 kN in flange contact on the high-level track) or noise near ξ_y = 0.
    /// Read as a creep force, a flange contact looks like saturation: low adhesion. On in
    /// both shipped settings ([`ClassifierConfig::for_smoothing_lag`]); off in `Default`, the
    /// settings the exploration examples start from, so that their figures still reproduce.
    pub skip_force_along_creepage: bool,
    /// Estimates per independent sample, for the confidence.
    pub samples_per_independent: f64,
    /// Fewest informative samples in a window to decide at all.
    pub min_informative: usize,
    /// Drift of the low-adhesion evidence (Page's CUSUM) per second, in tempered
    /// log-likelihood units: evidence that does not keep coming decays at this rate.
    pub evidence_drift_per_s: f64,
    /// Largest contribution of one wheelset's sample to the evidence (tempered units).
    pub evidence_step_limit: f64,
    /// Ceiling of the evidence, so that after a long low-adhesion stretch it falls within
    /// about a second once the adhesion returns.
    pub evidence_cap: f64,
    /// How the wheelsets' evidence steps are pooled into one evidence.
    pub evidence_pooling: EvidencePooling,
}

/// How the wheelsets' evidence steps are pooled into the low-adhesion evidence.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EvidencePooling {
    /// One CUSUM over the samples of all four wheelsets.
    Vehicle,
    /// One CUSUM per bogie (wheelsets FF and FR, RF and RR), each with half the drift and
    /// half the ceiling; the evidence is their sum. A patch of low adhesion reaches the rear
    /// bogie 0.8 s (16 m at 20 m/s) after the front one. Until then the rear bogie's
    /// samples, still on dry rail, keep its CUSUM at zero instead of cancelling the front
    /// bogie's evidence.
    Bogie,
}

impl EvidencePooling {
    /// The CUSUMs kept: 1 for the vehicle, 2 for the bogies.
    pub const fn groups(self) -> usize {
        match self {
            EvidencePooling::Vehicle => 1,
            EvidencePooling::Bogie => 2,
        }
    }

    /// Which CUSUM a wheelset's samples go to: 0, or 1 for the rear bogie's wheelsets.
    pub fn group(self, w: Wheelset) -> usize {
        match self {
            EvidencePooling::Vehicle => 0,
            EvidencePooling::Bogie => usize::from(w.bogie() == Body::BR),
        }
    }
}

impl ClassifierConfig {
    /// The shipped settings for estimates smoothed over `lag` frames
    /// ([`ClassifierConfig::smoothed`]), or for the filter's own estimates when `lag` is 0
    /// ([`ClassifierConfig::unsmoothed`]).
    pub fn for_smoothing_lag(lag: usize) -> Self {
        if lag == 0 {
            Self::unsmoothed()
        } else {
            Self::smoothed()
        }
    }

    /// Settings for estimates from the fixed-lag smoother (15 frames): its errors are about
    /// half the filter's for the force (49 N rms against 105 N) and a quarter for the moment,
    /// so σ_F is 60 N, the relative error 2 %, σ_ξ 8e-6 (chosen on seeds 1–3 of the switching
    /// and the 10-minute dry and wet runs, checked on 1–9, held out on 10–12). The evidence is
    /// kept per bogie and drifts by 10 per second: of the drifts tried (7–12 per second), the
    /// smallest that leaves the largest dry or wet evidence of twelve seeds (5.89) at least 1
    /// below the alert threshold of 7 (README, "The adhesion monitor").
    pub fn smoothed() -> Self {
        ClassifierConfig {
            sigma_force: 60.0,
            sigma_creepage: 8e-6,
            relative_error: 0.02,
            evidence_drift_per_s: 10.0,
            evidence_pooling: EvidencePooling::Bogie,
            skip_force_along_creepage: true,
            ..Self::unsmoothed()
        }
    }

    /// Settings for the filter's own estimates (no smoothing): σ_F 150 N plus 5 %, σ_ξ
    /// 1.5e-5, one CUSUM for the vehicle drifting by 10 per second, flange contact skipped
    /// (docs/monitor.md). The lab's exploration baseline is these without the flange rule.
    pub fn unsmoothed() -> Self {
        ClassifierConfig {
            window_s: 1.0,
            hop_s: 0.01,
            min_creepage: 5e-5,
            min_force: 800.0,
            sigma_force: 150.0,
            sigma_creepage: 1.5e-5,
            relative_error: 0.05,
            huber: 3.0,
            min_lateral_fraction: 0.3,
            skip_force_along_creepage: true,
            samples_per_independent: 25.0,
            min_informative: 40,
            evidence_drift_per_s: 10.0,
            evidence_step_limit: 1.0,
            evidence_cap: 16.0,
            evidence_pooling: EvidencePooling::Vehicle,
        }
    }
}

/// Estimates with these health flags are not used: the filter is settling after a start,
/// a reset or a source restart, the estimate is a prediction without measurements, its
/// creepage is not measured (inertial sensors), or it was made off the installed route
/// (without the curving inputs its forces in a curve are wrong).
pub const UNUSABLE: EstimateHealth = EstimateHealth::CONVERGING
    .union(EstimateHealth::RESET)
    .union(EstimateHealth::PREDICT_ONLY)
    .union(EstimateHealth::RESTART)
    .union(EstimateHealth::CREEPAGE_UNMEASURED)
    .union(EstimateHealth::OFF_ROUTE);

/// Longitudinal creepages ξ_x known from outside the estimator, with their uncertainty.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KnownCreepageX {
    /// ξ_x per wheelset (dimensionless); NaN for a wheelset whose ξ_x is not known.
    pub value: [f64; N_WHEELSETS],
    /// Standard deviation of `value` (dimensionless).
    pub sd: [f64; N_WHEELSETS],
}

/// The creepage that a lumped force implies, given the lateral creepage. A creep force
/// (F, M/l0) = −2 F(s)/s · (ξ_y, ξ_x) points along the creepage vector, so
/// ξ_x = ξ_y (M/l0) / F and s = |ξ_y| |(F, M/l0)| / |F|. An error of ξ_y is magnified by
/// |(F, M/l0)| / |F| in s: the more longitudinal the force, the worse.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InferredCreepage {
    /// Longitudinal creepage ξ_x (dimensionless).
    pub xi_x: f64,
    /// Combined creepage s = |(ξ_x, ξ_y)| (dimensionless).
    pub s: f64,
}

impl InferredCreepage {
    /// From the lumped lateral force F (N), the yaw moment over the half contact distance
    /// M/l0 (N) and the lateral creepage ξ_y. `None` when the force is nearly longitudinal,
    /// |F| < `min_lateral_fraction` · |(F, M/l0)| (the direction is then ill-conditioned), or
    /// when the result is not finite.
    pub fn from_force_direction(
        force: f64,
        moment_per_l0: f64,
        xi_y: f64,
        min_lateral_fraction: f64,
    ) -> Option<Self> {
        let magnitude = force.hypot(moment_per_l0);
        if force.abs() < min_lateral_fraction * magnitude {
            return None;
        }
        let inferred = InferredCreepage {
            xi_x: xi_y * moment_per_l0 / force,
            s: xi_y.abs() * magnitude / force.abs(),
        };
        (inferred.xi_x.is_finite() && inferred.s.is_finite()).then_some(inferred)
    }
}

/// What the classifier needs of an estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimateInput {
    /// Estimate sequence number (the frame's).
    pub seq: u64,
    /// Time (s).
    pub t: f64,
    /// Speed (m/s).
    pub speed: f64,
    /// Track position (m), NaN when unknown.
    pub position: f64,
    /// Lumped lateral forces F (N).
    pub force: [f64; N_WHEELSETS],
    /// Lumped yaw moments M (N m).
    pub moment: [f64; N_WHEELSETS],
    /// Lateral creepages ẏ/V − ψ.
    pub creepage: [f64; N_WHEELSETS],
    /// Longitudinal creepages ξ_x when known from outside; `None` (or a NaN wheelset) when
    /// not: ξ_x is then inferred from the direction of (F, M/l0). The shipped sensor sets do
    /// not give ξ_x (it holds λ y_r / r0, the displacement relative to the rail); the `sweep`
    /// example uses this to study what knowing it, or a rail-relative sensor, would give.
    pub creepage_x: Option<KnownCreepageX>,
    /// Estimator health flags.
    pub health: EstimateHealth,
    /// Set by the monitor (not the estimator) on an input that should have been smoothed
    /// and was not: the smoother's window is still filling, or it passed the filter's own
    /// estimate on (see [`crate::Monitor::push_estimate`]). The classifier's settings for
    /// smoothed estimates are too tight for those.
    pub not_smoothed: bool,
}

impl EstimateInput {
    /// What the classifier takes from one record of the estimator: at frame k, the smoothed
    /// force, moment and creepage of frame k − lag where the estimator smooths (marked not
    /// smoothed when that frame came out unsmoothed, or not yet), with frame k's seq, time,
    /// speed, position and health; the filter's own estimate of frame k where it does not
    /// (lag 0), and where the creepage is not measured (inertial sensors: never judged).
    pub fn from_record(e: &ForceEstimate) -> Self {
        let health = e.health();
        let s = &e.smoothed;
        let mut input = EstimateInput {
            seq: e.seq,
            t: e.t,
            speed: e.speed,
            position: e.position,
            force: e.force,
            moment: e.moment,
            creepage: e.creepage,
            creepage_x: None,
            health,
            not_smoothed: false,
        };
        if s.lag > 0 && !health.contains(EstimateHealth::CREEPAGE_UNMEASURED) {
            if s.status() == SmoothingStatus::Smoothed {
                input.force = s.force;
                input.moment = s.moment;
                input.creepage = s.creepage;
            } else {
                input.not_smoothed = true;
            }
        }
        input
    }

    /// Whether the classifier may use it: healthy, and smoothed where it should be.
    pub fn is_usable(&self) -> bool {
        !self.health.intersects(UNUSABLE) && !self.not_smoothed
    }
}

/// The classifier's decision for one window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WindowDecision {
    /// Seq of the newest estimate in the window.
    pub seq: u64,
    /// Time of the newest estimate (s).
    pub t: f64,
    /// Along-track position (m): the estimate's, or integrated speed.
    pub position: f64,
    /// The best-fitting level; `None` when the window has too few informative samples.
    pub level: Option<AdhesionLevel>,
    /// Probability of `level` (0 when undecided).
    pub confidence: f64,
    /// Probability of each level (dry, wet, low, very low).
    pub probabilities: [f64; 4],
    /// Each wheelset's own best level (`None` when it has too few informative samples).
    pub per_wheelset: [Option<AdhesionLevel>; N_WHEELSETS],
    /// Each wheelset's own probability of low or very low adhesion (0 when undecided).
    pub per_wheelset_p_low: [f64; N_WHEELSETS],
    /// Samples used in the window (all wheelsets).
    pub informative: usize,
    /// Accumulated evidence for low or very low against dry or wet: Page's CUSUM of the
    /// tempered log-likelihood ratio of every informative sample since the evidence last fell
    /// to zero (not limited to the window), pooled over the vehicle or summed over the bogies
    /// ([`EvidencePooling`]).
    pub low_evidence: f64,
    /// Each wheelset's own evidence: the same CUSUM over that wheelset's samples alone, with a
    /// quarter of the drift and of the ceiling. It says which wheelsets the pooled evidence came
    /// from (an alert's wheelsets); it raises nothing.
    pub wheelset_evidence: [f64; N_WHEELSETS],
}

#[derive(Clone, Copy, Default)]
struct SampleFit {
    /// Used by the window (passes every selection, `min_force` included).
    informative: bool,
    /// Used by the evidence (passes every selection but `min_force`).
    evidence: bool,
    residual: [f64; 4],
}

/// The sliding-window classifier. Pure and deterministic.
pub struct AdhesionClassifier {
    config: ClassifierConfig,
    patch: ContactPatch,
    half_contact_distance: f64,
    levels: [PolachParams; 4],
    ring: Vec<[SampleFit; N_WHEELSETS]>,
    head: usize,
    filled: usize,
    sums: [[f64; 4]; N_WHEELSETS],
    counts: [usize; N_WHEELSETS],
    next_decision_t: Option<f64>,
    last_t: Option<f64>,
    position: f64,
    /// One CUSUM per pooling group (only the first `groups()` are used).
    group_evidence: [f64; 2],
    wheelset_evidence: [f64; N_WHEELSETS],
    evidence_drift: f64,
}

impl AdhesionClassifier {
    /// A classifier for the vehicle `params` at an estimate rate of `rate` (Hz).
    pub fn new(params: &VehicleParams, config: ClassifierConfig, rate: f64) -> Self {
        let len = (config.window_s * rate).round().max(1.0) as usize;
        AdhesionClassifier {
            config,
            patch: ContactPatch::new(params),
            half_contact_distance: params.geometry.half_contact_distance,
            levels: AdhesionLevel::ALL.map(|l| l.params()),
            ring: vec![[SampleFit::default(); N_WHEELSETS]; len],
            head: 0,
            filled: 0,
            sums: [[0.0; 4]; N_WHEELSETS],
            counts: [0; N_WHEELSETS],
            next_decision_t: None,
            last_t: None,
            position: 0.0,
            group_evidence: [0.0; 2],
            wheelset_evidence: [0.0; N_WHEELSETS],
            evidence_drift: config.evidence_drift_per_s / rate,
        }
    }

    /// The classifier with its bank's levels under the creep law `law` (`table1` by default).
    pub fn with_creep_law(mut self, law: vehicle_model::CreepLaw) -> Self {
        self.levels = AdhesionLevel::ALL.map(|l| law.params(l));
        self
    }

    /// The classifier with another bank of level hypotheses, in the order dry, wet, low,
    /// very low (the lab's experiments with other levels; the product uses
    /// [`AdhesionClassifier::with_creep_law`]).
    pub fn with_levels(mut self, levels: [PolachParams; 4]) -> Self {
        self.levels = levels;
        self
    }

    /// The settings.
    pub fn config(&self) -> &ClassifierConfig {
        &self.config
    }

    fn fit_sample(&self, e: &EstimateInput, w: usize) -> SampleFit {
        if !e.is_usable() {
            return SampleFit::default();
        }
        let (f, m, xi_y) = (e.force[w], e.moment[w], e.creepage[w]);
        let ml = m / self.half_contact_distance;
        let mag = f.hypot(ml);
        let mut out = SampleFit::default();
        let c = &self.config;
        if !(mag.is_finite() && xi_y.is_finite()) {
            return out;
        }
        if c.skip_force_along_creepage && f * xi_y > 0.0 {
            return out;
        }
        let known = e
            .creepage_x
            .map(|k| (k.value[w], k.sd[w]))
            .filter(|(x, _)| x.is_finite());
        let (xi_x, s, sigma_s) = if let Some((known_x, sd)) = known {
            // ξ_x known: the creepage vector is measured, the force gives only its magnitude.
            let s = known_x.hypot(xi_y);
            let sigma_s = (known_x * sd).hypot(xi_y * c.sigma_creepage) / s;
            (known_x, s, sigma_s)
        } else {
            let Some(inferred) =
                InferredCreepage::from_force_direction(f, ml, xi_y, c.min_lateral_fraction)
            else {
                return out;
            };
            let sigma_s = c.sigma_creepage * mag / f.abs();
            (inferred.xi_x, inferred.s, sigma_s)
        };
        if !sigma_s.is_finite() || s.is_nan() || s < c.min_creepage {
            return out;
        }
        // Errors in both variables: the normalised distance from the measured point (s, |F|)
        // to each level's curve, minimised along the curve (orthogonal distance regression).
        let sigma_f = (c.sigma_force.powi(2) + (c.relative_error * mag).powi(2)).sqrt();
        let (ux, uy) = (xi_x / s, xi_y / s);
        out.evidence = true;
        out.informative = mag >= c.min_force;
        let point = CurvePoint {
            force: mag,
            sigma_force: sigma_f,
            creepage: s,
            sigma_creepage: sigma_s,
            direction: (ux, uy),
            speed: e.speed,
            curving: None,
        };
        let shape = point.shape(&self.patch);
        for (r, adh) in out.residual.iter_mut().zip(&self.levels) {
            *r = point.loss(&shape, &self.patch, adh, c.huber);
        }
        out
    }

    /// Each wheelset's Huber loss against each level's curve (dry, wet, low, very low) for
    /// one estimate; `None` for a wheelset whose sample is not informative.
    pub fn sample_losses(&self, e: &EstimateInput) -> [Option<[f64; 4]>; N_WHEELSETS] {
        std::array::from_fn(|w| {
            let fit = self.fit_sample(e, w);
            fit.evidence.then_some(fit.residual)
        })
    }

    /// Each wheelset's step of the low-adhesion evidence for one estimate on its own (no
    /// creepage delay): the tempered, clamped log-likelihood ratio of low against not low,
    /// 0 for a wheelset whose sample is not used.
    pub fn sample_evidence(&self, e: &EstimateInput) -> [f64; N_WHEELSETS] {
        std::array::from_fn(|w| self.evidence_step(&self.fit_sample(e, w)))
    }

    /// The tempered log-likelihood ratio of the best low level (low, very low) against the
    /// best not-low level (dry, wet), clamped to the step limit; 0 when not used.
    fn evidence_step(&self, fit: &SampleFit) -> f64 {
        if !fit.evidence {
            return 0.0;
        }
        let r = &fit.residual;
        let limit = self.config.evidence_step_limit;
        ((r[0].min(r[1]) - r[2].min(r[3])) / self.config.samples_per_independent)
            .clamp(-limit, limit)
    }

    /// Add (`sign` = 1) or remove (−1) one instant's fits from the window sums.
    fn accumulate(&mut self, fits: &[SampleFit; N_WHEELSETS], sign: f64) {
        for ((fit, count), sums) in fits.iter().zip(&mut self.counts).zip(&mut self.sums) {
            if fit.informative {
                if sign > 0.0 {
                    *count += 1;
                } else {
                    *count -= 1;
                }
                for (sum, r) in sums.iter_mut().zip(&fit.residual) {
                    *sum += sign * r;
                }
            }
        }
    }

    /// Take one estimate; returns a decision every `hop_s`.
    pub fn push(&mut self, e: &EstimateInput) -> Option<WindowDecision> {
        // Position: the estimate's, else integrated speed.
        if e.position.is_finite() {
            self.position = e.position;
        } else if let Some(prev) = self.last_t
            && e.speed.is_finite()
        {
            self.position += e.speed * (e.t - prev).max(0.0);
        }
        self.last_t = Some(e.t);
        let fits: [SampleFit; N_WHEELSETS] = std::array::from_fn(|w| self.fit_sample(e, w));
        if self.filled == self.ring.len() {
            let old = self.ring[self.head];
            self.accumulate(&old, -1.0);
        } else {
            self.filled += 1;
        }
        self.accumulate(&fits, 1.0);
        self.accumulate_evidence(&fits);
        self.ring[self.head] = fits;
        self.head = (self.head + 1) % self.ring.len();
        let due = *self.next_decision_t.get_or_insert(e.t + self.config.hop_s);
        if e.t + 1e-9 < due {
            return None;
        }
        let next = due + self.config.hop_s;
        self.next_decision_t = Some(if next <= e.t {
            e.t + self.config.hop_s
        } else {
            next
        });
        Some(self.decide(e))
    }

    /// Page's CUSUM: add each group's informative samples' evidence steps, less the group's
    /// share of the drift, under its share of the ceiling; and each wheelset's own likewise.
    fn accumulate_evidence(&mut self, fits: &[SampleFit; N_WHEELSETS]) {
        let steps = fits.map(|f| self.evidence_step(&f));
        let cap = self.config.evidence_cap;
        let n = N_WHEELSETS as f64;
        for (s, step) in self.wheelset_evidence.iter_mut().zip(steps) {
            *s = (*s + step - self.evidence_drift / n).clamp(0.0, cap / n);
        }
        let pooling = self.config.evidence_pooling;
        let groups = pooling.groups();
        let mut group_step = [0.0; 2];
        for (w, step) in Wheelset::ALL.iter().zip(steps) {
            group_step[pooling.group(*w)] += step;
        }
        let share = groups as f64;
        for (s, step) in self.group_evidence[..groups].iter_mut().zip(group_step) {
            *s = (*s + step - self.evidence_drift / share).clamp(0.0, cap / share);
        }
    }

    /// The low-adhesion evidence: the sum of the groups' CUSUMs.
    fn low_evidence(&self) -> f64 {
        self.group_evidence[..self.config.evidence_pooling.groups()]
            .iter()
            .sum()
    }

    fn probabilities(&self, sums: &[f64; 4]) -> [f64; 4] {
        let k = self.config.samples_per_independent;
        let min = sums.iter().copied().fold(f64::INFINITY, f64::min);
        let w = sums.map(|s| (-(s - min) / k).exp());
        let total: f64 = w.iter().sum();
        w.map(|v| v / total)
    }

    fn decide(&self, e: &EstimateInput) -> WindowDecision {
        let mut pooled = [0.0; 4];
        let mut informative = 0;
        let mut per_wheelset = [None; N_WHEELSETS];
        let mut per_wheelset_p_low = [0.0; N_WHEELSETS];
        for w in 0..N_WHEELSETS {
            informative += self.counts[w];
            for (p, s) in pooled.iter_mut().zip(&self.sums[w]) {
                *p += s;
            }
            if self.counts[w] >= self.config.min_informative / N_WHEELSETS {
                let p = self.probabilities(&self.sums[w]);
                per_wheelset[w] = Some(AdhesionLevel::ALL[argmax(&p)]);
                per_wheelset_p_low[w] = p[2] + p[3];
            }
        }
        let (level, confidence, probabilities) = if informative >= self.config.min_informative {
            let p = self.probabilities(&pooled);
            let k = argmax(&p);
            (Some(AdhesionLevel::ALL[k]), p[k], p)
        } else {
            (None, 0.0, [0.0; 4])
        };
        WindowDecision {
            seq: e.seq,
            t: e.t,
            position: self.position,
            level,
            confidence,
            probabilities,
            per_wheelset,
            per_wheelset_p_low,
            informative,
            low_evidence: self.low_evidence(),
            wheelset_evidence: self.wheelset_evidence,
        }
    }
}

/// A measured point of a wheelset's creep curve, both coordinates uncertain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurvePoint {
    /// Force magnitude, both wheels (N).
    pub force: f64,
    /// Its σ (N).
    pub sigma_force: f64,
    /// Combined creepage s (dimensionless).
    pub creepage: f64,
    /// Its σ.
    pub sigma_creepage: f64,
    /// Unit creepage direction (ξ_x / s, ξ_y / s).
    pub direction: (f64, f64),
    /// Speed (m/s), for the Polach law's slip-velocity dependence of μ.
    pub speed: f64,
    /// An axle's point in a track curve whose curving creepages are known: the curve is
    /// then |[`Curving::axle_force`]| of the mean longitudinal creepage (`creepage`, its
    /// magnitude: the curving mirrored for a braking point; the direction unused); `None`:
    /// 2 F(s) in `direction`.
    pub curving: Option<Curving>,
}

/// What a track curve adds to an axle's two wheels beside its mean longitudinal creepage
/// ξ̄_x: the curving creepage ±d of each wheel's longitudinal creepage (ξ̄_x + d on the left
/// wheel, ξ̄_x − d on the right; d = l0 (ψ̇/V + κ) + λ y / r0), the lateral creepage ξ_y of
/// both, and the quasi-static load transfer ΔQ of the cant deficiency (the right wheel
/// carries Q + ΔQ, the left Q − ΔQ).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Curving {
    /// d (dimensionless).
    pub differential: f64,
    /// ξ_y = ẏ/V − ψ (dimensionless).
    pub lateral: f64,
    /// ΔQ (N).
    pub load_transfer: f64,
}

impl Curving {
    /// The two wheels' contact patches at their loads: the left wheel's at Q − ΔQ, the
    /// right's at Q + ΔQ (the Hertz semi-axes as Q^(1/3)). Computed once per point, not per
    /// evaluation of the curve ([`Curving::axle_force_on`]).
    pub fn wheel_patches(&self, patch: &ContactPatch) -> [ContactPatch; 2] {
        let q = patch.wheel_load;
        [
            patch.at_load(q - self.load_transfer),
            patch.at_load(q + self.load_transfer),
        ]
    }

    /// F_x of both wheels (N, + with ξ̄) at mean creepage `mean` and speed `speed` (m/s)
    /// under `adhesion`: Σ (F/s)(ξ̄ ± d, ξ_y) (ξ̄ ± d) at each wheel's load (the Hertz
    /// semi-axes as Q^(1/3)). 2 F(ξ̄) at d = ξ_y = ΔQ = 0; odd under (ξ̄, d) → (−ξ̄, −d).
    pub fn axle_force(
        &self,
        patch: &ContactPatch,
        mean: f64,
        speed: f64,
        adhesion: &PolachParams,
    ) -> f64 {
        self.axle_force_on(&self.wheel_patches(patch), mean, speed, adhesion)
    }

    /// [`Curving::axle_force`] on the wheels' patches `wheels` from
    /// [`Curving::wheel_patches`] (left, right).
    pub fn axle_force_on(
        &self,
        wheels: &[ContactPatch; 2],
        mean: f64,
        speed: f64,
        adhesion: &PolachParams,
    ) -> f64 {
        let [left, right] = wheels;
        let at = |wheel: &ContactPatch, xi: f64| {
            wheel.force_per_creepage(xi, self.lateral, speed, adhesion) * xi
        };
        at(left, mean + self.differential) + at(right, mean - self.differential)
    }

    /// The same curve seen from the other sign of ξ̄: d reversed, so that
    /// `mirrored().axle_force(|ξ̄|)` is |`axle_force(ξ̄)`| for a braking ξ̄ < 0.
    pub fn mirrored(self) -> Self {
        Curving {
            differential: -self.differential,
            ..self
        }
    }
}

impl CurvePoint {
    /// The normalised distance from the point to the level `adhesion`'s curve 2 F(s) of
    /// `patch`, minimised along the curve within 4 σ of the creepage (orthogonal distance
    /// regression): errors in both variables, so that the concave curves do not bias a
    /// plain force residual at the noisy s.
    ///
    /// On straight track the curve is smooth, and the search is Newton's on its closed-form
    /// derivatives (`newton_min`, [`CreepCurve::force_and_derivatives`]). A point in a
    /// track curve keeps Brent's method (`brent_min`), which needs no derivatives and
    /// searches more widely: its curve |[`Curving::axle_force`]| has a kink where the axle's
    /// force changes sign near ξ̄ = 0, with a minimum of the distance on each side, and a
    /// descent from the measured creepage would settle in the nearer one. On straight track
    /// a low level's curve, which peaks at a small creepage, can give a point far above it
    /// two minima too, and Newton's may stop in the higher one where Brent's finds the
    /// lower: on the bench's `line` records its distance is longer than Brent's by more than
    /// 1e-3 in 0.06–0.09 % of the searches, by at most 0.11.
    ///
    /// `shape` is the point's curve on `patch` ([`CurvePoint::shape`]), prepared once for
    /// the four levels.
    pub fn distance(
        &self,
        shape: &CurveShape,
        patch: &ContactPatch,
        adhesion: &PolachParams,
    ) -> f64 {
        let (lowest, tol) = (self.lowest_u(), self.search_tol(patch, adhesion));
        match shape {
            CurveShape::Straight(curve) => newton_min(
                |u| self.residual_derivatives(curve, adhesion, u),
                lowest,
                4.0,
                tol,
            ),
            shape => brent_min(
                |u| self.distance2_at(shape, adhesion, u),
                lowest,
                4.0,
                0.0,
                tol,
            ),
        }
        .sqrt()
    }

    /// The squared normalised distance to the curve's point at the normalised creepage
    /// u = (s' − s)/σ_s (u = 0: the measured creepage).
    fn distance2_at(&self, shape: &CurveShape, adhesion: &PolachParams, u: f64) -> f64 {
        let pred = self.curve_force(shape, adhesion, self.creepage + self.sigma_creepage * u);
        u * u + ((self.force - pred) / self.sigma_force).powi(2)
    }

    /// The normalised force residual r(u) = (F − 2 F(s'))/σ_F at s' = s + σ_s u on the
    /// straight-track curve `curve`, and its first and second derivatives in u.
    fn residual_derivatives(
        &self,
        curve: &CreepCurve,
        adhesion: &PolachParams,
        u: f64,
    ) -> [f64; 3] {
        let s = self.creepage + self.sigma_creepage * u;
        let [f, slope, curvature] = curve.force_and_derivatives(s, self.speed, adhesion);
        let per_u = -2.0 * self.sigma_creepage / self.sigma_force;
        [
            (self.force - 2.0 * f) / self.sigma_force,
            per_u * slope,
            per_u * self.sigma_creepage * curvature,
        ]
    }

    /// The search's lower end in u: 4 σ below the creepage, or zero creepage.
    fn lowest_u(&self) -> f64 {
        (-self.creepage / self.sigma_creepage).max(-4.0)
    }

    /// The tolerance of the search in u = (s' − s)/σ_s: [`DISTANCE_TOL`] over the
    /// sharpness of the distance's minimum, √(1 + k²) with k = σ_s 2 f'(0)/σ_F the curve's
    /// steepest (initial) slope in units of the point's σ's, so that a force-precise point
    /// (a narrow valley in u) is located as well as a creepage-precise one.
    fn search_tol(&self, patch: &ContactPatch, adhesion: &PolachParams) -> f64 {
        let (f11, f22) = patch.initial_slope(adhesion);
        let (ux, uy) = self.direction;
        let k = 2.0 * (f11 * ux).hypot(f22 * uy) * self.sigma_creepage / self.sigma_force;
        DISTANCE_TOL / k.hypot(1.0)
    }

    /// What the level's curve of this point is evaluated on: `patch` in the point's
    /// direction, or the two wheels' loaded patches of its curving creepages.
    pub fn shape(&self, patch: &ContactPatch) -> CurveShape {
        match &self.curving {
            Some(c) => CurveShape::Curving(*c, c.wheel_patches(patch)),
            None => CurveShape::Straight(patch.along(self.direction.0, self.direction.1)),
        }
    }

    /// The level's curve 2 F(s) at combined creepage `s` in the point's direction, or with
    /// the point's curving creepages at mean creepage `s` (N).
    fn curve_force(&self, shape: &CurveShape, adhesion: &PolachParams, s: f64) -> f64 {
        match shape {
            CurveShape::Curving(c, wheels) => {
                c.axle_force_on(wheels, s, self.speed, adhesion).abs()
            }
            CurveShape::Straight(curve) => {
                2.0 * curve.force_and_derivatives(s, self.speed, adhesion)[0]
            }
        }
    }

    /// The Huber loss with threshold `huber` of [`CurvePoint::distance`]: quadratic near the
    /// curve, linear beyond, so that an outlier (a flange impact) weighs as a few samples.
    pub fn loss(
        &self,
        shape: &CurveShape,
        patch: &ContactPatch,
        adhesion: &PolachParams,
        huber: f64,
    ) -> f64 {
        let z = self.distance(shape, patch, adhesion);
        if z <= huber {
            0.5 * z * z
        } else {
            huber * z - 0.5 * huber * huber
        }
    }

    /// [`CurvePoint::loss`] of the region on and below the curve: 0 when the point's force is
    /// at most the curve's at its creepage, the loss of its distance to the curve when above.
    /// For a point that may lie anywhere below its level's curve (an axle in a track curve,
    /// [`crate::longitudinal`]).
    pub fn loss_below(
        &self,
        shape: &CurveShape,
        patch: &ContactPatch,
        adhesion: &PolachParams,
        huber: f64,
    ) -> f64 {
        if self.force <= self.curve_force(shape, adhesion, self.creepage) {
            0.0
        } else {
            self.loss(shape, patch, adhesion, huber)
        }
    }
}

/// A [`CurvePoint`]'s curve, what of it does not depend on the level: prepared once per
/// point ([`CurvePoint::shape`]) for its four levels' distance searches.
pub enum CurveShape {
    /// 2 F(s) of one patch in the point's direction.
    Straight(CreepCurve),
    /// [`Curving::axle_force_on`] of the wheels' loaded patches.
    Curving(Curving, [ContactPatch; 2]),
}

/// How closely [`CurvePoint::distance`] locates the nearest point of the curve, in units of
/// the creepage's σ.
const DISTANCE_TOL: f64 = 1e-2;

/// Minimum value of a function on [a, b] by Brent's method (parabolic interpolation
/// safeguarded by golden-section steps; R. P. Brent, *Algorithms for Minimization without
/// Derivatives*, 1973, ch. 5), starting from `x0` and stopping when the minimiser is known
/// to within `tol` (absolute, in the argument's unit) or after 40 evaluations; a minimum
/// within a few `tol` of an end is the end's value. On the curve distances it needs half the
/// evaluations of the 20-step golden-section search it replaced, and is closer (the test
/// below).
fn brent_min(f: impl Fn(f64) -> f64, lo: f64, hi: f64, x0: f64, tol: f64) -> f64 {
    const C: f64 = 0.381_966_011_250_105_1; // (3 − √5)/2
    let (mut a, mut b) = (lo, hi);
    let mut x = x0.clamp(a, b);
    let (mut w, mut v) = (x, x);
    let mut fx = f(x);
    let (mut fw, mut fv) = (fx, fx);
    // The step before last (e) and the last step (d).
    let (mut d, mut e) = (0.0_f64, 0.0_f64);
    for _ in 0..40 {
        let xm = 0.5 * (a + b);
        let tol2 = 2.0 * tol;
        if (x - xm).abs() <= tol2 - 0.5 * (b - a) {
            break;
        }
        let mut golden = true;
        if e.abs() > tol {
            // The parabola through (v, fv), (w, fw), (x, fx): its vertex is x + p/q.
            let r = (x - w) * (fx - fv);
            let q = (x - v) * (fx - fw);
            let mut p = (x - v) * q - (x - w) * r;
            let mut q = 2.0 * (q - r);
            if q > 0.0 {
                p = -p;
            }
            q = q.abs();
            // Accepted when it falls inside [a, b] and moves less than half the step
            // before last (so that the steps shrink).
            if p.abs() < (0.5 * q * e).abs() && p > q * (a - x) && p < q * (b - x) {
                e = d;
                d = p / q;
                let u = x + d;
                if u - a < tol2 || b - u < tol2 {
                    d = tol.copysign(xm - x);
                }
                golden = false;
            }
        }
        if golden {
            e = if x >= xm { a - x } else { b - x };
            d = C * e;
        }
        let u = if d.abs() >= tol {
            x + d
        } else {
            x + tol.copysign(d)
        };
        let fu = f(u);
        if fu <= fx {
            if u >= x {
                a = x;
            } else {
                b = x;
            }
            (v, fv) = (w, fw);
            (w, fw) = (x, fx);
            (x, fx) = (u, fu);
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if fu <= fw || w == x {
                (v, fv) = (w, fw);
                (w, fw) = (u, fu);
            } else if fu <= fv || v == x || v == w {
                (v, fv) = (u, fu);
            }
        }
    }
    // The steps stop `tol` short of an end: a minimum there (a steep one, at the end of the
    // bracket) is the end's value.
    for end in [lo, hi] {
        if (x - end).abs() <= 3.0 * tol && x != end {
            fx = fx.min(f(end));
        }
    }
    fx
}

/// Minimum over u in [lo, hi] of u² + r(u)², where `f`(u) gives the residual r and its
/// derivatives r′ and r″, by Newton's steps Δu = −(u + r r′)/(1 + r′² + r r″) from u = 0
/// (Gauss–Newton's, without r r″, where the sum is not convex), each halved while it does not
/// lower the sum, so that every step descends; stops when a step is shorter than `tol`
/// (absolute, in u) or after 40 evaluations.
fn newton_min(f: impl Fn(f64) -> [f64; 3], lo: f64, hi: f64, tol: f64) -> f64 {
    let mut u = 0.0_f64.clamp(lo, hi);
    let [mut r, mut slope, mut curvature] = f(u);
    let mut sum = u * u + r * r;
    let mut evaluations = 1;
    while evaluations < 40 {
        let gauss_newton = 1.0 + slope * slope;
        let newton = gauss_newton + r * curvature;
        let second = if newton > 0.0 { newton } else { gauss_newton };
        let mut next = (u - (u + r * slope) / second).clamp(lo, hi);
        loop {
            if (next - u).abs() < tol || evaluations >= 40 {
                return sum;
            }
            let at_next = f(next);
            evaluations += 1;
            let sum_next = next * next + at_next[0] * at_next[0];
            if sum_next <= sum {
                (u, sum) = (next, sum_next);
                [r, slope, curvature] = at_next;
                break;
            }
            next = 0.5 * (u + next);
        }
    }
    sum
}

/// Index of the largest of four probabilities (the first on a tie).
pub(crate) fn argmax(p: &[f64; 4]) -> usize {
    let mut k = 0;
    for i in 1..4 {
        if p[i] > p[k] {
            k = i;
        }
    }
    k
}

/// Wheelset names of a decision that point to low adhesion: those whose own window level is
/// low or very low, and those whose own evidence has reached `min_evidence`.
pub fn low_wheelsets(d: &WindowDecision, min_evidence: f64) -> shm_types::WheelsetMask {
    Wheelset::ALL
        .iter()
        .zip(d.per_wheelset.iter().zip(&d.wheelset_evidence))
        .filter(|(_, (l, s))| {
            matches!(l, Some(AdhesionLevel::Low | AdhesionLevel::VeryLow)) || **s >= min_evidence
        })
        .fold(shm_types::WheelsetMask::empty(), |m, (w, _)| {
            m | shm_types::WheelsetMask::of(w.index())
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One estimate whose every wheelset carries the exact lumped creep force of `level` at
    /// the creepages (ξ_x, ξ_y); `known_x` says whether ξ_x is given to the classifier.
    fn on_curve(
        params: &VehicleParams,
        level: AdhesionLevel,
        (xi_x, xi_y): (f64, f64),
        known_x: bool,
    ) -> EstimateInput {
        let patch = ContactPatch::new(params);
        let l0 = params.geometry.half_contact_distance;
        let per_creepage = 2.0 * patch.force_per_creepage(xi_x, xi_y, 20.0, &level.params());
        EstimateInput {
            seq: 0,
            t: 0.0,
            speed: 20.0,
            position: f64::NAN,
            force: [-per_creepage * xi_y; N_WHEELSETS],
            moment: [-per_creepage * xi_x * l0; N_WHEELSETS],
            creepage: [xi_y; N_WHEELSETS],
            creepage_x: known_x.then_some(KnownCreepageX {
                value: [xi_x; N_WHEELSETS],
                sd: [1e-5; N_WHEELSETS],
            }),
            health: EstimateHealth::empty(),
            not_smoothed: false,
        }
    }

    #[test]
    fn a_known_longitudinal_creepage_is_used_where_the_force_direction_is_not() {
        let params = VehicleParams::ward2011();
        let classifier = AdhesionClassifier::new(
            &params,
            ClassifierConfig {
                skip_force_along_creepage: false,
                ..ClassifierConfig::unsmoothed()
            },
            1000.0,
        );
        // Mostly lateral creepage: both paths see the sample, and both find it on the curve
        // of its level (the smallest loss), since the force direction is exact here.
        for known in [false, true] {
            let e = on_curve(&params, AdhesionLevel::Low, (3e-4, 2e-3), known);
            let losses = classifier.sample_losses(&e)[0].expect("a lateral sample is used");
            let best = argmax(&losses.map(|l| -l));
            assert_eq!(AdhesionLevel::ALL[best], AdhesionLevel::Low, "{losses:?}");
            assert!(
                classifier.sample_evidence(&e)[0] > 0.0,
                "low is evidence of low"
            );
        }
        // Mostly longitudinal creepage: the direction is ill-conditioned, so the inferring
        // path skips the sample; with ξ_x known it is used, and reads as low.
        let inferred = on_curve(&params, AdhesionLevel::Low, (2e-3, 3e-4), false);
        assert!(classifier.sample_losses(&inferred)[0].is_none());
        let known = on_curve(&params, AdhesionLevel::Low, (2e-3, 3e-4), true);
        assert!(classifier.sample_losses(&known)[0].is_some());
        assert!(classifier.sample_evidence(&known)[0] > 0.0);
        // And a dry sample at the same creepages is evidence against low.
        let dry = on_curve(&params, AdhesionLevel::Dry, (2e-3, 3e-4), true);
        assert!(classifier.sample_evidence(&dry)[0] < 0.0);
    }

    #[test]
    fn another_bank_of_levels_is_what_the_losses_are_taken_against() {
        let params = VehicleParams::ward2011();
        let classifier =
            || AdhesionClassifier::new(&params, ClassifierConfig::for_smoothing_lag(15), 1000.0);
        let e = on_curve(&params, AdhesionLevel::Low, (3e-4, 2e-3), false);
        let losses = classifier().sample_losses(&e)[0].expect("a lateral sample is used");
        // The default bank given explicitly changes nothing.
        let same = classifier().with_levels(AdhesionLevel::ALL.map(|l| l.params()));
        assert_eq!(same.sample_losses(&e)[0], Some(losses));
        // A bank of wet only: every column is wet's loss, and the sample (on the low
        // curve) fits it worse than low.
        let wet = classifier().with_levels([AdhesionLevel::Wet.params(); 4]);
        let wet_losses = wet.sample_losses(&e)[0].expect("used");
        assert_eq!(wet_losses, [losses[1]; 4]);
        assert!(wet_losses[2] > losses[2], "{wet_losses:?} {losses:?}");
    }

    #[test]
    fn the_force_direction_gives_back_the_creepage() {
        let params = VehicleParams::ward2011();
        let l0 = params.geometry.half_contact_distance;
        for (xi_x, xi_y) in [(-7e-4, 8e-4), (3e-4, -2e-3), (1e-5, 1e-4)] {
            let e = on_curve(&params, AdhesionLevel::Low, (xi_x, xi_y), false);
            let inferred =
                InferredCreepage::from_force_direction(e.force[0], e.moment[0] / l0, xi_y, 0.3)
                    .expect("lateral enough");
            assert!((inferred.xi_x - xi_x).abs() < 1e-12 * xi_x.abs().max(1e-4));
            assert!((inferred.s - xi_x.hypot(xi_y)).abs() < 1e-12 * inferred.s);
        }
        // A nearly longitudinal force (|F| = 0.1 |(F, M/l0)|) gives nothing at a fraction of 0.3.
        let e = on_curve(&params, AdhesionLevel::Dry, (1e-3, 1e-4), false);
        assert_eq!(
            InferredCreepage::from_force_direction(e.force[0], e.moment[0] / l0, 1e-4, 0.3),
            None
        );
    }

    #[test]
    fn a_force_along_its_creepage_is_not_read_as_a_creep_force() {
        let params = VehicleParams::ward2011();
        // In flange contact the flange force outweighs the creep force: the lumped force
        // points along the creepage. Here the creep force of dry rail at ξ_y = 8e-4, turned
        // round and reduced to 3 kN by a flange force (high-level track, seed 9, 37.97 s).
        let mut e = on_curve(&params, AdhesionLevel::Dry, (-7e-4, 8e-4), false);
        let scale = 3000.0 / e.force[0].abs();
        e.force = e.force.map(|f| -f * scale);
        e.moment = e.moment.map(|m| -m * scale);
        let shipped = ClassifierConfig::smoothed();
        assert!(shipped.skip_force_along_creepage);
        let unchecked = ClassifierConfig {
            skip_force_along_creepage: false,
            ..shipped
        };
        let read = |c| AdhesionClassifier::new(&params, c, 1000.0).sample_evidence(&e)[0];
        assert!(
            read(unchecked) > 0.5,
            "read as a creep force, it looks like low adhesion"
        );
        assert_eq!(read(shipped), 0.0, "skipped");
        // The creep force itself, opposing its creepage, is used (and reads as dry).
        let dry = on_curve(&params, AdhesionLevel::Dry, (-7e-4, 8e-4), false);
        let c = AdhesionClassifier::new(&params, shipped, 1000.0);
        assert!(c.sample_evidence(&dry)[0] < 0.0);
    }

    #[test]
    fn per_bogie_evidence_is_not_cancelled_by_the_bogie_still_on_dry_rail() {
        let params = VehicleParams::ward2011();
        // A patch under the front bogie only: its wheelsets read low, the rear bogie's dry.
        let low = on_curve(&params, AdhesionLevel::Low, (3e-4, 2e-3), false);
        let dry = on_curve(&params, AdhesionLevel::Dry, (3e-4, 2e-3), false);
        let mut e = low;
        for w in [Wheelset::RF, Wheelset::RR] {
            let i = w.index();
            (e.force[i], e.moment[i]) = (dry.force[i], dry.moment[i]);
        }
        let evidence_after_half_a_second = |pooling| {
            let config = ClassifierConfig {
                evidence_pooling: pooling,
                ..ClassifierConfig::smoothed()
            };
            let mut c = AdhesionClassifier::new(&params, config, 1000.0);
            let mut last = None;
            for i in 0..500 {
                let mut x = e;
                (x.seq, x.t) = (i, i as f64 * 1e-3);
                last = c.push(&x).or(last);
            }
            last.expect("decided").low_evidence
        };
        let vehicle = evidence_after_half_a_second(EvidencePooling::Vehicle);
        let bogie = evidence_after_half_a_second(EvidencePooling::Bogie);
        assert_eq!(
            vehicle, 0.0,
            "the rear bogie's dry samples cancel the front's"
        );
        let cap = ClassifierConfig::smoothed().evidence_cap;
        // The front bogie's CUSUM alone, at its ceiling of half the vehicle's.
        assert!((bogie - cap / 2.0).abs() < 1e-9, "{bogie}");
    }

    /// The distance to a level's curve against an independent solution, the minimum over a
    /// fine grid of the bracket refined by bisection of the grid's best cell, over points
    /// from near the origin to past the peak, with sharp (force-precise) and flat minima;
    /// and Brent's method's evaluations per point, against the 22 of the golden-section
    /// search it replaced.
    #[test]
    fn a_point_on_the_wet_curve_at_a_cruising_force_is_within_the_margin_of_the_low_curve() {
        // The motored bogie cruising on `line` (polach2005, 33 m/s): a point exactly on the
        // wet curve, at the bogie's σ (force: its own 115 N beside 5 % model error; creepage
        // 7.6e-5). Its loss difference, low less wet, against the longitudinal evidence's
        // margin of 3: low is held however accurate the point, up to about 2.4 kN; and at
        // 2.0 kN still with a force σ of 64 N (the measured error, 2.5 % model error).
        let patch = ContactPatch::new(&VehicleParams::ward2011());
        let law = vehicle_model::CreepLaw::Polach2005;
        let config = crate::longitudinal::LongitudinalConfig::default();
        let (wet, low) = (
            law.params(AdhesionLevel::Wet),
            law.params(AdhesionLevel::Low),
        );
        let difference = |force: f64, sigma_force: f64| {
            let creepage = patch
                .axle_creepage(force, 33.0, &wet)
                .expect("wet carries it");
            let p = CurvePoint {
                force,
                sigma_force,
                creepage,
                sigma_creepage: 7.6e-5,
                direction: (1.0, 0.0),
                speed: 33.0,
                curving: None,
            };
            let huber = config.huber;
            let shape = p.shape(&patch);
            let d = p.loss(&shape, &patch, &low, huber) - p.loss(&shape, &patch, &wet, huber);
            eprintln!(
                "{force} N at {creepage:.3e}, σ_F {sigma_force:.0} N: {:.2} σ from low, loss difference {d:.2}",
                p.distance(&shape, &patch, &low)
            );
            d
        };
        let sigma = |force: f64| 115.0_f64.hypot(config.relative_error * force);
        for force in [2000.0, 2200.0, 2300.0] {
            assert!(difference(force, sigma(force)) < config.margin);
        }
        assert!(difference(2500.0, sigma(2500.0)) > config.margin);
        assert!(difference(2000.0, 64.0) < config.margin);
    }

    #[test]
    fn curve_distance_matches_a_fine_grid_in_half_brents_evaluations() {
        let params = VehicleParams::ward2011();
        let patch = ContactPatch::new(&params);
        // Worst relative error, evaluations in all and at most, per search: Newton's (the
        // shipped one on straight track), Brent's (kept for points in track curves).
        let mut worst = [0.0_f64; 2];
        let mut evaluations = [0usize; 2];
        let mut most = [0usize; 2];
        let mut points = 0usize;
        for level in AdhesionLevel::ALL {
            let adh = level.params();
            for direction in [(1.0, 0.0), (0.6, 0.8)] {
                for s in [0.0, 5e-4, 2e-3, 6e-3, 1.5e-2] {
                    for sigma_creepage in [1e-5, 1e-4, 1e-3] {
                        for scale in [0.5, 1.0, 1.3] {
                            for sigma_force in [50.0, 500.0] {
                                let dry = AdhesionLevel::Dry.params();
                                let p = CurvePoint {
                                    force: scale
                                        * 2.0
                                        * patch.force(direction.0 * s, direction.1 * s, 20.0, &dry),
                                    sigma_force,
                                    creepage: s,
                                    sigma_creepage,
                                    direction,
                                    speed: 20.0,
                                    curving: None,
                                };
                                // The reference: the law itself (not the searched curve's
                                // closed form) on a fine grid, refined by ternary search.
                                let d2 = |u: f64| {
                                    let sp = s + sigma_creepage * u;
                                    let f = 2.0
                                        * patch.force(
                                            direction.0 * sp,
                                            direction.1 * sp,
                                            20.0,
                                            &adh,
                                        );
                                    u * u + ((p.force - f) / sigma_force).powi(2)
                                };
                                let lowest = p.lowest_u();
                                let n = 20_000;
                                let step = (4.0 - lowest) / n as f64;
                                let best = (0..=n)
                                    .map(|k| lowest + step * k as f64)
                                    .min_by(|x, y| d2(*x).total_cmp(&d2(*y)))
                                    .unwrap();
                                let (mut lo, mut hi) =
                                    ((best - step).max(lowest), (best + step).min(4.0));
                                for _ in 0..60 {
                                    let (m1, m2) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
                                    if d2(m1) < d2(m2) { hi = m2 } else { lo = m1 }
                                }
                                let reference = d2(0.5 * (lo + hi)).min(d2(best)).sqrt();
                                let tol = p.search_tol(&patch, &adh);
                                let curve = patch.along(direction.0, direction.1);
                                let count = [std::cell::Cell::new(0), std::cell::Cell::new(0)];
                                let z = [
                                    newton_min(
                                        |u| {
                                            count[0].set(count[0].get() + 1);
                                            p.residual_derivatives(&curve, &adh, u)
                                        },
                                        lowest,
                                        4.0,
                                        tol,
                                    )
                                    .sqrt(),
                                    brent_min(
                                        |u| {
                                            count[1].set(count[1].get() + 1);
                                            d2(u)
                                        },
                                        lowest,
                                        4.0,
                                        0.0,
                                        tol,
                                    )
                                    .sqrt(),
                                ];
                                assert_eq!(z[0], p.distance(&p.shape(&patch), &patch, &adh));
                                for k in 0..2 {
                                    let error = (z[k] - reference).abs() / reference.max(1.0);
                                    worst[k] = worst[k].max(error);
                                    evaluations[k] += count[k].get();
                                    most[k] = most[k].max(count[k].get());
                                }
                                points += 1;
                            }
                        }
                    }
                }
            }
        }
        let mean = evaluations.map(|n| n as f64 / points as f64);
        eprintln!(
            "{points} points: Newton worst relative error {:.2e}, evaluations mean {:.1}, \
             most {}; Brent {:.2e}, {:.1}, {}",
            worst[0], mean[0], most[0], worst[1], mean[1], most[1]
        );
        // Measured: Newton 5.3e-4 (an absolute 5e-4 at z = 0.017), 2.3 evaluations, at most
        // 9; Brent 2.8e-4 and 11.1 (the golden-section search before it: 2.1e-2, at the
        // bracket's ends, in 22).
        assert!(worst[0] < 1e-3 && worst[1] < 1e-3, "{worst:?}");
        assert!(mean[1] < 12.0, "{mean:?}");
        assert!(mean[0] < 0.5 * mean[1], "{mean:?}");
    }
}
