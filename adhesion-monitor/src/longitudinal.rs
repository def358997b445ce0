//! Longitudinal adhesion evidence (issue #22, item 1): what each axle's estimated longitudinal
//! creep force and mean creepage say of the adhesion level while it brakes or drives.
//!
//! Physics: an axle's (F_x, ξ̄_x) is a point of its creep curve, F_x = 2 F(|ξ̄_x|) on both
//! wheels on straight track. The estimator gives both coordinates with their σ; each level's
//! Polach curve is scored by the point's orthogonal distance to it
//! ([`crate::classifier::CurvePoint`]), a Huber loss summed over a window and divided by the
//! estimates per independent sample (the estimates are correlated over the filter's
//! bandwidth). The levels within [`LongitudinalConfig::margin`] of the best are held: one
//! level is a [`Verdict::Level`], two neighbours a [`Verdict::Pair`] (under `table1` the
//! initial slope is the same on dry and wet rail, so below saturation they are one curve:
//! `dry_or_wet`), more an [`Verdict::Unknown`] with [`Unknown::Ambiguous`].
//!
//! Where the physics gives no answer the verdict says why ([`Unknown`]): an axle that
//! neither brakes nor drives carries no longitudinal evidence (its force is below
//! [`LongitudinalConfig::min_force`]); an axle whose radius is not calibrated has no
//! creepage; a flagged axle or estimate is not used.
//!
//! In a curve each wheel also carries the curving creepage ±d (d = l0 κ − λ y / r0: 7.5e-4 in
//! a 1000 m curve at the track centre, as large as a braking creepage) and a lateral creepage
//! ξ_y, neither observed, so the mean creepage no longer places the point on the
//! straight-track curve: used as on straight track, braking at 33 m/s in the wet 1000 m curve
//! of `line` read as low adhesion in every seed. But they can only lower the force: a wheel's
//! longitudinal force is F(s) ξ_x / s ≤ F(|ξ_x|) (F(s)/s falls with s, the curve being
//! concave), and F(ξ̄ + d) + F(ξ̄ − d) ≤ 2 F(ξ̄) (concavity again). So where the track within
//! the vehicle's length curves more than [`LongitudinalConfig::max_curvature`], a level is
//! scored only by how far the point lies *above* its curve ([`CurvePoint::loss_below`]): a
//! curve sample can exclude the wetter levels (a force too large for them) and never a drier
//! one, so there the verdict is `dry`, `dry_or_wet` or `unknown` ([`Unknown::InCurve`] when
//! three levels or more fit), never a low level. Curve samples do not calibrate a radius
//! against the law. Where the sensor set measures d and ξ_y (the full-state set's y and ψ
//! relative to the track: [`CurvingObserver`]), a curve sample is scored two-sided against the
//! curve they and the cant deficiency's load transfer shift ([`Curving::axle_force`]), its
//! force's σ joined by the effect of d's error ([`LongitudinalConfig::curving_sd`]): there dry
//! is told from wet, and still no low level is given.
//!
//! A bogie's two axles are 2.5 m apart on one rail and, motored or braked, see the same torque
//! command: the estimator then learns only the sum of their torque gains, and each axle's
//! force carries the unlearnt split in its σ (on `line`, wet rail at a cruising force left
//! ambiguous for that alone). Their summed force has the split cancelled
//! ([`LongitudinalSample::bogie_force_sd`]). So each window also scores the bogie as one
//! point, the axles' mean force and mean creepage (their creepage σ taken as fully
//! correlated) on straight track, and where neither of its axles judges one level alone (each
//! is a pair or `ambiguous`, [`Verdict::is_open`]), the bogie's verdict, under the same rules,
//! stands for each axle whose verdict it narrows ([`Verdict::narrows`],
//! [`AxleJudgement::bogie_pair`]), unless it lies outside either axle's pair.
//!
//! Beside the level, the adhesion in use |F_x| / (2 Q) is a lower bound of μ0, slide or not:
//! Polach's μ falls from μ0 with the slip velocity.
//!
//! Pure and deterministic: samples in, judgements out; no allocation per sample, no clock.

use crate::classifier::{CurvePoint, CurveShape, Curving};
use crate::law_calibration::{LawCalibration, LawCalibrationConfig};
use shm_types::{AxleHealth, EstimateHealth, ForceEstimate, N_BOGIES, UnknownReason};
use vehicle_model::body::{N_WHEELSETS, Wheelset};
use vehicle_model::{AdhesionLevel, ContactPatch, CreepLaw, PolachParams, Route, VehicleParams};

/// Settings of the longitudinal evidence.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LongitudinalConfig {
    /// Window of one judgement (s).
    pub window_s: f64,
    /// Levels whose tempered loss is within this of the best are held.
    pub margin: f64,
    /// Estimates per independent sample.
    pub samples_per_independent: f64,
    /// Smallest |F_x| of an axle that brakes or drives (N).
    pub min_force: f64,
    /// Relative model error of the force, beside the estimate's σ.
    pub relative_error: f64,
    /// Huber threshold of the normalised distance.
    pub huber: f64,
    /// Lowest speed of a sample (m/s).
    pub min_speed: f64,
    /// Largest |curvature| (1/m) of the track under the vehicle for a sample scored as on
    /// straight track; above it the sample is scored one-sided (a curve sample).
    pub max_curvature: f64,
    /// Fewest samples of a window for a verdict.
    pub min_samples: u32,
    /// σ of an observed curving creepage d ([`LongitudinalSample::curving`]): its force's
    /// sensitivity to d joins the force's σ of a curve sample scored two-sided.
    pub curving_sd: f64,
}

impl Default for LongitudinalConfig {
    /// 0.2 s windows, margin 3, 200 estimates per independent sample, 1 kN, 5 %, Huber 2,
    /// 5 m/s, radius above 5 km, half the window's frames at 1 kHz. Chosen on `line` and
    /// `demo` seed 1 (`cargo run --release -p lab --bin longitudinal_levels`).
    fn default() -> Self {
        LongitudinalConfig {
            window_s: 0.2,
            margin: 3.0,
            samples_per_independent: 200.0,
            min_force: 1000.0,
            relative_error: 0.05,
            huber: 2.0,
            min_speed: 5.0,
            max_curvature: 2e-4,
            min_samples: 100,
            curving_sd: 4.5e-4,
        }
    }
}

/// Why an axle's adhesion is not judged.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Unknown {
    /// The axle neither brakes nor drives: its creep force is below the minimum.
    NoExcitation,
    /// The axle's radius is not calibrated: no creepage.
    NotCalibrated,
    /// The axle or the estimate is flagged (failed tachometer, missing torque, off the
    /// route, a reset; [`UNUSABLE`]).
    Flagged,
    /// In a curve: most of the window's samples were curve samples, which exclude only the
    /// wetter levels, and three or more levels fit as well; or the curvature of the track
    /// under the vehicle is not known (no position).
    InCurve,
    /// Below the lowest speed.
    Slow,
    /// Three or more levels fit as well.
    Ambiguous,
}

impl Unknown {
    /// Every reason, in declaration order.
    pub const ALL: [Unknown; 6] = [
        Unknown::NoExcitation,
        Unknown::NotCalibrated,
        Unknown::Flagged,
        Unknown::InCurve,
        Unknown::Slow,
        Unknown::Ambiguous,
    ];

    /// The reason on the wire.
    pub const fn reason(self) -> UnknownReason {
        match self {
            Unknown::NoExcitation => UnknownReason::NoExcitation,
            Unknown::NotCalibrated => UnknownReason::NotCalibrated,
            Unknown::Flagged => UnknownReason::Flagged,
            Unknown::InCurve => UnknownReason::InCurve,
            Unknown::Slow => UnknownReason::Slow,
            Unknown::Ambiguous => UnknownReason::Ambiguous,
        }
    }

