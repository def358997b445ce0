//! The radius of an axle that never rolls free, learnt against the creep law while it brakes
//! (issue #22, dry against wet).
//!
//! Under the tracking driver the motored axles always carry torque, so the estimator cannot
//! learn their radius from free rolling, and their creepage comes at the nominal radius
//! ([`shm_types::AxleHealth::NOT_CALIBRATED`]): ξ_a = Ω r0 / v − 1 ≈ ξ̄_x + δ, with
//! δ = r0 / q_w − 1 the same all run (up to ±1.5 %, against a braking creepage of 7e-4).
//!
//! But every axle brakes at once, on the same rail a bogie's spacing apart, and the trailer
//! axles, whose radius is known, judge the rail's level while they brake. Where they hold one
//! level (dry, wet, or `dry_or_wet` where the law gives the two one slope) at a confidence of
//! at least [`LawCalibrationConfig::min_confidence`] for [`LawCalibrationConfig::hold_windows`]
//! windows in a row (1 s: the rear bogie has reached where the front one judged), the law at
//! that level gives the braking axle's true creepage from its force, and each such window
//! gives δ_w = mean ξ_a + ξ_L(mean |F_x|). δ̂ is their mean. Its σ is the windows' scatter
//! over √n beside the force's σ read as a creepage, σ_F / (dF/dξ), which holds the torque
//! gains' error and so is common to every window, not averaged down.
//!
//! Measured with perfect estimates (`cargo run --release -p lab --bin cross_axle`): the law at
//! the true level gives a motored axle's braking creepage within 3e-6 (dry) and 1.3e-5 (wet,
//! `polach2005`). With the estimator's (`cross_axle_calibration`, `line` seeds 2–4) δ̂ ends
//! within 6.3e-5 of the truth on dry rail and 2.3e-4 on wet under `polach2005`, where the
//! slope is 0.29 of dry's and the motored pair's split of force the least known; within 1.6 σ
//! everywhere.
//!
//! An offset carried from the vehicle's earlier run is dropped when today's braking
//! contradicts it, when the calibrated axles' wheels are not the file's, or when its bogie
//! partner's creepage parts from it before any braking: one wheelset changed or turned alone
//! ([`CarriedRejection`]).
//!
//! Pure and deterministic; no allocation.

use shm_types::{AxleHealth, N_BOGIES};
use vehicle_model::body::N_WHEELSETS;
use vehicle_model::{AdhesionLevel, ContactPatch, CreepLaw, PolachParams, VehicleParams};

use crate::longitudinal::{AxleJudgement, Verdict};

/// Settings of the calibration against the law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LawCalibrationConfig {
    /// Windows in a row the calibrated axles must have held the level.
    pub hold_windows: u32,
    /// Lowest confidence of each calibrated axle's verdict.
    pub min_confidence: f64,
    /// Windows of braking at a held level before the offset is used.
    pub min_windows: u32,
    /// σ added to an offset carried from an earlier run, for the wheel's wear in between
    /// (a creepage offset is the radius's relative error).
    pub carried_drift_sd: f64,
    /// Windows after which today's mean is checked against a carried offset.
    pub carried_check_windows: u32,
    /// A carried offset further than this many σ (today's and its own, combined) from
    /// today's mean is dropped: the wheel was turned or changed since.
    pub carried_reject_sd: f64,
    /// Every carried offset is dropped when a calibrated axle's radius ratio on the wire
    /// differs from the one the offsets were learnt beside by more than this: the vehicle's
    /// wheels are not those of the file.
    pub wheels_tolerance: f64,
    /// The same for a radius the estimator has but not yet calibrated (its first seconds).
    pub uncalibrated_wheels_tolerance: f64,
    /// A bogie's two axles on straight track, braking or driving alike, where one's creepage
    /// comes with a carried offset: a window's mean creepages differing by more than this
    /// plus [`LawCalibrationConfig::partner_relative_tolerance`] of the smaller |creepage|
    /// contradict the carried offset(s). One wheelset changed alone since the file was
    /// written shows so before its first braking at a held level.
    pub partner_tolerance: f64,
    /// The part of the smaller mean |creepage| added to the tolerance: near saturation the
    /// two axles' creepages part with the torque gains' unlearnt split.
    pub partner_relative_tolerance: f64,
    /// Windows in a row beyond the tolerance before the bogie's carried offsets are dropped.
    pub partner_windows: u32,
    /// Largest smaller |creepage| of the two for a window to be compared: one axle on the
    /// creep curve's slope (2e-3 under `polach2005`: 17.5 kN per axle on dry rail, F/ξ 0.83
    /// of the initial slope; 5.7 kN on wet, 0.94).
    pub partner_max_smaller_creepage: f64,
    /// Largest |creepage| of either: no wheel sliding.
    pub partner_max_creepage: f64,
}

