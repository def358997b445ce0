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
//! Pure and deterministic; no allocation.

use shm_types::AxleHealth;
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
}

impl Default for LawCalibrationConfig {
    /// 5 windows (1 s), 0.9, 50 windows (10 s of braking). Set before any run was scored
    /// (the lab's `cross_axle_calibration` ran them as they are).
    fn default() -> Self {
        LawCalibrationConfig {
            hold_windows: 5,
            min_confidence: 0.9,
            min_windows: 50,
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
    /// Windows it was learnt from.
    pub windows: u32,
}

/// `RF −1.234e-3 (σ 4.1e-5, 312 windows), RR …`, or `none` when no axle was learnt: the
/// axles' offsets for a summary line.
pub fn describe(offsets: &[Option<CreepageOffset>; N_WHEELSETS]) -> String {
    let learnt: Vec<String> = vehicle_model::Wheelset::ALL
        .iter()
        .zip(offsets)
        .filter_map(|(w, o)| {
            o.map(|o| {
                format!(
                    "{} {:+.3e} (σ {:.1e}, {} windows)",
                    w.name(),
                    o.offset,
                    o.sd,
                    o.windows
                )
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
    offsets: [Offsets; N_WHEELSETS],
    /// The level the calibrated axles held, and for how many windows.
    held: Option<(AdhesionLevel, u32)>,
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
            offsets: [Offsets::default(); N_WHEELSETS],
            held: None,
        }
    }

    /// Axle `i`'s offset, once learnt from enough windows.
    pub fn offset(&self, i: usize) -> Option<CreepageOffset> {
        let o = &self.offsets[i];
        if o.windows < self.config.min_windows.max(1) {
            return None;
        }
        let n = f64::from(o.windows);
        let mean = o.sum / n;
        let scatter = ((o.sum_squares / n - mean * mean).max(0.0) / n).sqrt();
        Some(CreepageOffset {
            offset: mean,
            sd: scatter.hypot(o.sum_force_part / n),
            windows: o.windows,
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
            // dF/dξ at the point, both wheels: the force's σ as a creepage.
            let h = 1e-6;
            let lo = (xi - h).max(0.0);
            let slope = 2.0
                * (self.patch.force(xi + h, 0.0, speed, &adhesion)
                    - self.patch.force(lo, 0.0, speed, &adhesion))
                / (xi + h - lo);
            let d = g.creepage / m + xi;
            let o = &mut self.offsets[i];
            o.windows += 1;
            o.sum += d;
            o.sum_squares += d * d;
            o.sum_force_part += g.force_sd / slope;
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
        let patch = ContactPatch::new(&params);
        let mut c = LawCalibration::new(&params, law, LawCalibrationConfig::default());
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
        c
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