    /// Name used in files and JSON.
    pub const fn name(self) -> &'static str {
        self.reason().name()
    }
}

/// One axle's judgement over a window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Verdict {
    /// One level fits best by the margin.
    Level(AdhesionLevel),
    /// Two neighbouring levels fit; the drier of the two.
    Pair(AdhesionLevel),
    /// No level: why.
    Unknown(Unknown),
}

impl Verdict {
    /// Whether `level` is what the verdict holds (a pair holds both of its levels).
    pub fn holds(&self, level: AdhesionLevel) -> bool {
        self.level().members() & shm_types::AdhesionLevel::from(level).members() != 0
    }

    /// The verdict as a level on the wire: a level, a pair, or `unknown`.
    pub fn level(&self) -> shm_types::AdhesionLevel {
        use shm_types::AdhesionLevel as L;
        match *self {
            Verdict::Level(l) => l.into(),
            Verdict::Pair(AdhesionLevel::Dry) => L::DryOrWet,
            Verdict::Pair(AdhesionLevel::Wet) => L::WetOrLow,
            Verdict::Pair(_) => L::LowOrVeryLow,
            Verdict::Unknown(_) => L::Unknown,
        }
    }

    /// `dry`, `dry_or_wet`, …, `unknown`.
    pub fn name(&self) -> &'static str {
        self.level().name()
    }

    /// Not one level, from the window's own evidence: a pair, or `ambiguous` (more than two
    /// levels fit, or a low level that the axle may not say). Its bogie, scored as one
    /// point, may narrow it.
    pub fn is_open(&self) -> bool {
        matches!(
            self,
            Verdict::Pair(_) | Verdict::Unknown(Unknown::Ambiguous)
        )
    }

    /// Whether this verdict (a bogie's) says more than `axle`'s and agrees with it: any level
    /// or pair where `axle` is `ambiguous`; a level it holds where `axle` is a pair.
    pub fn narrows(&self, axle: Verdict) -> bool {
        match (*self, axle) {
            (Verdict::Unknown(_), _) => false,
            (_, Verdict::Unknown(Unknown::Ambiguous)) => true,
            (Verdict::Level(l), Verdict::Pair(_)) => axle.holds(l),
            _ => false,
        }
    }
}

/// One axle's judgement and what it rests on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxleJudgement {
    /// The verdict.
    pub verdict: Verdict,
    /// Largest adhesion in use of the window's samples, at its 3 σ lower bound:
    /// (|F_x| − 3 σ_F) / (2 Q), at least 0 (NaN without a sample). A wheel's creep force
    /// cannot exceed μ0 Q (the Polach μ falls from μ0 with the slip), so no level whose μ0 lies
    /// below it can be the rail's.
    pub adhesion_in_use: f64,
    /// Samples used.
    pub samples: u32,
    /// The probability of the held levels, the levels' losses read as log-likelihoods
    /// (the tempered losses' softmax); NaN without a verdict.
    pub confidence: f64,
    /// The axle's creepage came at the nominal radius, with the offset learnt against the
    /// law ([`crate::law_calibration`]). Such a verdict never says low or very low (it is
    /// `ambiguous` instead, or `wet_or_low` where the window held those two: that pair
    /// raises and clears no alert): the offset was learnt on dry and wet rail, and at a
    /// cruising force its error is as large as the gap between the wet and the low curves (on `line`
    /// under `table1`, wet rail read `low_or_very_low` in traction at 1.8 kN: 1 false alert
    /// in three of five runs).
    pub law_calibrated: bool,
    /// Without the law's offset the window would be `not_calibrated`: the axle braked or
    /// drove with its radius not calibrated by the estimator in more of the window's samples
    /// than any other reason left unused (slow, say, or with the offset used). Its
    /// lateral view is not used, just as before the law calibration.
    pub uncalibrated_excited: bool,
    /// The verdict and its confidence are the axle's bogie's, scored as one point: neither
    /// axle judged one level alone, and the bogie's verdict narrows this axle's.
    pub bogie_pair: bool,
}

/// What the evidence needs of one estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LongitudinalSample {
    /// Time (s).
    pub t: f64,
    /// Speed (m/s).
    pub speed: f64,
    /// Largest |curvature| of the track under the vehicle (1/m); NaN when unknown (no route).
    pub curvature: f64,
    /// F_x per axle (N), + forward.
    pub force: [f64; N_WHEELSETS],
    /// Its σ (N).
    pub force_sd: [f64; N_WHEELSETS],
    /// ξ̄_x per axle, NaN where not calibrated.
    pub creepage: [f64; N_WHEELSETS],
    /// Its σ.
    pub creepage_sd: [f64; N_WHEELSETS],
    /// σ of each bogie's summed F_x (N), front FF + FR and rear RF + RR, the axles' errors'
    /// correlation included ([`shm_types::LongitudinalEstimate::bogie_force_sd`]); NaN where
    /// unknown.
    pub bogie_force_sd: [f64; N_BOGIES],
    /// Per-axle health.
    pub axle_health: [AxleHealth; N_WHEELSETS],
    /// The estimate's health.
    pub health: EstimateHealth,
    /// r_w (1 + k) / r0 per axle once the estimator has a radius (NaN before): the wheels the
    /// vehicle runs on.
    pub radius_ratio: [f64; N_WHEELSETS],
    /// Whether that radius is calibrated (σ within 2.5e-5 of it).
    pub radius_calibrated: [bool; N_WHEELSETS],
    /// Each axle's curving creepages where the sensor set observes them
    /// ([`CurvingObserver`]); `None` where not (the onboard set: no yaw or lateral position
    /// relative to the track).
    pub curving: [Option<Curving>; N_WHEELSETS],
}

/// Estimate flags under which no axle is judged: no longitudinal channels, off the installed
/// route (no curvature known, the route's gradient missing from the speed filter), a reset,
/// a source restart or a prediction without measurements. (The lateral filter's own settling,
/// `CONVERGING`, does not touch the longitudinal estimate.)
pub const UNUSABLE: EstimateHealth = EstimateHealth::LONGITUDINAL_UNOBSERVED
    .union(EstimateHealth::OFF_ROUTE)
    .union(EstimateHealth::RESET)
    .union(EstimateHealth::RESTART)
    .union(EstimateHealth::PREDICT_ONLY);

impl LongitudinalSample {
    /// From an estimator record, with the track's largest |curvature| under the vehicle
    /// ([`curvature_under`]).
    pub fn from_record(e: &ForceEstimate, curvature: f64) -> Self {
        let l = &e.longitudinal;
        LongitudinalSample {
            t: e.t,
            speed: e.speed,
            curvature,
            force: l.force,
            force_sd: l.force_sd,
            creepage: l.creepage,
            creepage_sd: l.creepage_sd,
            bogie_force_sd: l.bogie_force_sd,
            axle_health: std::array::from_fn(|w| l.axle_health(w)),
            health: e.health(),
            radius_ratio: l.radius_ratio,
            radius_calibrated: std::array::from_fn(|w| l.calibrated & (1 << w) != 0),
            curving: [None; N_WHEELSETS],
        }
    }
}

/// Each wheelset's curving creepages from the filter's estimated states, where the sensor set
/// measures them: d = l0 (ψ̇/V + κ) + λ y / r0 (ψ̇ and y relative to the track, κ at the
/// wheelset), the estimated ξ_y, and the load transfer of the cant deficiency there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurvingObserver {
    /// l0 (m).
    half_contact_distance: f64,
    /// λ.
    conicity: f64,
    /// r0 (m).
    rolling_radius: f64,
    wheelset_x: [f64; N_WHEELSETS],
    load_transfer_per_acd: f64,
}