impl Default for LawCalibrationConfig {
    /// 5 windows (1 s), 0.9, 50 windows (10 s of braking). Set before any run was scored
    /// (the lab's `cross_axle_calibration` ran them as they are). A carried offset: σ 2e-5 of
    /// wear added (a tread wearing 1 mm of diameter in 50 000 km loses 2.2e-5 of its radius
    /// in 1000 km, a day's running), checked from the 5th window, dropped beyond 4 σ (a
    /// wheel turned on the lathe moves by 1e-3 or more); the wheels' radius ratios to within
    /// 2e-4 once calibrated (σ at most 2.5e-5, the first tier's bias a few 1e-5), 2e-3 before
    /// (after 1 s of free rolling at 5 m/s the radar's noise leaves σ 3.2e-4; reprofiling
    /// takes 2–10 mm off a wheel's diameter, 2e-3 to 1e-2 of its radius: an assumed figure).
    /// A bogie's two axles' mean creepages to within 5e-4 plus a quarter of the smaller one,
    /// 10 windows (2 s) in a row: healthy axles part by about 1e-4 (each one's spin error and
    /// carried offset's σ, 4–5e-5; the speed's error is common and cancels), a turned wheel
    /// by 1e-3 or more; the relative part for the gains' split, up to 6 % of the force;
    /// compared only where the smaller |creepage| is within 2e-3 and neither beyond 5e-3
    /// (wheel-slide protection's cycles reach 1e-2 to 1e-1, and part the two axles by as
    /// much: seen on `line`'s low patches, where a first version without these bounds fired;
    /// 2e-3, not the 1e-3 of session 35, so that the first acceleration out of a station,
    /// where a sound axle runs at 1.3–1.6e-3 on dry rail, is compared: session 36).
    fn default() -> Self {
        LawCalibrationConfig {
            hold_windows: 5,
            min_confidence: 0.9,
            min_windows: 50,
            carried_drift_sd: 2e-5,
            carried_check_windows: 5,
            carried_reject_sd: 4.0,
            wheels_tolerance: 2e-4,
            uncalibrated_wheels_tolerance: 2e-3,
            partner_tolerance: 5e-4,
            partner_relative_tolerance: 0.25,
            partner_windows: 10,
            partner_max_smaller_creepage: 2e-3,
            partner_max_creepage: 5e-3,
        }
    }
}

/// Why a carried offset was dropped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CarriedRejection {
    /// Today's braking at a held level learnt an offset that contradicts it
    /// ([`LawCalibrationConfig::carried_reject_sd`]).
    Braking,
    /// A calibrated axle's radius ratio is not the file's: other wheels, or another
    /// vehicle's file ([`LawCalibrationConfig::wheels_tolerance`]).
    Wheels,
    /// Its bogie's two axles' creepages parted ([`LawCalibrationConfig::partner_tolerance`]):
    /// one of them was changed or turned alone.
    Partner,
}

impl CarriedRejection {
    /// What it says, for a log line.
    pub const fn describe(self) -> &'static str {
        match self {
            CarriedRejection::Braking => "contradicted this run's braking",
            CarriedRejection::Wheels => "was learnt on other wheels",
            CarriedRejection::Partner => "disagreed with its bogie partner's",
        }
    }
}

/// An uncalibrated axle's learnt offset: its creepage is ξ_a − `offset`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CreepageOffset {
    /// δ̂ = r0 / q_w − 1 (dimensionless).
    pub offset: f64,
    /// Its σ.
    pub sd: f64,
    /// Windows it was learnt from (today's, 0 for a carried offset not yet bettered).
    pub windows: u32,
    /// Carried from an earlier run ([`LawCalibration::carry`]), not learnt in this one.
    pub carried: bool,
}

/// `RF −1.234e-3 (σ 4.1e-5, 312 windows), RR …`, or `none` when no axle was learnt: the
/// axles' offsets for a summary line.
pub fn describe(offsets: &[Option<CreepageOffset>; N_WHEELSETS]) -> String {
    let learnt: Vec<String> = vehicle_model::Wheelset::ALL
        .iter()
        .zip(offsets)
        .filter_map(|(w, o)| {
            o.map(|o| {
                let from = if o.carried {
                    "carried".to_string()
                } else {
                    format!("{} windows", o.windows)
                };
                format!("{} {:+.3e} (σ {:.1e}, {from})", w.name(), o.offset, o.sd)
            })
        })
        .collect();
    if learnt.is_empty() {
        "none".into()
    } else {
        learnt.join(", ")
    }
}

/// One axle's braking samples in the current window.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Gathered {
    creepage: f64,
    force: f64,
    /// The smallest σ of the force among the samples: the steady part (the gain's), which
    /// every window shares, without the estimator's transient lag after a torque step,
    /// which is not shared and averages out over the windows.
    force_sd: f64,
    speed: f64,
    samples: u32,
}

/// One bogie's two axles' creepages in the current window, summed over the samples where
/// both are used and one comes with a carried offset.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Partners {
    creepage: [f64; 2],
    samples: u32,
}

/// One axle's window offsets so far.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Offsets {
    windows: u32,
    sum: f64,
    sum_squares: f64,
    /// Σ σ_F / (dF/dξ) over the windows.
    sum_force_part: f64,
}