impl CurvingObserver {
    /// For the vehicle `params`.
    pub fn new(params: &VehicleParams) -> Self {
        let g = &params.geometry;
        CurvingObserver {
            half_contact_distance: g.half_contact_distance,
            conicity: g.conicity,
            rolling_radius: g.rolling_radius,
            wheelset_x: params.wheelset_x(),
            load_transfer_per_acd: vehicle_model::curving::load_transfer_per_acd(params),
        }
    }

    /// Each wheelset's [`Curving`] of estimate `e`, the body centre `distance` metres along
    /// `route`. `None` where the sensor set does not measure it
    /// ([`EstimateHealth::CREEPAGE_UNMEASURED`]: the states' y and ψ relative to the track
    /// are then the model's, off the truth's by as much as d itself,
    /// `lab/src/bin/curve_gaps.rs`) or the speed or a state is not finite.
    pub fn observe(
        &self,
        e: &ForceEstimate,
        route: &Route,
        distance: f64,
    ) -> [Option<Curving>; N_WHEELSETS] {
        if e.health().contains(EstimateHealth::CREEPAGE_UNMEASURED)
            || e.speed.is_nan()
            || e.speed <= 0.0
        {
            return [None; N_WHEELSETS];
        }
        let mut piece = usize::MAX;
        Wheelset::ALL.map(|w| {
            let b = w.body();
            let track = route.alignment_near(distance + self.wheelset_x[w.index()], &mut piece);
            let differential = self.half_contact_distance
                * (e.states[b.state_psidot()] / e.speed + track.curvature)
                + self.conicity * e.states[b.state_y()] / self.rolling_radius;
            let lateral = e.creepage[w.index()];
            let load_transfer =
                self.load_transfer_per_acd * track.cant_deficiency_acceleration(e.speed);
            (differential.is_finite() && lateral.is_finite() && load_transfer.is_finite())
                .then_some(Curving {
                    differential,
                    lateral,
                    load_transfer,
                })
        })
    }
}

/// The largest |curvature| (1/m) of `route` within `half_length` (m) of the route position
/// `position`, sampled every 5 m: the track under a vehicle whose position is known to a few
/// metres.
pub fn curvature_under(route: &Route, position: f64, half_length: f64) -> f64 {
    let centre = route.distance_at(position);
    let steps = (2.0 * half_length / 5.0).ceil().max(1.0) as usize;
    // The samples lie a few metres apart, mostly on one piece of the route.
    let mut piece = usize::MAX;
    (0..=steps)
        .map(|k| {
            let s = centre - half_length + 2.0 * half_length * k as f64 / steps as f64;
            route.alignment_near(s, &mut piece).curvature.abs()
        })
        .fold(0.0, f64::max)
}

/// One axle's point of its creep curve in one sample, as the evidence uses it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct AxlePoint {
    track: Track,
    /// F_x (N), + forward.
    force: f64,
    /// ξ̄_x after the law's offset where the axle's radius has none, signed.
    creepage: f64,
    /// Its σ.
    creepage_sd: f64,
    /// The law's offset it came with was carried from an earlier run.
    carried_offset: bool,
    /// The curving creepages of a curve sample where the sensor set observes them.
    curving: Option<Curving>,
}

/// The reason counted most (the last of [`Unknown::ALL`] on a tie).
fn most_unused(unused: &[u32; 6]) -> Unknown {
    Unknown::ALL
        .into_iter()
        .max_by_key(|r| unused[*r as usize])
        .unwrap_or(Unknown::NoExcitation)
}

/// The track under a usable sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Track {
    /// Straight or nearly (|κ| up to [`LongitudinalConfig::max_curvature`]): the point lies on
    /// its level's curve.
    Straight,
    /// A curve: the point lies on or below its level's curve.
    Curve,
}

/// One axle's window being gathered.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Window {
    loss: [f64; 4],
    samples: u32,
    adhesion_in_use: f64,
    /// Why the window's samples were not used, counted.
    unused: [u32; 6],
    /// A sample's creepage came with the law's offset.
    law_calibrated: bool,
    /// Samples used in a curve (one-sided, or two-sided with observed curving creepages).
    curve_samples: u32,
    /// Of them, those scored two-sided.
    observed_curve_samples: u32,
    /// Each sample's reason as it was without the law's offset (the estimator's calibration
    /// only), counted, and the samples used so.
    unused_without_law: [u32; 6],
    used_without_law: u32,
}

/// The longitudinal evidence of the four axles. Pure and deterministic.
#[derive(Clone, Debug)]
pub struct LongitudinalEvidence {
    config: LongitudinalConfig,
    patch: ContactPatch,
    levels: [PolachParams; 4],
    axle_load: f64,
    calibration: LawCalibration,
    windows: [Window; N_WHEELSETS],
    /// Each bogie scored as one point.
    bogies: [Window; N_BOGIES],
    window_end: Option<f64>,
}

impl LongitudinalEvidence {
    /// The evidence for the vehicle `params` under the creep law `law`.
    pub fn new(params: &VehicleParams, law: CreepLaw, config: LongitudinalConfig) -> Self {
        LongitudinalEvidence {
            config,
            patch: ContactPatch::new(params),
            levels: AdhesionLevel::ALL.map(|l| law.params(l)),
            axle_load: 2.0 * params.wheel_load(),
            calibration: LawCalibration::new(params, law, LawCalibrationConfig::default()),
            windows: [Window::default(); N_WHEELSETS],
            bogies: [Window::default(); N_BOGIES],
            window_end: None,
        }
    }

    /// The settings.
    pub fn config(&self) -> &LongitudinalConfig {
        &self.config
    }

    /// Whether axle `w`'s part of one sample is used, or why not.
    pub fn usable(&self, e: &LongitudinalSample, w: Wheelset) -> Result<(), Unknown> {
        self.usable_given(e, w, self.usable_but_radius(e, w))
            .map(|_| ())
    }

    /// [`LongitudinalEvidence::usable`] from the result of
    /// [`LongitudinalEvidence::usable_but_radius`] for the same sample and axle.
    fn usable_given(
        &self,
        e: &LongitudinalSample,
        w: Wheelset,
        but_radius: Result<Track, Unknown>,
    ) -> Result<Track, Unknown> {
        let track = but_radius?;
        let i = w.index();
        if e.axle_health[i].contains(AxleHealth::NOT_CALIBRATED)
            && self.calibration.offset_in_use(i).is_none()
        {
            return Err(Unknown::NotCalibrated);
        }
        Ok(track)
    }

    /// The calibration of the axles the estimator has not calibrated, against the law.
    pub fn calibration(&self) -> &LawCalibration {
        &self.calibration
    }

    /// Start axle `i`'s calibration against the law from an offset of an earlier run
    /// ([`LawCalibration::carry`]).
    pub fn carry_offset(&mut self, i: usize, offset: f64, sd: f64) {
        self.calibration.carry(i, offset, sd);
    }

    /// The wheels the carried offsets were learnt on ([`LawCalibration::carry_wheels`]).
    pub fn carry_wheels(&mut self, radius_ratio: &[f64; N_WHEELSETS]) {
        self.calibration.carry_wheels(radius_ratio);
    }

    /// [`LongitudinalEvidence::usable`] but for the want of a radius, and on which track.
    fn usable_but_radius(&self, e: &LongitudinalSample, w: Wheelset) -> Result<Track, Unknown> {
        let c = &self.config;
        let i = w.index();
        if e.health.intersects(UNUSABLE)
            || e.axle_health[i]
                .intersects(AxleHealth::TACHOMETER_FAILED.union(AxleHealth::TORQUE_MISSING))
        {
            return Err(Unknown::Flagged);
        }
        if e.speed.is_nan() || e.speed < c.min_speed {
            return Err(Unknown::Slow);
        }
        if e.force[i].is_nan() || e.force[i].abs() < c.min_force {
            return Err(Unknown::NoExcitation);
        }
        if !e.creepage[i].is_finite() || !e.creepage_sd[i].is_finite() {
            return Err(Unknown::NotCalibrated);
        }
        if e.curvature.is_nan() {
            return Err(Unknown::InCurve);
        }
        Ok(if e.curvature.abs() > c.max_curvature {
            Track::Curve
        } else {
            Track::Straight
        })
    }