/// The calibration of every axle whose radius the estimator has not calibrated.
#[derive(Clone, Debug)]
pub struct LawCalibration {
    config: LawCalibrationConfig,
    patch: ContactPatch,
    levels: [PolachParams; 4],
    /// Dry and wet share the initial slope under the law (`table1`): `dry_or_wet` is a level.
    pair_is_one_curve: bool,
    gathered: [Gathered; N_WHEELSETS],
    partners: [Partners; N_BOGIES],
    /// Each bogie's windows in a row whose axles' creepages parted beyond the tolerance.
    partners_apart: [u32; N_BOGIES],
    offsets: [Offsets; N_WHEELSETS],
    /// The level the calibrated axles held, and for how many windows.
    held: Option<(AdhesionLevel, u32)>,
    /// Offsets carried from an earlier run, until today's windows contradict them.
    carried: [Option<CreepageOffset>; N_WHEELSETS],
    /// Carried offsets dropped, and why.
    carried_rejected: [Option<CarriedRejection>; N_WHEELSETS],
    /// The calibrated axles' radius ratios the carried offsets were learnt beside (NaN: none).
    carried_wheels: [f64; N_WHEELSETS],
    /// The calibrated axles' radius ratios last seen on the wire (NaN: none yet).
    wheels: [f64; N_WHEELSETS],
    /// Whether the wire has shown one of `carried_wheels` as this run's (not the estimator's
    /// own carried radius) within the tolerance: until then a carried offset is kept but not
    /// used.
    wheels_confirmed: bool,
}

impl LawCalibration {
    /// For the vehicle `params` under `law`.
    pub fn new(params: &VehicleParams, law: CreepLaw, config: LawCalibrationConfig) -> Self {
        let patch = ContactPatch::new(params);
        let levels = AdhesionLevel::ALL.map(|l| law.params(l));
        let slope = |l: AdhesionLevel| patch.initial_slope(&levels[l as usize]).0;
        let (dry, wet) = (slope(AdhesionLevel::Dry), slope(AdhesionLevel::Wet));
        LawCalibration {
            config,
            patch,
            levels,
            pair_is_one_curve: (dry - wet).abs() <= 1e-3 * dry,
            gathered: [Gathered::default(); N_WHEELSETS],
            partners: [Partners::default(); N_BOGIES],
            partners_apart: [0; N_BOGIES],
            offsets: [Offsets::default(); N_WHEELSETS],
            held: None,
            carried: [None; N_WHEELSETS],
            carried_rejected: [None; N_WHEELSETS],
            carried_wheels: [f64::NAN; N_WHEELSETS],
            wheels: [f64::NAN; N_WHEELSETS],
            wheels_confirmed: false,
        }
    }

    /// The radius ratios r_w (1 + k) / r0 of the axles the estimator had calibrated when the
    /// carried offsets were learnt ([`LawCalibration::wheels`] at the end of that run; NaN for
    /// the others). Once an axle's ratio on the wire differs from it by more than
    /// [`LawCalibrationConfig::wheels_tolerance`] (or, before the estimator has calibrated it,
    /// [`LawCalibrationConfig::uncalibrated_wheels_tolerance`]), the carried offsets are for
    /// other wheels (a wheelset changed or turned, another vehicle's file) and all are
    /// dropped. Until one of these axles' ratios has been seen on the wire as this run's
    /// (not flagged [`AxleHealth::RADIUS_CARRIED`]) and within the tolerance, the carried
    /// offsets are kept but not used: an estimator started from the same wrong file shows its
    /// carried ratio, which agrees with them.
    pub fn carry_wheels(&mut self, radius_ratio: &[f64; N_WHEELSETS]) {
        self.carried_wheels = *radius_ratio;
        self.wheels_confirmed = false;
    }

    /// The calibrated axles' radius ratios last seen as this run's, or else those the carried
    /// offsets were learnt beside (NaN where neither): what the offsets were learnt beside,
    /// for the calibration file.
    pub fn wheels(&self) -> [f64; N_WHEELSETS] {
        std::array::from_fn(|i| {
            if self.wheels[i].is_finite() {
                self.wheels[i]
            } else {
                self.carried_wheels[i]
            }
        })
    }

    /// Whether the carried offsets may be used: the wheels they were learnt beside have been
    /// seen again today, or none were recorded (nothing to compare).
    fn carried_usable(&self) -> bool {
        self.wheels_confirmed || self.carried_wheels.iter().all(|r| r.is_nan())
    }

    /// One estimate's radius ratios (NaN where the estimator has none), which of them are
    /// calibrated, and which are the estimator's carried ones not yet checked today (skipped:
    /// they say what its file says).
    pub fn observe_wheels(
        &mut self,
        radius_ratio: &[f64; N_WHEELSETS],
        calibrated: &[bool; N_WHEELSETS],
        carried: &[bool; N_WHEELSETS],
    ) {
        for (i, (&r, &calibrated)) in radius_ratio.iter().zip(calibrated).enumerate() {
            if !r.is_finite() || carried[i] {
                continue;
            }
            let tolerance = if calibrated {
                self.wheels[i] = r;
                self.config.wheels_tolerance
            } else {
                self.config.uncalibrated_wheels_tolerance
            };
            if (r - self.carried_wheels[i]).abs() > tolerance {
                for (carried, rejected) in self.carried.iter_mut().zip(&mut self.carried_rejected) {
                    if carried.take().is_some() {
                        *rejected = Some(CarriedRejection::Wheels);
                    }
                }
                self.carried_wheels = [f64::NAN; N_WHEELSETS];
            } else if self.carried_wheels[i].is_finite() {
                self.wheels_confirmed = true;
            }
        }
    }