    /// Each level's Huber loss (dry, wet, low, very low) for axle `w` of one sample, or why
    /// it is not used.
    pub fn sample_losses(&self, e: &LongitudinalSample, w: Wheelset) -> Result<[f64; 4], Unknown> {
        self.losses_given(e, w, self.usable_but_radius(e, w))
    }

    /// [`LongitudinalEvidence::sample_losses`] from the result of
    /// [`LongitudinalEvidence::usable_but_radius`] for the same sample and axle.
    fn losses_given(
        &self,
        e: &LongitudinalSample,
        w: Wheelset,
        but_radius: Result<Track, Unknown>,
    ) -> Result<[f64; 4], Unknown> {
        let p = self.point_given(e, w, but_radius)?;
        let i = w.index();
        Ok(self.losses(p.track, &self.curve_point(e, p, e.force_sd[i])))
    }

    /// Axle `w`'s point of one sample, or why it is not used.
    fn point_given(
        &self,
        e: &LongitudinalSample,
        w: Wheelset,
        but_radius: Result<Track, Unknown>,
    ) -> Result<AxlePoint, Unknown> {
        let track = self.usable_given(e, w, but_radius)?;
        let i = w.index();
        let (creepage, creepage_sd, carried_offset) = match self.calibration.offset_in_use(i) {
            Some(o) if e.axle_health[i].contains(AxleHealth::NOT_CALIBRATED) => (
                e.creepage[i] - o.offset,
                e.creepage_sd[i].hypot(o.sd),
                o.carried,
            ),
            _ => (e.creepage[i], e.creepage_sd[i], false),
        };
        Ok(AxlePoint {
            track,
            force: e.force[i],
            creepage,
            creepage_sd,
            carried_offset,
            curving: if track == Track::Curve {
                e.curving[i]
            } else {
                None
            },
        })
    }

    /// The curve point of `p` whose force has the estimate's σ `force_sd` (N).
    fn curve_point(&self, e: &LongitudinalSample, p: AxlePoint, force_sd: f64) -> CurvePoint {
        let force = p.force.abs();
        // The curve of |ξ̄|: a braking point's curving seen mirrored.
        let curving = p
            .curving
            .map(|c| if p.creepage < 0.0 { c.mirrored() } else { c });
        CurvePoint {
            force,
            sigma_force: force_sd.hypot(self.config.relative_error * force),
            creepage: p.creepage.abs(),
            sigma_creepage: p.creepage_sd,
            direction: (1.0, 0.0),
            speed: e.speed,
            curving,
        }
    }

    /// Each level's Huber loss of `point` on `track`: on straight track its distance to
    /// the level's curve; in a curve with observed curving creepages, the same to the curve
    /// they shift, the force's σ joined by its sensitivity to d at the level
    /// ([`LongitudinalConfig::curving_sd`]); in a curve without, only how far it lies above.
    fn losses(&self, track: Track, point: &CurvePoint) -> [f64; 4] {
        let huber = self.config.huber;
        match (track, point.curving) {
            (Track::Straight, _) => {
                let shape = point.shape(&self.patch);
                self.levels
                    .map(|adh| point.loss(&shape, &self.patch, &adh, huber))
            }
            (Track::Curve, Some(c)) => {
                let wheels = c.wheel_patches(&self.patch);
                let shape = CurveShape::Curving(c, wheels);
                self.levels.map(|adh| {
                    let sd = self.config.curving_sd;
                    let shifted = |d: f64| {
                        Curving {
                            differential: d,
                            ..c
                        }
                        .axle_force_on(
                            &wheels,
                            point.creepage,
                            point.speed,
                            &adh,
                        )
                    };
                    // The force's change per σ_d, from the steeper side over 2 σ_d: the axle
                    // force is concave in d, and a linear sensitivity would understate an error
                    // that moves a wheel towards saturation.
                    let at = shifted(c.differential);
                    let sensitivity = 0.5
                        * (shifted(c.differential + 2.0 * sd) - at)
                            .abs()
                            .max((shifted(c.differential - 2.0 * sd) - at).abs());
                    CurvePoint {
                        sigma_force: point.sigma_force.hypot(sensitivity),
                        ..*point
                    }
                    .loss(&shape, &self.patch, &adh, huber)
                })
            }
            (Track::Curve, None) => {
                let shape = point.shape(&self.patch);
                self.levels
                    .map(|adh| point.loss_below(&shape, &self.patch, &adh, huber))
            }
        }
    }

    /// Bogie `b`'s two axles' points of one sample where both are used on straight track,
    /// braking or driving alike: what the bogie point and the partner check compare.
    fn straight_partners(
        b: usize,
        points: &[Option<AxlePoint>; N_WHEELSETS],
    ) -> Option<[AxlePoint; 2]> {
        let [a, c] = Wheelset::BY_BOGIE[b].map(|w| points[w.index()]);
        let (a, c) = (a?, c?);
        (a.track == Track::Straight
            && c.track == Track::Straight
            && a.force.signum() == c.force.signum())
        .then_some([a, c])
    }

    /// Bogie `b`'s point of one sample from its axles' points ([`Self::straight_partners`]),
    /// the summed force's σ known. The mean force has half the summed σ; the creepage σ is
    /// the mean of the axles' (as if fully correlated: the law's offsets were learnt on the
    /// same runs).
    fn bogie_point(
        &self,
        e: &LongitudinalSample,
        [a, c]: [AxlePoint; 2],
        b: usize,
    ) -> Option<CurvePoint> {
        let sd = e.bogie_force_sd[b];
        sd.is_finite().then(|| {
            let mean = AxlePoint {
                track: Track::Straight,
                force: 0.5 * (a.force + c.force),
                creepage: 0.5 * (a.creepage + c.creepage),
                creepage_sd: 0.5 * (a.creepage_sd + c.creepage_sd),
                carried_offset: a.carried_offset || c.carried_offset,
                curving: None,
            };
            self.curve_point(e, mean, 0.5 * sd)
        })
    }

    /// Add one sample; at the end of each window, every axle's judgement.
    pub fn push(&mut self, e: &LongitudinalSample) -> Option<[AxleJudgement; N_WHEELSETS]> {
        let end = *self.window_end.get_or_insert(e.t + self.config.window_s);
        let carried = e
            .axle_health
            .map(|h| h.contains(AxleHealth::RADIUS_CARRIED));
        self.calibration
            .observe_wheels(&e.radius_ratio, &e.radius_calibrated, &carried);
        let mut points = [None; N_WHEELSETS];
        for w in Wheelset::ALL {
            let i = w.index();
            let but_radius = self.usable_but_radius(e, w);
            if e.axle_health[i].contains(AxleHealth::NOT_CALIBRATED)
                && e.force[i] < 0.0
                && but_radius == Ok(Track::Straight)
            {
                self.calibration
                    .add(i, e.creepage[i], e.force[i], e.force_sd[i], e.speed);
            }
            let point = self.point_given(e, w, but_radius);
            points[i] = point.ok();
            let losses =
                point.map(|p| self.losses(p.track, &self.curve_point(e, p, e.force_sd[i])));
            // The sample's reason without the law's offset (None: used).
            let without_law = match (
                but_radius,
                e.axle_health[i].contains(AxleHealth::NOT_CALIBRATED),
            ) {
                (Err(why @ (Unknown::Flagged | Unknown::Slow | Unknown::NoExcitation)), _) => {
                    Some(why)
                }
                (_, true) => Some(Unknown::NotCalibrated),
                (Err(why), false) => Some(why),
                (Ok(_), false) => None,
            };
            let window = &mut self.windows[w.index()];
            match without_law {
                Some(why) => window.unused_without_law[why as usize] += 1,
                None => window.used_without_law += 1,
            }
            match losses {
                Ok(loss) => {
                    for (sum, l) in window.loss.iter_mut().zip(loss) {
                        *sum += l;
                    }
                    window.samples += 1;
                    window.curve_samples += u32::from(but_radius == Ok(Track::Curve));
                    window.observed_curve_samples +=
                        u32::from(but_radius == Ok(Track::Curve) && e.curving[i].is_some());
                    window.law_calibrated |= e.axle_health[i].contains(AxleHealth::NOT_CALIBRATED);
                    let in_use =
                        ((e.force[i].abs() - 3.0 * e.force_sd[i]) / self.axle_load).max(0.0);
                    window.adhesion_in_use = window.adhesion_in_use.max(in_use);
                }
                Err(why) => window.unused[why as usize] += 1,
            }
        }
        for (b, axles) in Wheelset::BY_BOGIE.iter().enumerate() {
            let Some(partners) = Self::straight_partners(b, &points) else {
                continue;
            };
            if partners.iter().any(|p| p.carried_offset) {
                self.calibration
                    .add_partners(b, partners.map(|p| p.creepage));
            }
            if let Some(point) = self.bogie_point(e, partners, b) {
                let loss = self.losses(Track::Straight, &point);
                let window = &mut self.bogies[b];
                for (sum, l) in window.loss.iter_mut().zip(loss) {
                    *sum += l;
                }
                window.samples += 1;
                window.law_calibrated |= axles
                    .iter()
                    .any(|w| e.axle_health[w.index()].contains(AxleHealth::NOT_CALIBRATED));
            }
        }
        if e.t < end {
            return None;
        }
        self.window_end = Some(end + self.config.window_s);
        let mut judgements = std::array::from_fn(|i| {
            let window = std::mem::take(&mut self.windows[i]);
            self.judge(&window)
        });
        // The calibration against the law learns from the axles' own verdicts.
        self.calibration
            .close_window(&judgements, &e.axle_health, self.config.min_samples);
        for (b, axles) in Wheelset::BY_BOGIE.iter().enumerate() {
            let window = std::mem::take(&mut self.bogies[b]);
            let open = |w: &Wheelset| judgements[w.index()].verdict.is_open();
            if !axles.iter().all(open) || window.samples < self.config.min_samples.max(1) {
                continue;
            }
            let bogie = self.judge(&window);
            // A bogie verdict outside an axle's pair contradicts it: then neither is narrowed.
            let agrees = |w: &Wheelset| {
                let axle = judgements[w.index()].verdict;
                bogie.verdict == axle || bogie.verdict.narrows(axle)
            };
            if !axles.iter().all(agrees) {
                continue;
            }
            for w in axles {
                let j = &mut judgements[w.index()];
                if bogie.verdict.narrows(j.verdict) {
                    j.verdict = bogie.verdict;
                    j.confidence = bogie.confidence;
                    j.bogie_pair = true;
                }
            }
        }
        Some(judgements)
    }