    /// Start axle `i` from an offset learnt in an earlier run (`offset` and `sd`, as
    /// [`LawCalibration::offset`] gave them then), its σ widened by
    /// [`LawCalibrationConfig::carried_drift_sd`] for the wear since. It is used at once, and
    /// until today's windows give a smaller σ; from
    /// [`LawCalibrationConfig::carried_check_windows`] windows on, a carried offset that today's
    /// mean contradicts is dropped ([`LawCalibration::carried_rejected`]). Ignored unless both
    /// are finite and σ > 0.
    pub fn carry(&mut self, i: usize, offset: f64, sd: f64) {
        if !(offset.is_finite() && sd.is_finite() && sd > 0.0) {
            return;
        }
        self.carried[i] = Some(CreepageOffset {
            offset,
            sd: sd.hypot(self.config.carried_drift_sd),
            windows: 0,
            carried: true,
        });
        self.carried_rejected[i] = None;
    }

    /// Whether axle `i`'s carried offset was dropped, and why.
    pub fn carried_rejected(&self, i: usize) -> Option<CarriedRejection> {
        self.carried_rejected[i]
    }

    /// Axle `i`'s offset: today's once learnt from enough windows, or the carried one while
    /// its σ is the smaller. What is kept for the next run; [`LawCalibration::offset_in_use`]
    /// is what judges.
    pub fn offset(&self, i: usize) -> Option<CreepageOffset> {
        self.best(i, self.carried[i])
    }

    /// [`LawCalibration::offset`] without a carried offset whose wheels have not yet been
    /// confirmed ([`LawCalibration::carry_wheels`]): the offset the axle's creepage is taken
    /// at.
    pub fn offset_in_use(&self, i: usize) -> Option<CreepageOffset> {
        self.best(i, self.carried[i].filter(|_| self.carried_usable()))
    }

    /// Today's offset or `carried`, the one with the smaller σ.
    fn best(&self, i: usize, carried: Option<CreepageOffset>) -> Option<CreepageOffset> {
        let today = self
            .today(i)
            .filter(|o| o.windows >= self.config.min_windows.max(1));
        match (today, carried) {
            (Some(t), Some(c)) if c.sd < t.sd => Some(c),
            (t, c) => t.or(c),
        }
    }

    /// Axle `i`'s mean window offset so far, with its σ (`None` before a window).
    fn today(&self, i: usize) -> Option<CreepageOffset> {
        let o = &self.offsets[i];
        if o.windows == 0 {
            return None;
        }
        let n = f64::from(o.windows);
        let mean = o.sum / n;
        let scatter = ((o.sum_squares / n - mean * mean).max(0.0) / n).sqrt();
        Some(CreepageOffset {
            offset: mean,
            sd: scatter.hypot(o.sum_force_part / n),
            windows: o.windows,
            carried: false,
        })
    }

    /// A usable braking sample of uncalibrated axle `i`: its creepage at the nominal radius,
    /// F_x (N, negative), σ_F (N) and the speed (m/s).
    pub fn add(&mut self, i: usize, creepage: f64, force: f64, force_sd: f64, speed: f64) {
        let g = &mut self.gathered[i];
        g.creepage += creepage;
        g.force += force.abs();
        g.force_sd = if g.samples == 0 {
            force_sd
        } else {
            g.force_sd.min(force_sd)
        };
        g.speed += speed;
        g.samples += 1;
    }

    /// One sample of bogie `b`'s two axles (leading, trailing), both used on straight
    /// track and braking or driving alike, one of them with a carried offset: their
    /// creepages as judged (after the offsets).
    pub fn add_partners(&mut self, b: usize, creepage: [f64; 2]) {
        let p = &mut self.partners[b];
        p.creepage[0] += creepage[0];
        p.creepage[1] += creepage[1];
        p.samples += 1;
    }