    fn judge(&self, window: &Window) -> AxleJudgement {
        let c = &self.config;
        let mut confidence = f64::NAN;
        let verdict = if window.samples < c.min_samples.max(1) {
            // The reason most of the window's samples were not used.
            Verdict::Unknown(most_unused(&window.unused))
        } else {
            let score = window.loss.map(|l| l / c.samples_per_independent);
            let best = score.iter().copied().fold(f64::INFINITY, f64::min);
            let held = score.map(|s| s - best < c.margin);
            let weight = score.map(|s| (best - s).exp());
            let held_weight: f64 = (0..4).filter(|&k| held[k]).map(|k| weight[k]).sum();
            confidence = held_weight / weight.iter().sum::<f64>();
            let first = held.iter().position(|h| *h).unwrap_or(0);
            let count = held.iter().filter(|h| **h).count();
            match count {
                1 => Verdict::Level(AdhesionLevel::ALL[first]),
                2 if held.get(first + 1) == Some(&true) => Verdict::Pair(AdhesionLevel::ALL[first]),
                _ => Verdict::Unknown(Unknown::Ambiguous),
            }
        };
        let holds_low = |v: Verdict| v.holds(AdhesionLevel::Low) || v.holds(AdhesionLevel::VeryLow);
        let verdict = match verdict {
            // `wet_or_low` raises and clears no alert: a law-calibrated axle may say it.
            v if window.law_calibrated
                && holds_low(v)
                && v != Verdict::Pair(AdhesionLevel::Wet) =>
            {
                Verdict::Unknown(Unknown::Ambiguous)
            }
            // A curve sample scored two-sided rests on the filter's y and ψ̇, off by 3e-4 in
            // d (median, full-state set): it tells dry from wet, never a low level.
            v if window.observed_curve_samples > 0 && holds_low(v) => {
                Verdict::Unknown(Unknown::InCurve)
            }
            v => v,
        };
        let verdict = match verdict {
            Verdict::Unknown(Unknown::Ambiguous) if 2 * window.curve_samples > window.samples => {
                Verdict::Unknown(Unknown::InCurve)
            }
            v => v,
        };
        AxleJudgement {
            verdict,
            law_calibrated: window.law_calibrated,
            uncalibrated_excited: window.used_without_law < c.min_samples.max(1)
                && most_unused(&window.unused_without_law) == Unknown::NotCalibrated,
            adhesion_in_use: if window.samples > 0 {
                window.adhesion_in_use
            } else {
                f64::NAN
            },
            samples: window.samples,
            confidence,
            bogie_pair: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples of every axle at (F_x, ξ̄_x) on the curve of `level` under `law` at creepage
    /// `xi` (braking), 30 m/s, straight track, noise-free but with typical σ.
    fn on_curve(law: CreepLaw, level: AdhesionLevel, xi: f64, t: f64) -> LongitudinalSample {
        let params = VehicleParams::ward2011();
        let patch = ContactPatch::new(&params);
        let f = -2.0 * patch.force(xi, 0.0, 30.0, &law.params(level));
        LongitudinalSample {
            t,
            speed: 30.0,
            curvature: 0.0,
            force: [f; N_WHEELSETS],
            force_sd: [150.0; N_WHEELSETS],
            creepage: [-xi; N_WHEELSETS],
            creepage_sd: [8e-5; N_WHEELSETS],
            bogie_force_sd: [100.0; N_BOGIES],
            axle_health: [AxleHealth::empty(); N_WHEELSETS],
            health: EstimateHealth::empty(),
            radius_ratio: [f64::NAN; N_WHEELSETS],
            radius_calibrated: [false; N_WHEELSETS],
            curving: [None; N_WHEELSETS],
        }
    }

    fn judge(
        law: CreepLaw,
        mut sample: impl FnMut(f64) -> LongitudinalSample,
    ) -> [AxleJudgement; N_WHEELSETS] {
        let mut e = LongitudinalEvidence::new(
            &VehicleParams::ward2011(),
            law,
            LongitudinalConfig::default(),
        );
        let mut last = None;
        for k in 0..=400 {
            if let Some(j) = e.push(&sample(k as f64 * 1e-3)) {
                last = Some(j);
            }
        }
        last.expect("two windows of 0.2 s")
    }

    #[test]
    fn a_braking_point_on_a_levels_curve_is_judged_that_level_where_the_law_separates_it() {
        // Under polach2005 wet rail's slope is 0.29 of dry's: a braking creepage of 1e-3
        // tells them apart. Under table1 dry and wet share the slope below saturation: a pair.
        for level in [AdhesionLevel::Dry, AdhesionLevel::Wet] {
            let j = judge(CreepLaw::Polach2005, |t| {
                on_curve(CreepLaw::Polach2005, level, 1e-3, t)
            });
            assert!(
                j.iter().all(|j| j.verdict == Verdict::Level(level)),
                "{level:?}: {j:?}"
            );
            let j = judge(CreepLaw::Table1, |t| {
                on_curve(CreepLaw::Table1, level, 1e-3, t)
            });
            assert!(
                j.iter()
                    .all(|j| j.verdict == Verdict::Pair(AdhesionLevel::Dry)),
                "{level:?}: {j:?}"
            );
            assert_eq!(j[0].verdict.name(), "dry_or_wet");
            assert!(j[0].verdict.holds(level) && !j[0].verdict.holds(AdhesionLevel::Low));
        }
        // A slide on low adhesion (creepage 0.02) under either law: low, and the adhesion in
        // use is the force over the axle load, below μ0 = 0.06.
        for law in CreepLaw::ALL {
            let j = judge(law, |t| on_curve(law, AdhesionLevel::Low, 0.02, t));
            assert!(
                j.iter()
                    .all(|j| j.verdict == Verdict::Level(AdhesionLevel::Low)),
                "{j:?}"
            );
            assert!(
                j[0].adhesion_in_use > 0.03 && j[0].adhesion_in_use < 0.06,
                "{j:?}"
            );
            assert_eq!(j[0].samples, 200);
        }
    }

    #[test]
    fn a_bogie_whose_axles_judge_no_one_level_alone_is_judged_by_its_summed_force() {
        // Wet rail under polach2005, braking at 4.4 kN an axle (the low curve's 2.6 kN at
        // that creepage, 1.5e-3). Each axle's force is off by the unlearnt split of its
        // bogie's torque gains (±8 %) and its σ says so (1.5 kN); the bogie's sum is exact
        // and its σ small (200 N).
        let law = CreepLaw::Polach2005;
        let at = |xi: f64, bogie_sd: f64| {
            move |t| {
                let mut s = on_curve(law, AdhesionLevel::Wet, xi, t);
                for (i, share) in [1.08, 0.92, 1.08, 0.92].into_iter().enumerate() {
                    s.force[i] *= share;
                }
                s.force_sd = [1500.0; N_WHEELSETS];
                s.bogie_force_sd = [bogie_sd; N_BOGIES];
                s
            }
        };
        let split = |bogie_sd: f64| at(1.5e-3, bogie_sd);
        let j = judge(law, split(f64::NAN));
        assert!(
            j.iter()
                .all(|j| j.verdict == Verdict::Unknown(Unknown::Ambiguous) && !j.bogie_pair),
            "{j:?}"
        );
        let j = judge(law, split(200.0));
        assert!(
            j.iter()
                .all(|j| j.verdict == Verdict::Level(AdhesionLevel::Wet)
                    && j.bogie_pair
                    && j.confidence > 0.5),
            "{j:?}"
        );
        // At 2.4 kN (creepage 8e-4; low 1.9 kN) the bogie narrows it to a pair.
        let j = judge(law, at(8e-4, 200.0));
        assert!(
            j.iter()
                .all(|j| j.verdict == Verdict::Pair(AdhesionLevel::Wet) && j.bogie_pair),
            "{j:?}"
        );
        assert_eq!(j[0].verdict.name(), "wet_or_low");
        // An axle judged alone keeps its own verdict, and its neighbour is not paired.
        let j = judge(law, |t| {
            let mut s = split(200.0)(t);
            s.force_sd[0] = 150.0;
            s.force[0] /= 1.08;
            s
        });
        assert_eq!(j[0].verdict, Verdict::Level(AdhesionLevel::Wet));
        assert!(!j[0].bogie_pair && !j[1].bogie_pair, "{j:?}");
        assert_eq!(j[1].verdict, Verdict::Unknown(Unknown::Ambiguous));
        assert!(j[2].bogie_pair && j[3].bogie_pair);
        // A pair is not one level either: at 1e-3 with each axle's σ 600 N, FF alone says
        // `wet_or_low` and FR is `ambiguous`; their bogie says `wet` for both.
        let narrower = |bogie_sd: f64| {
            move |t| {
                let mut s = at(1e-3, bogie_sd)(t);
                s.force_sd = [600.0; N_WHEELSETS];
                s
            }
        };
        let j = judge(law, narrower(f64::NAN));
        assert_eq!(j[0].verdict, Verdict::Pair(AdhesionLevel::Wet), "{j:?}");
        assert_eq!(j[1].verdict, Verdict::Unknown(Unknown::Ambiguous), "{j:?}");
        let j = judge(law, narrower(200.0));
        for a in &j[..2] {
            assert!(
                a.verdict == Verdict::Level(AdhesionLevel::Wet) && a.bogie_pair,
                "{j:?}"
            );
        }
    }

    #[test]
    fn a_bogie_narrows_an_axle_verdict_only_to_what_the_axle_holds() {
        use AdhesionLevel::{Dry, Low, Wet};
        let ambiguous = Verdict::Unknown(Unknown::Ambiguous);
        assert!(ambiguous.is_open() && Verdict::Pair(Wet).is_open());
        assert!(!Verdict::Level(Wet).is_open() && !Verdict::Unknown(Unknown::Slow).is_open());
        // Anything where the axle held more than two levels.
        assert!(Verdict::Level(Low).narrows(ambiguous));
        assert!(Verdict::Pair(Wet).narrows(ambiguous));
        // A level of the axle's pair, not another level nor another pair.
        assert!(Verdict::Level(Wet).narrows(Verdict::Pair(Dry)));
        assert!(!Verdict::Level(Low).narrows(Verdict::Pair(Dry)));
        assert!(!Verdict::Pair(Wet).narrows(Verdict::Pair(Dry)));
        assert!(!Verdict::Pair(Dry).narrows(Verdict::Pair(Dry)));
        // Never an `unknown`, and never over a level.
        assert!(!ambiguous.narrows(ambiguous));
        assert!(!Verdict::Level(Dry).narrows(Verdict::Level(Wet)));
    }

    #[test]
    fn a_law_calibrated_axle_at_a_cruising_force_may_say_wet_or_low_but_never_low() {
        // Motored axles (2, 3) at the nominal radius, their offset 5e-3 carried, drive on
        // polach2005 curves; the trailers (0, 1), calibrated, see the same point.
        let law = CreepLaw::Polach2005;
        let params = VehicleParams::ward2011();
        let patch = ContactPatch::new(&params);
        let judged = |force: f64, creepage: f64| {
            let mut e = LongitudinalEvidence::new(&params, law, LongitudinalConfig::default());
            for i in [2, 3] {
                e.carry_offset(i, 5e-3, 1e-5);
            }
            let mut last = None;
            for k in 1..=400 {
                let mut s = on_curve(law, AdhesionLevel::Wet, 1e-3, f64::from(k) * 1e-3);
                s.force = [force; N_WHEELSETS];
                s.creepage = [creepage; N_WHEELSETS];
                for i in [2, 3] {
                    s.axle_health[i] = AxleHealth::NOT_CALIBRATED;
                    s.creepage[i] += 5e-3;
                }
                if let Some(j) = e.push(&s) {
                    last = Some(j);
                }
            }
            last.expect("a window")
        };
        // On the wet curve at the cruising force, 2.1 kN: wet and low both held.
        let wet = patch
            .axle_creepage(2100.0, 30.0, &law.params(AdhesionLevel::Wet))
            .expect("wet carries it");
        let j = judged(2100.0, wet);
        for i in 0..N_WHEELSETS {
            assert_eq!(
                j[i].verdict,
                Verdict::Pair(AdhesionLevel::Wet),
                "{i}: {j:?}"
            );
        }
        assert!(j[2].law_calibrated && !j[0].law_calibrated);
        // On the low curve at 3 kN, which wet rail would carry at a far smaller creepage:
        // the trailers say low; the motored axles may not.
        let low = patch
            .axle_creepage(3000.0, 30.0, &law.params(AdhesionLevel::Low))
            .expect("low carries it");
        let j = judged(3000.0, low);
        assert_eq!(j[0].verdict, Verdict::Level(AdhesionLevel::Low), "{j:?}");
        assert_eq!(j[2].verdict, Verdict::Unknown(Unknown::Ambiguous), "{j:?}");
        assert_eq!(j[3].verdict, Verdict::Unknown(Unknown::Ambiguous), "{j:?}");
    }

    #[test]
    fn uncalibrated_axles_learn_their_offset_while_braking_and_then_judge_dry_never_low() {
        // Trailer axles calibrated, motored ones not: their creepage comes 5e-3 off. Braking
        // on dry rail (polach2005) for 12 s teaches the offset; before it they are
        // `not_calibrated`.
        let law = CreepLaw::Polach2005;
        let mut e = LongitudinalEvidence::new(
            &VehicleParams::ward2011(),
            law,
            LongitudinalConfig::default(),
        );
        let uncalibrated = |mut s: LongitudinalSample| {
            for i in [2, 3] {
                s.axle_health[i] = AxleHealth::NOT_CALIBRATED;
                s.creepage[i] += 5e-3;
            }
            s
        };
        let mut t = 0.0;
        let mut last = None;
        let mut first = None;
        for _ in 0..12_000 {
            t += 1e-3;
            if let Some(j) = e.push(&uncalibrated(on_curve(law, AdhesionLevel::Dry, 8e-4, t))) {
                first.get_or_insert(j);
                last = Some(j);
            }
        }
        let (first, last) = (first.unwrap(), last.unwrap());
        assert_eq!(first[2].verdict, Verdict::Unknown(Unknown::NotCalibrated));
        assert_eq!(first[0].verdict, Verdict::Level(AdhesionLevel::Dry));
        let o = e.calibration().offset(2).expect("learnt");
        assert!((o.offset - 5e-3).abs() < 1e-6, "{o:?}");
        assert!(last[2].verdict == Verdict::Level(AdhesionLevel::Dry) && last[2].law_calibrated);
        assert!(!last[0].law_calibrated && !last[0].uncalibrated_excited);
        assert!(first[2].uncalibrated_excited && last[2].uncalibrated_excited);
        // Then traction (the creepage's sign flipped): wet rail reads wet, low rail, which
        // a calibrated axle reads low, reads `ambiguous`.
        for (level, want) in [
            (AdhesionLevel::Wet, Verdict::Level(AdhesionLevel::Wet)),
            (AdhesionLevel::Low, Verdict::Unknown(Unknown::Ambiguous)),
        ] {
            let mut judged = None;
            for _ in 0..400 {
                t += 1e-3;
                let mut s = on_curve(law, level, 1e-3, t);
                s.force = s.force.map(|f| -f);
                s.creepage = s.creepage.map(|x| -x);
                if let Some(j) = e.push(&uncalibrated(s)) {
                    judged = Some(j);
                }
            }
            let j = judged.unwrap();
            assert_eq!(j[2].verdict, want, "{level:?}: {j:?}");
            assert_eq!(j[3].verdict, want, "{level:?}: {j:?}");
            assert_eq!(j[0].verdict, Verdict::Level(level), "{level:?}: {j:?}");
        }
    }

    #[test]
    fn the_curving_creepages_lower_an_axles_force_evenly_in_d_and_in_the_creepage() {
        // Concavity: F(ξ̄ + d) + F(ξ̄ − d) ≤ 2 F(ξ̄), and a lateral creepage takes its share of
        // the adhesion; without either, the straight-track curve 2 F(ξ̄).
        let patch = ContactPatch::new(&VehicleParams::ward2011());
        for level in AdhesionLevel::ALL {
            let adh = CreepLaw::Polach2005.params(level);
            for mean in [2e-4, 1e-3, 4e-3] {
                let straight = 2.0 * patch.force(mean, 0.0, 30.0, &adh);
                let none = Curving {
                    differential: 0.0,
                    lateral: 0.0,
                    load_transfer: 0.0,
                };
                let f0 = none.axle_force(&patch, mean, 30.0, &adh);
                assert!(
                    (f0 - straight).abs() <= 1e-9 * straight,
                    "{f0} vs {straight}"
                );
                for (d, xi_y) in [(5e-4, 0.0), (2e-3, 0.0), (0.0, 1e-3), (1.5e-3, -8e-4)] {
                    let c = Curving {
                        differential: d,
                        lateral: xi_y,
                        load_transfer: 0.0,
                    };
                    let f = c.axle_force(&patch, mean, 30.0, &adh);
                    assert!(
                        f < straight,
                        "{level:?} ξ̄ {mean} d {d} ξ_y {xi_y}: {f} ≥ {straight}"
                    );
                    // Equal loads: even in d, odd in ξ̄.
                    for g in [
                        c.mirrored().axle_force(&patch, mean, 30.0, &adh),
                        -c.axle_force(&patch, -mean, 30.0, &adh),
                    ] {
                        assert!((g - f).abs() <= 1e-9 * f.abs(), "{g} vs {f}");
                    }
                    // A load transfer breaks the evenness in d (the loaded wheel carries
                    // more), not the symmetry of braking and traction.
                    let loaded = Curving {
                        load_transfer: 0.2 * patch.wheel_load,
                        ..c
                    };
                    let f = loaded.axle_force(&patch, mean, 30.0, &adh);
                    let g = -loaded.mirrored().axle_force(&patch, -mean, 30.0, &adh);
                    assert!((g - f).abs() <= 1e-9 * f.abs(), "{g} vs {f}");
                    if d != 0.0 {
                        let other = loaded.mirrored().axle_force(&patch, mean, 30.0, &adh);
                        assert!((other - f).abs() > 1e-3 * f.abs(), "{other} vs {f}");
                    }
                }
            }
        }
    }

    #[test]
    fn in_a_track_curve_observed_curving_creepages_tell_dry_from_wet_but_never_a_low_level() {
        // A braking point on the curve its level's law gives with the curving creepages of
        // a leading wheelset in a 1000 m curve (d = −1.8e-3, ξ_y = −8e-4; lab curve_gaps,
        // full-state set) and a load transfer: with them observed, dry reads dry and wet
        // wet; one-sided (unobserved) the wet point is so far below the straight-track
        // curves that dry, wet and low all fit (`unknown`, in_curve). A low point is
        // `unknown` (in_curve) either way, never low.
        let law = CreepLaw::Polach2005;
        let patch = ContactPatch::new(&VehicleParams::ward2011());
        let curving = Curving {
            differential: -1.8e-3,
            lateral: -8e-4,
            load_transfer: 2000.0,
        };
        let in_curve = |level, mean: f64, observed: bool| {
            move |t| {
                let mut s = on_curve(law, level, mean, t);
                s.curvature = 1.0 / 1000.0;
                // Braking: ξ̄ = −mean.
                let f = curving.axle_force(&patch, -mean, 30.0, &law.params(level));
                s.force = [f; N_WHEELSETS];
                s.curving = [observed.then_some(curving); N_WHEELSETS];
                s
            }
        };
        use AdhesionLevel::{Dry, Low, Wet};
        let cases = [
            (Dry, 1e-3, Verdict::Level(Dry), Verdict::Level(Dry)),
            (
                Wet,
                1e-3,
                Verdict::Level(Wet),
                Verdict::Unknown(Unknown::InCurve),
            ),
            (
                Low,
                5e-3,
                Verdict::Unknown(Unknown::InCurve),
                Verdict::Unknown(Unknown::InCurve),
            ),
        ];
        for (level, mean, observed, unobserved) in cases {
            let j = judge(law, in_curve(level, mean, true));
            assert!(
                j.iter().all(|j| j.verdict == observed),
                "{level:?} observed: {j:?}"
            );
            let j = judge(law, in_curve(level, mean, false));
            assert!(
                j.iter().all(|j| j.verdict == unobserved),
                "{level:?} unobserved: {j:?}"
            );
        }
        // On straight track the curving creepages are not used (the estimate's d there is
        // the filter's noise about zero).
        let j = judge(law, |t| LongitudinalSample {
            curving: [Some(curving); N_WHEELSETS],
            ..on_curve(law, Wet, 1e-3, t)
        });
        assert!(j.iter().all(|j| j.verdict == Verdict::Level(Wet)), "{j:?}");
    }

    #[test]
    fn the_curving_creepages_come_from_the_filters_states_only_where_the_set_measures_them() {
        // demo's 800 m curve with 80 mm cant: at 730 m every wheelset is on it (κ = 1/800
        // from 560 to 1060 m).
        let params = VehicleParams::ward2011();
        let route = Route::preset("demo").expect("a preset");
        let observer = CurvingObserver::new(&params);
        let mut e = ForceEstimate::EMPTY;
        e.speed = 25.0;
        for w in Wheelset::ALL {
            let b = w.body();
            e.states[b.state_y()] = -3e-3 - 1e-3 * w.index() as f64;
            e.states[b.state_psidot()] = 1e-3;
            e.creepage[w.index()] = 2e-4 * w.index() as f64;
        }
        let g = &params.geometry;
        let a_cd = route.at(730.0).cant_deficiency_acceleration(25.0);
        assert!((a_cd - 0.258).abs() < 1e-3, "{a_cd}");
        let transfer = vehicle_model::curving::load_transfer_per_acd(&params) * a_cd;
        let observed = observer.observe(&e, &route, 730.0);
        for w in Wheelset::ALL {
            let b = w.body();
            let want = g.half_contact_distance * (1e-3 / 25.0 + 1.0 / 800.0)
                + g.conicity * e.states[b.state_y()] / g.rolling_radius;
            let c = observed[w.index()].expect("measured");
            assert!(
                (c.differential - want).abs() < 1e-15,
                "{w:?}: {} vs {want}",
                c.differential
            );
            assert_eq!(c.lateral, e.creepage[w.index()]);
            assert!((c.load_transfer - transfer).abs() < 1e-9 * transfer);
        }
        e.health |= EstimateHealth::CREEPAGE_UNMEASURED.bits();
        assert_eq!(observer.observe(&e, &route, 730.0), [None; N_WHEELSETS]);
    }

    #[test]
    fn in_a_track_curve_a_point_excludes_only_the_wetter_levels() {
        // The curving creepage and the lateral creepage lower the force at a given mean
        // creepage (the point on or below its curve): a dry point still reads dry (too much
        // force for wet), a wet one dry or wet, a low one unknown (in a curve: dry, wet and
        // low fit); never a low level, even for a point below every curve.
        let law = CreepLaw::Polach2005;
        let in_curve = |level, lowered: f64| {
            move |t| {
                let mut s = on_curve(law, level, 1e-3, t);
                s.curvature = 1.0 / 1000.0;
                s.force = s.force.map(|f| f * lowered);
                s
            }
        };
        let cases = [
            (AdhesionLevel::Dry, 1.0, Verdict::Level(AdhesionLevel::Dry)),
            (AdhesionLevel::Wet, 1.0, Verdict::Pair(AdhesionLevel::Dry)),
            (AdhesionLevel::Low, 1.0, Verdict::Unknown(Unknown::InCurve)),
            // Half the low curve's force: below every curve at that creepage.
            (AdhesionLevel::Low, 0.5, Verdict::Unknown(Unknown::InCurve)),
        ];
        for (level, lowered, want) in cases {
            let j = judge(law, in_curve(level, lowered));
            assert!(j.iter().all(|j| j.verdict == want), "{level:?}: {j:?}");
            // Straight track tells them apart.
            let j = judge(law, |t| on_curve(law, level, 1e-3, t));
            if lowered == 1.0 {
                assert!(
                    j.iter().all(|j| j.verdict == Verdict::Level(level)),
                    "{j:?}"
                );
            }
        }
        // A curve sample does not calibrate a radius against the law; the same on straight
        // track does.
        for (curvature, learnt) in [(1.0 / 1000.0, false), (0.0, true)] {
            let mut e = LongitudinalEvidence::new(
                &VehicleParams::ward2011(),
                law,
                LongitudinalConfig::default(),
            );
            for k in 0..12_000 {
                let mut s = on_curve(law, AdhesionLevel::Dry, 1e-3, k as f64 * 1e-3);
                s.curvature = curvature;
                s.axle_health[2] = AxleHealth::NOT_CALIBRATED;
                e.push(&s);
            }
            assert_eq!(e.calibration().offset(2).is_some(), learnt, "{curvature}");
        }
    }

    #[test]
    fn where_the_physics_gives_no_answer_the_verdict_says_why() {
        type Change = fn(&mut LongitudinalSample);
        let law = CreepLaw::Polach2005;
        let base = |t| on_curve(law, AdhesionLevel::Dry, 1e-3, t);
        let cases: [(Unknown, Change); 5] = [
            (Unknown::NoExcitation, |s| s.force = [300.0; N_WHEELSETS]),
            (Unknown::NotCalibrated, |s| {
                s.creepage = [f64::NAN; N_WHEELSETS]
            }),
            (Unknown::InCurve, |s| s.curvature = f64::NAN),
            (Unknown::Slow, |s| s.speed = 3.0),
            (Unknown::Flagged, |s| s.health = EstimateHealth::OFF_ROUTE),
        ];
        for (why, change) in cases {
            let j = judge(law, |t| {
                let mut s = base(t);
                change(&mut s);
                s
            });
            assert!(
                j.iter().all(|j| j.verdict == Verdict::Unknown(why)),
                "{why:?}: {j:?}"
            );
            assert!(j[0].adhesion_in_use.is_nan() && j[0].samples == 0);
        }
        // A failed tachometer on one axle: that axle alone.
        let j = judge(law, |t| {
            let mut s = base(t);
            s.axle_health[2] = AxleHealth::TACHOMETER_FAILED;
            s
        });
        assert_eq!(j[2].verdict, Verdict::Unknown(Unknown::Flagged));
        assert!(j[0].verdict == Verdict::Level(AdhesionLevel::Dry), "{j:?}");
        // Noise alone, the point 1 σ off every curve at a small force: more than two levels
        // hold, or a pair; never a single wrong level.
        let j = judge(CreepLaw::Table1, |t| {
            let mut s = on_curve(CreepLaw::Table1, AdhesionLevel::Dry, 1e-4, t);
            s.force_sd = [2000.0; N_WHEELSETS];
            s.creepage_sd = [5e-4; N_WHEELSETS];
            s.force = s.force.map(|f| f.copysign(-1.0).min(-1000.0));
            s
        });
        assert!(
            j.iter().all(|j| matches!(
                j.verdict,
                Verdict::Unknown(Unknown::Ambiguous) | Verdict::Pair(_)
            )),
            "{j:?}"
        );
    }

    #[test]
    fn the_curvature_under_the_vehicle_is_the_largest_within_its_span() {
        let route = Route::preset("demo").unwrap();
        // demo: tangent to 400 m, the transition to 480 m, the 800 m curve to 980 m.
        assert_eq!(curvature_under(&route, 100.0, 15.0), 0.0);
        assert!((curvature_under(&route, 700.0, 15.0) - 1.0 / 800.0).abs() < 1e-9);
        // 10 m before the transition, the front of a 15 m half-span is already in it.
        let k = curvature_under(&route, 390.0, 15.0);
        assert!(k > 0.0 && k < 1.0 / 800.0, "{k}");
    }
}