    /// Bogie `b`'s window of partner samples: when its axles have parted beyond the
    /// tolerance for [`LawCalibrationConfig::partner_windows`] windows in a row, the carried
    /// offsets of its axles are dropped.
    fn check_partners(&mut self, b: usize, partners: Partners, min_samples: u32) {
        if partners.samples < min_samples.max(1) {
            return;
        }
        let m = f64::from(partners.samples);
        let [a, c] = partners.creepage.map(|x| x / m);
        let (smaller, larger) = (a.abs().min(c.abs()), a.abs().max(c.abs()));
        let tolerance =
            self.config.partner_tolerance + self.config.partner_relative_tolerance * smaller;
        // Compared only where one axle is on the creep curve's slope and neither slides: a
        // wheel-slide protection cycle parts the two by 1e-3 to 1e-1 as they slip in turn.
        let comparable = smaller <= self.config.partner_max_smaller_creepage
            && larger <= self.config.partner_max_creepage;
        if !comparable || (a - c).abs() <= tolerance {
            self.partners_apart[b] = 0;
            return;
        }
        self.partners_apart[b] += 1;
        if self.partners_apart[b] < self.config.partner_windows.max(1) {
            return;
        }
        for w in vehicle_model::Wheelset::BY_BOGIE[b] {
            let i = w.index();
            if self.carried[i].take().is_some() {
                self.carried_rejected[i] = Some(CarriedRejection::Partner);
            }
        }
    }

    /// The end of a window: the axles' verdicts and health (an axle flagged
    /// `NOT_CALIBRATED` is no reference); each uncalibrated axle with at least `min_samples`
    /// braking samples learns from the window when the calibrated ones held one level long
    /// enough.
    pub fn close_window(
        &mut self,
        verdicts: &[AxleJudgement; N_WHEELSETS],
        health: &[AxleHealth; N_WHEELSETS],
        min_samples: u32,
    ) {
        let partners = std::mem::take(&mut self.partners);
        for (b, p) in partners.into_iter().enumerate() {
            self.check_partners(b, p, min_samples);
        }
        let reference = self.reference(verdicts, health);
        self.held = match (reference, self.held) {
            (Some(l), Some((h, n))) if l == h => Some((l, n.saturating_add(1))),
            (Some(l), _) => Some((l, 1)),
            (None, _) => None,
        };
        let gathered = std::mem::take(&mut self.gathered);
        let Some((level, n)) = self.held else {
            return;
        };
        if n < self.config.hold_windows.max(1) {
            return;
        }
        let adhesion = self.levels[level as usize];
        for (i, g) in gathered.iter().enumerate() {
            if g.samples < min_samples.max(1) {
                continue;
            }
            let m = f64::from(g.samples);
            let (force, speed) = (g.force / m, g.speed / m);
            let Some(xi) = self.patch.axle_creepage(force, speed, &adhesion) else {
                continue;
            };
            // dF/dξ at the point, both wheels (closed form): the force's σ as a creepage.
            let slope = 2.0
                * self
                    .patch
                    .along(1.0, 0.0)
                    .force_and_derivatives(xi, speed, &adhesion)[1];
            let d = g.creepage / m + xi;
            let o = &mut self.offsets[i];
            o.windows += 1;
            o.sum += d;
            o.sum_squares += d * d;
            o.sum_force_part += g.force_sd / slope;
            self.check_carried(i);
        }
    }

    /// Drop axle `i`'s carried offset if today's windows, enough of them, contradict it.
    fn check_carried(&mut self, i: usize) {
        let (Some(c), Some(t)) = (self.carried[i], self.today(i)) else {
            return;
        };
        if t.windows >= self.config.carried_check_windows.max(1)
            && (t.offset - c.offset).abs() > self.config.carried_reject_sd * t.sd.hypot(c.sd)
        {
            self.carried[i] = None;
            self.carried_rejected[i] = Some(CarriedRejection::Braking);
        }
    }

    /// The level every calibrated axle holds at the confidence, if they agree (at least one).
    fn reference(
        &self,
        verdicts: &[AxleJudgement; N_WHEELSETS],
        health: &[AxleHealth; N_WHEELSETS],
    ) -> Option<AdhesionLevel> {
        let mut level = None;
        for (j, h) in verdicts.iter().zip(health) {
            if h.contains(AxleHealth::NOT_CALIBRATED) {
                continue;
            }
            let l = match j.verdict {
                Verdict::Level(l @ (AdhesionLevel::Dry | AdhesionLevel::Wet)) => l,
                Verdict::Pair(AdhesionLevel::Dry) if self.pair_is_one_curve => AdhesionLevel::Dry,
                _ => return None,
            };
            // A NaN confidence is no confidence.
            let confident = j.confidence >= self.config.min_confidence;
            if !confident || level.is_some_and(|m| m != l) {
                return None;
            }
            level = Some(l);
        }
        level
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn judged(verdict: Verdict, confidence: f64) -> AxleJudgement {
        AxleJudgement {
            verdict,
            adhesion_in_use: 0.05,
            samples: 200,
            confidence,
            law_calibrated: false,
            uncalibrated_excited: false,
            bogie_pair: false,
        }
    }

    /// Windows in which the trailer axles (calibrated) judge `verdict` and the motored ones
    /// (not) brake on `truth`'s curve at `force`, their creepage read at a radius off by
    /// `offset`.
    fn run(
        law: CreepLaw,
        verdict: Verdict,
        truth: AdhesionLevel,
        offset: f64,
        windows: u32,
    ) -> LawCalibration {
        let params = VehicleParams::ward2011();
        let mut c = LawCalibration::new(&params, law, LawCalibrationConfig::default());
        brake(&mut c, law, verdict, truth, offset, windows);
        c
    }

    /// [`run`]'s windows into `c`.
    fn brake(
        c: &mut LawCalibration,
        law: CreepLaw,
        verdict: Verdict,
        truth: AdhesionLevel,
        offset: f64,
        windows: u32,
    ) {
        let patch = ContactPatch::new(&VehicleParams::ward2011());
        let health = [
            AxleHealth::empty(),
            AxleHealth::empty(),
            AxleHealth::NOT_CALIBRATED,
            AxleHealth::NOT_CALIBRATED,
        ];
        let adhesion = law.params(truth);
        for k in 0..windows {
            // Braking at 6–10 kN: the creepage of that force on the truth's curve.
            let force = 6000.0 + 4000.0 * f64::from(k % 5) / 4.0;
            let xi = patch.axle_creepage(force, 25.0, &adhesion).unwrap();
            assert!((2.0 * patch.force(xi, 0.0, 25.0, &adhesion) / force - 1.0).abs() < 1e-9);
            for _ in 0..200 {
                for i in [2, 3] {
                    c.add(i, -xi + offset, -force, 100.0, 25.0);
                }
            }
            c.close_window(&[judged(verdict, 0.95); N_WHEELSETS], &health, 100);
        }
    }

    #[test]
    fn the_offset_is_learnt_where_the_calibrated_axles_hold_a_level_and_only_after_enough_windows()
    {
        for (law, verdict, truth) in [
            (
                CreepLaw::Polach2005,
                Verdict::Level(AdhesionLevel::Wet),
                AdhesionLevel::Wet,
            ),
            (
                CreepLaw::Table1,
                Verdict::Pair(AdhesionLevel::Dry),
                AdhesionLevel::Dry,
            ),
        ] {
            // The fifth window of the level is the first learnt; 50 are needed: none after
            // 53 windows, learnt after 54.
            let c = run(law, verdict, truth, 4e-3, 53);
            assert!(c.offset(2).is_none() && c.offset(0).is_none());
            let c = run(law, verdict, truth, 4e-3, 54);
            let o = c.offset(3).expect("learnt");
            assert_eq!(o.windows, 50);
            assert!((o.offset - 4e-3).abs() < 1e-6, "{law:?}: {o:?}");
            // σ: no scatter, the force's 100 N over the local slope, some 1e7 N on dry rail,
            // 2e6 on polach2005's wet rail at these forces.
            assert!(o.sd > 5e-6 && o.sd < 1e-4, "{o:?}");
            assert!(c.offset(0).is_none(), "calibrated axles learn nothing");
            let offsets = std::array::from_fn(|i| c.offset(i));
            let line = describe(&offsets);
            assert!(
                line.starts_with("RF +4.000e-3 (σ ") && line.contains(", RR +4.000e-3"),
                "{line}"
            );
            assert_eq!(describe(&[None; N_WHEELSETS]), "none");
        }
    }

    /// [`brake`] with the trailer axles holding wet on `polach2005`'s wet rail.
    fn brake_on_wet(c: &mut LawCalibration, offset: f64, windows: u32) {
        let wet = AdhesionLevel::Wet;
        brake(
            c,
            CreepLaw::Polach2005,
            Verdict::Level(wet),
            wet,
            offset,
            windows,
        );
    }

    #[test]
    fn a_carried_offset_is_used_at_once_kept_while_consistent_and_dropped_when_contradicted() {
        let params = VehicleParams::ward2011();
        let config = LawCalibrationConfig::default();
        let mut c = LawCalibration::new(&params, CreepLaw::Polach2005, config);
        // Invalid ones are ignored.
        c.carry(2, f64::NAN, 1e-5);
        c.carry(2, 1e-3, 0.0);
        assert!(c.offset(2).is_none());
        c.carry(2, 4e-3, 3e-5);
        c.carry(3, 4e-3 + 2e-3, 3e-5);
        let carried = c.offset(2).expect("carried: used before any window");
        assert!(carried.carried && carried.windows == 0 && carried.offset == 4e-3);
        // σ widened by the wear since.
        assert!((carried.sd - 3e-5f64.hypot(config.carried_drift_sd)).abs() < 1e-15);
        assert!(c.offset(0).is_none(), "nothing carried, nothing learnt");
        // Both axles truly off by 4e-3; RR's carried offset is 2e-3 away (a turned wheel).
        // The level's first learnt window is its 5th (`hold_windows`).
        brake_on_wet(
            &mut c,
            4e-3,
            config.hold_windows - 1 + config.carried_check_windows - 1,
        );
        assert!(
            c.offset(3).is_some_and(|o| o.carried),
            "not checked before 5 windows"
        );
        brake_on_wet(&mut c, 4e-3, 1);
        assert!(
            c.carried_rejected(3) == Some(CarriedRejection::Braking)
                && c.carried_rejected(2).is_none()
        );
        assert!(c.offset(3).is_none(), "dropped, and 5 windows are not 50");
        let kept = c.offset(2).unwrap();
        assert!(
            kept.carried,
            "consistent, and today's σ is no smaller yet: {kept:?}"
        );
        brake_on_wet(&mut c, 4e-3, 100);
        let rr = c.offset(3).unwrap();
        assert!(!rr.carried && (rr.offset - 4e-3).abs() < 1e-6, "{rr:?}");
        // RF: the carried σ (3.6e-5) against today's, the force's 100 N over wet's slope.
        let rf = c.offset(2).unwrap();
        let today = c.today(2).unwrap();
        assert_eq!(rf.carried, carried.sd < today.sd, "{rf:?} {today:?}");
    }

    #[test]
    fn a_wheelset_changed_alone_is_caught_by_its_bogie_partner_before_any_braking() {
        let params = VehicleParams::ward2011();
        let config = LawCalibrationConfig::default();
        let health = [
            AxleHealth::empty(),
            AxleHealth::empty(),
            AxleHealth::NOT_CALIBRATED,
            AxleHealth::NOT_CALIBRATED,
        ];
        let verdicts = [judged(
            Verdict::Unknown(crate::longitudinal::Unknown::Ambiguous),
            0.5,
        ); 4];
        // Windows of driving: RF's and RR's creepages as judged (after the carried offsets),
        // 200 samples each.
        let drive = |c: &mut LawCalibration, rf: f64, rr: f64, carried: bool, windows: u32| {
            for _ in 0..windows {
                // The evidence adds a sample only where one axle has a carried offset.
                for _ in 0..200 {
                    if carried {
                        c.add_partners(1, [rf, rr]);
                    }
                }
                c.close_window(&verdicts, &health, 100);
            }
        };
        let carried = || {
            let mut c = LawCalibration::new(&params, CreepLaw::Polach2005, config);
            c.carry(2, 4e-3, 3e-5);
            c.carry(3, -1e-3, 3e-5);
            c
        };
        // Healthy: 1e-4 apart at the cruise, or 7e-4 apart at 0.9–1.6e-3 (within 5e-4 +
        // 0.25 × 9e-4): kept, however long.
        let mut c = carried();
        drive(&mut c, 1.5e-4, 0.5e-4, true, 100);
        drive(&mut c, 1.6e-3, 0.9e-3, true, 100);
        assert!(c.offset_in_use(2).is_some() && c.offset_in_use(3).is_some());
        // RF's wheel turned since the file (its carried offset now 1e-3 off): dropped after
        // 10 windows in a row, both axles' carried offsets, since either may be the one.
        let mut c = carried();
        drive(&mut c, 1.1e-3, 1e-4, true, config.partner_windows - 1);
        assert!(c.offset_in_use(2).is_some() && c.carried_rejected(2).is_none());
        drive(&mut c, 1.1e-3, 1e-4, true, 1);
        assert!(c.offset(2).is_none() && c.offset(3).is_none());
        assert_eq!(c.carried_rejected(2), Some(CarriedRejection::Partner));
        assert!(c.carried_rejected(3) == Some(CarriedRejection::Partner));
        // A window within the tolerance starts the count again (a patch's edge passing
        // between the axles parts them for a window or two).
        let mut c = carried();
        drive(&mut c, 1.1e-3, 1e-4, true, config.partner_windows - 1);
        drive(&mut c, 1e-4, 1e-4, true, 1);
        drive(&mut c, 1.1e-3, 1e-4, true, config.partner_windows - 1);
        assert!(c.offset_in_use(2).is_some());
        // Caught in a hard acceleration too, while the sound axle is still on the slope
        // (1.5e-3 against 3.5e-3: the first seconds out of a station on dry rail).
        let mut c = carried();
        drive(&mut c, 3.5e-3, 1.5e-3, true, config.partner_windows);
        assert_eq!(c.carried_rejected(2), Some(CarriedRejection::Partner));
        // Nor while a wheel slides (wheel-slide protection on a low patch): 2e-2 against
        // 3e-3, or both beyond 2e-3, however long.
        let mut c = carried();
        drive(&mut c, -2e-2, -3e-3, true, 100);
        drive(&mut c, -4.5e-3, -2.2e-3, true, 100);
        assert!(c.offset_in_use(2).is_some() && c.carried_rejected(2).is_none());
        // Samples where neither creepage came with a carried offset are not counted.
        let mut c = carried();
        drive(&mut c, 1.1e-3, 1e-4, false, 100);
        assert!(c.offset_in_use(2).is_some() && c.carried_rejected(2).is_none());
    }

    #[test]
    fn carried_offsets_are_all_dropped_on_other_wheels() {
        let params = VehicleParams::ward2011();
        let config = LawCalibrationConfig::default();
        let carried = |wheels: [f64; N_WHEELSETS]| {
            let mut c = LawCalibration::new(&params, CreepLaw::Polach2005, config);
            c.carry(2, 4e-3, 3e-5);
            c.carry(3, -1e-3, 3e-5);
            c.carry_wheels(&wheels);
            c
        };
        let nan = f64::NAN;
        let learnt_beside = [0.992_178, 1.005_412, nan, nan];
        let (calibrated, first_seconds) = ([true, true, false, false], [false; N_WHEELSETS]);
        let (todays, estimators_file) = ([false; N_WHEELSETS], [true, true, false, false]);
        // Kept but not used until today's wheels are seen: the estimator's own carried
        // radius (from the same file, maybe another vehicle's) confirms nothing, whatever it is.
        let mut c = carried(learnt_beside);
        c.observe_wheels(&[nan; N_WHEELSETS], &first_seconds, &todays);
        c.observe_wheels(&learnt_beside, &calibrated, &estimators_file);
        c.observe_wheels(&[0.95, 1.05, nan, nan], &calibrated, &estimators_file);
        assert!(c.offset(2).is_some_and(|o| o.carried) && c.offset_in_use(2).is_none());
        assert!(c.carried_rejected(2).is_none() && c.wheels()[..2] == learnt_beside[..2]);
        // The same wheels, within the first tier's bias: used from then on, and the wheels
        // remembered. Not yet calibrated: within 2e-3; then calibrated: within 2e-4.
        c.observe_wheels(
            &[0.992_178 + 1.9e-3, nan, nan, nan],
            &first_seconds,
            &todays,
        );
        assert!(c.offset_in_use(2).is_some_and(|o| o.carried));
        c.observe_wheels(&[0.992_178 + 1.5e-4, nan, nan, nan], &calibrated, &todays);
        c.observe_wheels(
            &[0.992_178 - 1e-5, 1.005_412 - 1.9e-4, nan, nan],
            &calibrated,
            &todays,
        );
        assert!(c.offset_in_use(2).is_some_and(|o| o.carried) && c.offset_in_use(3).is_some());
        assert_eq!(c.wheels()[..2], [0.992_178 - 1e-5, 1.005_412 - 1.9e-4]);
        assert!(c.wheels()[2].is_nan());
        // FR turned on the lathe (1e-3 smaller): every carried offset goes.
        c.observe_wheels(&[0.992_178, 1.004_412, nan, nan], &calibrated, &todays);
        assert!(c.offset(2).is_none() && c.offset(3).is_none());
        assert!(c.carried_rejected(2) == Some(CarriedRejection::Wheels));
        assert!(c.carried_rejected(3).is_some() && c.carried_rejected(0).is_none());
        // Another vehicle's wheels, seen before the radius is calibrated.
        let mut c = carried(learnt_beside);
        c.observe_wheels(
            &[0.992_178 + 2.5e-3, nan, nan, nan],
            &first_seconds,
            &todays,
        );
        assert!(c.offset(2).is_none() && c.carried_rejected(3) == Some(CarriedRejection::Wheels));
        // Without recorded wheels nothing is compared, and the offsets are used at once.
        let mut c = carried([nan; N_WHEELSETS]);
        assert!(c.offset_in_use(2).is_some());
        c.observe_wheels(&[0.95, 1.05, nan, nan], &calibrated, &todays);
        assert!(c.offset_in_use(2).is_some() && c.carried_rejected(2).is_none());
    }

    #[test]
    fn no_offset_without_a_held_level_that_gives_the_creepage() {
        // Under polach2005 dry_or_wet does not fix the slope; low is not used; an unconfident
        // or disagreeing view holds nothing.
        let cases = [
            (
                CreepLaw::Polach2005,
                Verdict::Pair(AdhesionLevel::Dry),
                0.95,
            ),
            (CreepLaw::Table1, Verdict::Level(AdhesionLevel::Low), 0.95),
            (CreepLaw::Table1, Verdict::Pair(AdhesionLevel::Dry), 0.85),
        ];
        for (law, verdict, confidence) in cases {
            let params = VehicleParams::ward2011();
            let mut c = LawCalibration::new(&params, law, LawCalibrationConfig::default());
            let health = [
                AxleHealth::empty(),
                AxleHealth::NOT_CALIBRATED,
                AxleHealth::empty(),
                AxleHealth::empty(),
            ];
            for _ in 0..100 {
                for _ in 0..200 {
                    c.add(1, 1e-3, -8000.0, 100.0, 25.0);
                }
                c.close_window(&[judged(verdict, confidence); N_WHEELSETS], &health, 100);
            }
            assert!(c.offset(1).is_none(), "{law:?} {verdict:?} {confidence}");
        }
        let params = VehicleParams::ward2011();
        let mut c = LawCalibration::new(&params, CreepLaw::Table1, LawCalibrationConfig::default());
        let health = [
            AxleHealth::empty(),
            AxleHealth::empty(),
            AxleHealth::NOT_CALIBRATED,
            AxleHealth::NOT_CALIBRATED,
        ];
        let mut verdicts = [judged(Verdict::Level(AdhesionLevel::Dry), 0.95); N_WHEELSETS];
        verdicts[1] = judged(Verdict::Level(AdhesionLevel::Wet), 0.95);
        for _ in 0..100 {
            for _ in 0..200 {
                c.add(2, 1e-3, -8000.0, 100.0, 25.0);
            }
            c.close_window(&verdicts, &health, 100);
        }
        assert!(c.offset(2).is_none(), "the trailer axles disagree");
    }
}
