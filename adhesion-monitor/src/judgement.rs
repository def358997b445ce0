//! One adhesion judgement per wheelset (issue #22, item 2): the longitudinal evidence of its
//! axle ([`crate::longitudinal`]) fused with the lateral evidence of the classifier bank
//! ([`crate::classifier`]) where the sensor set observes the lateral creepage.
//!
//! Each source holds a set of levels: one level, two neighbours (a pair), or none. The fused
//! set is their intersection when both speak and agree. When they disagree the longitudinal
//! set is kept: it is the axle's own creep curve, read from its force and creepage, where the
//! lateral creepage of the full-state set is a model quantity as well (the disagreement is
//! counted, [`Fusion::conflicts`]). The lateral evidence reads dry and wet as one
//! (`dry_or_wet`): below saturation their lateral creep curves coincide under `table1`, and
//! the alert logic asks it the binary question. Where neither speaks, the wheelset is
//! `unknown`, with the longitudinal reason (with the inertial sensors a coasting axle on
//! tangent track is [`UnknownReason::NoExcitation`]).
//!
//! The adhesion in use |F_x| / (2 Q) (at its 3 σ lower bound) is a floor of μ0: a wheel's
//! creep force cannot exceed μ0 Q, slide or not. A level below the floor is dropped from the
//! set held (braking at 0.05 rules very low out, and `low_or_very_low` becomes `low`); a set
//! left empty is `unknown` (ambiguous). μ is reported with a band: the range of μ0 of the
//! levels held, its lower end raised to the floor.
//!
//! Pure and deterministic.

use shm_types::{AdhesionLevel, JudgementSource, UnknownReason};
use vehicle_model::body::{N_WHEELSETS, Wheelset};
use vehicle_model::{AdhesionLevel as Level, CreepLaw};

use crate::alerts::AlertConfig;
use crate::classifier::WindowDecision;
use crate::longitudinal::{AxleJudgement, Unknown, Verdict};

/// The levels of a set of [`AdhesionLevel::members`] bits, as indices 0–3 (dry … very low).
fn members(bits: u8) -> impl Iterator<Item = usize> {
    (0..4).filter(move |k| bits & (1 << k) != 0)
}

/// One wheelset's adhesion over a judgement window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WheelsetJudgement {
    /// A level, a pair of neighbours, or `unknown`.
    pub level: AdhesionLevel,
    /// Why `unknown` ([`UnknownReason::None`] when judged).
    pub reason: UnknownReason,
    /// The evidence it rests on.
    pub source: JudgementSource,
    /// Probability of the levels held (0–1); NaN when unknown.
    pub confidence: f64,
    /// μ estimate: the level's μ0, or the mean of a pair's; NaN when unknown.
    pub mu: f64,
    /// μ's band (lower, upper); the lower end is the adhesion in use where nothing else is
    /// known, the upper NaN.
    pub mu_band: (f64, f64),
}

impl WheelsetJudgement {
    /// Unknown for `reason`.
    pub fn unknown(reason: UnknownReason) -> Self {
        WheelsetJudgement {
            level: AdhesionLevel::Unknown,
            reason,
            source: JudgementSource::None,
            confidence: f64::NAN,
            mu: f64::NAN,
            mu_band: (f64::NAN, f64::NAN),
        }
    }
}

#[cfg(test)]
impl WheelsetJudgement {
    /// Judged `level` from the longitudinal evidence at 0.99, μ `mu` with the band `band`
    /// (for tests).
    pub(crate) fn judged(level: AdhesionLevel, mu: f64, band: (f64, f64)) -> Self {
        WheelsetJudgement {
            level,
            reason: UnknownReason::None,
            source: JudgementSource::Longitudinal,
            confidence: 0.99,
            mu,
            mu_band: band,
        }
    }
}

/// The four wheelsets' judgements at the end of one window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehicleJudgement {
    /// Time of the window's last estimate (s).
    pub t: f64,
    /// Seq of that estimate.
    pub seq: u64,
    /// Route position of the body centre then (m); NaN when unknown.
    pub position: f64,
    /// Standard deviation of that position (m); NaN when unknown.
    pub position_sd: f64,
    /// Speed (m/s).
    pub speed: f64,
    /// Per wheelset, eq 55 order.
    pub wheelsets: [WheelsetJudgement; N_WHEELSETS],
}

/// The lateral evidence of one wheelset, from the classifier's latest window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LateralView {
    /// The wheelset's own best level.
    pub level: Level,
    /// Its probability of low or very low adhesion.
    pub p_low: f64,
}

impl LateralView {
    /// Wheelset `w`'s view in a classifier decision, when it has one.
    pub fn of(d: &WindowDecision, w: Wheelset) -> Option<Self> {
        d.per_wheelset[w.index()].map(|level| LateralView {
            level,
            p_low: d.per_wheelset_p_low[w.index()],
        })
    }
}

/// Settings of the fusion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FusionConfig {
    /// A wheelset's lateral view of dry or wet rail counts when its probability of not low
    /// reaches this.
    pub lateral_confidence: f64,
    /// Its view of low or very low adhesion counts when its probability of low reaches this:
    /// one wheelset alone, as the paper's alerts ask of one wheelset
    /// (`AlertConfig::single_wheelset_confidence`). At 0.8, leaving the 3600 m and 7000 m
    /// stations at 17–20 m/s the leading wheelset read low at 0.85–0.92 on wet rail under
    /// `polach2005` (3 false alerts in 50 minutes on seeds 2–6).
    pub lateral_low_confidence: f64,
    /// ... and the vehicle runs at least this fast (m/s). Below it the lateral creep forces
    /// are a few hundred newtons and the bank reads them as low adhesion: on `line` seed 1
    /// with the full-state set, 795 of the 799 wheelset-windows read low on good rail were
    /// below 15 m/s.
    pub lateral_min_speed: f64,
    /// Which wheelsets' lateral views count in curves.
    pub lateral_in_curves: LateralInCurves,
}

/// Which wheelsets' lateral views count where the track under the vehicle curves (more than
/// the longitudinal evidence's `max_curvature`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LateralInCurves {
    /// Every wheelset's.
    All,
    /// The trailing wheelset of each bogie (FR, RR): the leading one runs at an angle of
    /// attack, often on its flange, and under `polach2005` its view read low on wet rail.
    Trailing,
    /// None.
    None,
}

/// Where and how fast the vehicle ran over a judgement window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Conditions {
    /// Speed (m/s).
    pub speed: f64,
    /// The track under the vehicle curved during the window (or its curvature is unknown).
    pub in_curve: bool,
}

impl FusionConfig {
    /// The fusion for the alert settings `alert`: a wheelset's lateral view counts at the
    /// confidences the paper's alerts ask of the vehicle (`min_confidence`, for dry or wet)
    /// and of one wheelset alone (`single_wheelset_confidence`, for low); 15 m/s and the
    /// trailing wheelsets in curves (chosen on `line` seed 1).
    pub fn for_alerts(alert: &AlertConfig) -> Self {
        FusionConfig {
            lateral_confidence: alert.min_confidence,
            lateral_low_confidence: alert.single_wheelset_confidence,
            lateral_min_speed: 15.0,
            lateral_in_curves: LateralInCurves::Trailing,
        }
    }
}

impl Default for FusionConfig {
    /// For the shipped alert settings: 0.8, 0.99, 15 m/s, the trailing wheelsets in curves.
    fn default() -> Self {
        FusionConfig::for_alerts(&AlertConfig::default())
    }
}

/// The fusion of the two evidences, with its count of disagreements.
#[derive(Clone, Debug)]
pub struct Fusion {
    config: FusionConfig,
    mu0: [f64; 4],
    conflicts: u64,
}

impl Fusion {
    /// The fusion for levels under the creep law `law`.
    pub fn new(law: CreepLaw, config: FusionConfig) -> Self {
        Fusion {
            config,
            mu0: Level::ALL.map(|l| law.params(l).mu0),
            conflicts: 0,
        }
    }

    /// Window judgements in which the two evidences disagreed (the longitudinal one kept).
    pub fn conflicts(&self) -> u64 {
        self.conflicts
    }

    /// The lateral view as a set of levels: low or very low as it reads, dry and wet as one.
    fn lateral_set(
        &self,
        w: Wheelset,
        view: Option<LateralView>,
        at: Conditions,
    ) -> Option<(u8, f64)> {
        let v = view?;
        if at.speed.is_nan() || at.speed < self.config.lateral_min_speed {
            return None;
        }
        let leading = matches!(w, Wheelset::FF | Wheelset::RF);
        let in_curves = match self.config.lateral_in_curves {
            LateralInCurves::All => true,
            LateralInCurves::Trailing => !leading,
            LateralInCurves::None => false,
        };
        if at.in_curve && !in_curves {
            return None;
        }
        let low = matches!(v.level, Level::Low | Level::VeryLow);
        let (p, needed) = if low {
            (v.p_low, self.config.lateral_low_confidence)
        } else {
            (1.0 - v.p_low, self.config.lateral_confidence)
        };
        if p < needed {
            return None;
        }
        let level = if low {
            v.level.into()
        } else {
            AdhesionLevel::DryOrWet
        };
        Some((level.members(), p))
    }

    /// Wheelset `w`'s judgement from its axle's longitudinal judgement and, where the sensor
    /// set observes the lateral creepage, its lateral view, under the window's conditions.
    pub fn fuse(
        &mut self,
        w: Wheelset,
        lon: &AxleJudgement,
        lateral: Option<LateralView>,
        at: Conditions,
    ) -> WheelsetJudgement {
        let lon_set = match lon.verdict {
            Verdict::Unknown(why) => Err(why),
            v => Ok((v.level().members(), lon.confidence)),
        };
        // An axle that brakes or drives with its longitudinal creepage unknown (radius not
        // calibrated) or flagged: its combined creepage is unknown, and traction near the
        // adhesion takes lateral force away, which the bank reads as low adhesion (on `line`
        // seed 1, polach2005, a motored axle read low for 1 s on wet rail under traction).
        // So too where that creepage is the law's offset's: [`AxleJudgement::uncalibrated_excited`].
        let lateral = lateral.filter(|_| {
            !lon.uncalibrated_excited
                && !matches!(lon_set, Err(Unknown::NotCalibrated | Unknown::Flagged))
        });
        let lat_set = self.lateral_set(w, lateral, at);
        let in_use = lon.adhesion_in_use;
        let lon_source = if lon.bogie_pair {
            JudgementSource::Bogie
        } else {
            JudgementSource::Longitudinal
        };
        let (set, confidence, source) = match (lon_set, lat_set) {
            (Ok((a, pa)), Some((b, pb))) if a & b != 0 => {
                (a & b, pa.max(pb), JudgementSource::Both)
            }
            (Ok((a, pa)), Some(_)) => {
                self.conflicts += 1;
                (a, pa, lon_source)
            }
            (Ok((a, pa)), None) => (a, pa, lon_source),
            (Err(_), Some((b, pb))) => (b, pb, JudgementSource::Lateral),
            (Err(why), None) => {
                let mut j = WheelsetJudgement::unknown(why.reason());
                j.mu_band.0 = in_use;
                return j;
            }
        };
        // The levels the adhesion in use rules out (a NaN adhesion in use rules out none).
        let set = members(set)
            .filter(|&k| in_use.is_nan() || self.mu0[k] >= in_use)
            .fold(0u8, |bits, k| bits | (1 << k));
        if set == 0 {
            let mut j = WheelsetJudgement::unknown(UnknownReason::Ambiguous);
            j.mu_band.0 = in_use;
            return j;
        }
        let (lo, hi, sum, n) = members(set).map(|k| self.mu0[k]).fold(
            (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0.0),
            |(lo, hi, sum, n), m| (lo.min(m), hi.max(m), sum + m, n + 1.0),
        );
        let mu = sum / n;
        let floor = if in_use > lo { in_use } else { lo };
        WheelsetJudgement {
            level: AdhesionLevel::of_members(set),
            reason: UnknownReason::None,
            source,
            confidence,
            mu: mu.max(floor),
            mu_band: (floor, hi),
        }
    }
}

/// Seconds of each level per wheelset over a run, and of `unknown` by reason: the summary
/// of a replay.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JudgementTally {
    /// Windows per wheelset, per [`AdhesionLevel::ALL`] entry.
    levels: [[u32; 8]; N_WHEELSETS],
    /// Windows per wheelset, per [`UnknownReason::ALL`] entry.
    unknown: [[u32; 7]; N_WHEELSETS],
    /// Windows per wheelset judged from its bogie ([`JudgementSource::Bogie`]).
    bogie: [u32; N_WHEELSETS],
}

impl JudgementTally {
    /// Count one window.
    pub fn record(&mut self, j: &VehicleJudgement) {
        for (i, w) in j.wheelsets.iter().enumerate() {
            self.bogie[i] += u32::from(w.source == JudgementSource::Bogie);
            if w.level == AdhesionLevel::Unknown {
                let k = UnknownReason::ALL.iter().position(|r| *r == w.reason);
                self.unknown[i][k.unwrap_or(0)] += 1;
            } else if let Some(k) = AdhesionLevel::ALL.iter().position(|l| *l == w.level) {
                self.levels[i][k] += 1;
            }
        }
    }

    /// One line per wheelset, windows of `window_s` seconds: `FF: low 7.6 s, dry_or_wet
    /// 16.0 s, unknown 60.2 s (no_excitation 50.0 s, in_curve 10.2 s)`, levels with no time
    /// left out, and after the levels the time judged from the wheelset's bogie (`wet 3.4 s, of
    /// which from its bogie 3.0 s`).
    pub fn lines(&self, window_s: f64) -> Vec<String> {
        let secs = |n: u32| f64::from(n) * window_s;
        Wheelset::ALL
            .iter()
            .map(|w| {
                let i = w.index();
                let mut parts: Vec<String> = AdhesionLevel::ALL
                    .iter()
                    .zip(&self.levels[i])
                    .filter(|(_, n)| **n > 0)
                    .map(|(l, n)| format!("{} {:.1} s", l.name(), secs(*n)))
                    .collect();
                if self.bogie[i] > 0 {
                    parts.push(format!(
                        "of which from its bogie {:.1} s",
                        secs(self.bogie[i])
                    ));
                }
                let unknown: u32 = self.unknown[i].iter().sum();
                if unknown > 0 {
                    let why: Vec<String> = UnknownReason::ALL
                        .iter()
                        .zip(&self.unknown[i])
                        .filter(|(_, n)| **n > 0)
                        .map(|(r, n)| format!("{} {:.1} s", r.name(), secs(*n)))
                        .collect();
                    parts.push(format!(
                        "unknown {:.1} s ({})",
                        secs(unknown),
                        why.join(", ")
                    ));
                }
                format!("{}: {}", w.name(), parts.join(", "))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TANGENT: Conditions = Conditions {
        speed: 30.0,
        in_curve: false,
    };

    fn axle(verdict: Verdict, in_use: f64) -> AxleJudgement {
        AxleJudgement {
            verdict,
            adhesion_in_use: in_use,
            samples: 200,
            confidence: 0.97,
            law_calibrated: false,
            uncalibrated_excited: false,
            bogie_pair: false,
        }
    }

    #[test]
    fn agreeing_evidence_narrows_a_pair_and_disagreement_keeps_the_longitudinal_and_counts() {
        let mut f = Fusion::new(CreepLaw::Table1, FusionConfig::default());
        // Longitudinal low_or_very_low, lateral very low: very low, from both.
        let lat = LateralView {
            level: Level::VeryLow,
            p_low: 0.995,
        };
        let j = f.fuse(
            Wheelset::FF,
            &axle(Verdict::Pair(Level::Low), 0.015),
            Some(lat),
            TANGENT,
        );
        assert_eq!(
            (j.level, j.source),
            (AdhesionLevel::VeryLow, JudgementSource::Both)
        );
        let very_low = CreepLaw::Table1.params(Level::VeryLow).mu0;
        assert_eq!(j.mu, very_low);
        // The adhesion in use (0.015) is below very low's μ0: the band is the level's.
        assert_eq!(j.mu_band, (very_low, very_low));
        // Longitudinal dry_or_wet, lateral dry: dry_or_wet (the lateral reads them as one).
        let lat = LateralView {
            level: Level::Dry,
            p_low: 0.01,
        };
        let j = f.fuse(
            Wheelset::FF,
            &axle(Verdict::Pair(Level::Dry), 0.1),
            Some(lat),
            TANGENT,
        );
        assert_eq!(j.level, AdhesionLevel::DryOrWet);
        assert_eq!(
            j.mu_band,
            (
                CreepLaw::Table1.params(Level::Wet).mu0,
                CreepLaw::Table1.params(Level::Dry).mu0
            )
        );
        assert_eq!(f.conflicts(), 0);
        // Longitudinal low, lateral dry: low, one conflict counted.
        let j = f.fuse(
            Wheelset::FF,
            &axle(Verdict::Level(Level::Low), 0.05),
            Some(lat),
            TANGENT,
        );
        assert_eq!(
            (j.level, j.source),
            (AdhesionLevel::Low, JudgementSource::Longitudinal)
        );
        assert_eq!(f.conflicts(), 1);
        // The same from the axle's bogie: said so.
        let bogie = AxleJudgement {
            bogie_pair: true,
            ..axle(Verdict::Level(Level::Low), 0.05)
        };
        let j = f.fuse(Wheelset::FF, &bogie, None, TANGENT);
        assert_eq!(
            (j.level, j.source),
            (AdhesionLevel::Low, JudgementSource::Bogie)
        );
        assert_eq!(j.source.name(), "bogie");
        // The summary says how much of a wheelset's judged time came from its bogie.
        let mut tally = JudgementTally::default();
        let mut wheelsets = [WheelsetJudgement::unknown(UnknownReason::NoExcitation); N_WHEELSETS];
        wheelsets[0] = j;
        let window = VehicleJudgement {
            t: 0.2,
            seq: 200,
            position: f64::NAN,
            position_sd: f64::NAN,
            speed: 30.0,
            wheelsets,
        };
        tally.record(&window);
        wheelsets[0].source = JudgementSource::Longitudinal;
        tally.record(&VehicleJudgement {
            wheelsets,
            ..window
        });
        assert_eq!(
            tally.lines(0.2)[0],
            "FF: low 0.4 s, of which from its bogie 0.2 s"
        );
        assert_eq!(
            tally.lines(0.2)[1],
            "FR: unknown 0.4 s (no_excitation 0.4 s)"
        );
        // An unsure lateral view (p_low 0.9: one wheelset's low needs 0.99) is not used.
        let unsure = LateralView {
            level: Level::Low,
            p_low: 0.9,
        };
        let j = f.fuse(
            Wheelset::FF,
            &axle(Verdict::Unknown(Unknown::NoExcitation), f64::NAN),
            Some(unsure),
            TANGENT,
        );
        assert_eq!(
            (j.level, j.reason),
            (AdhesionLevel::Unknown, UnknownReason::NoExcitation)
        );
        assert!(j.mu.is_nan());
    }

    #[test]
    fn the_lateral_view_alone_judges_a_coasting_wheelset_and_nothing_judges_it_unknown() {
        let mut f = Fusion::new(CreepLaw::Table1, FusionConfig::default());
        let lat = LateralView {
            level: Level::Low,
            p_low: 0.995,
        };
        let coasting = axle(Verdict::Unknown(Unknown::NoExcitation), f64::NAN);
        let j = f.fuse(Wheelset::FF, &coasting, Some(lat), TANGENT);
        assert_eq!(
            (j.level, j.source),
            (AdhesionLevel::Low, JudgementSource::Lateral)
        );
        assert!((j.confidence - 0.995).abs() < 1e-12);
        let j = f.fuse(Wheelset::FF, &coasting, None, TANGENT);
        assert_eq!(j.level, AdhesionLevel::Unknown);
        assert_eq!(j.reason, UnknownReason::NoExcitation);
        assert_eq!(j.source, JudgementSource::None);
        // The adhesion in use raises the lower end of the band, and rules out the levels
        // whose μ0 lies below it: braking at 0.4 on dry_or_wet is dry, at 0.05 on
        // low_or_very_low is low; above every level held, unknown. The band is the
        // levels' own where the floor lies below it.
        let j = f.fuse(
            Wheelset::FF,
            &axle(Verdict::Pair(Level::Dry), 0.4),
            None,
            TANGENT,
        );
        assert_eq!(
            (j.level, j.mu_band, j.mu),
            (AdhesionLevel::Dry, (0.55, 0.55), 0.55)
        );
        let j = f.fuse(
            Wheelset::FF,
            &axle(Verdict::Pair(Level::Low), 0.05),
            None,
            TANGENT,
        );
        assert_eq!(j.level, AdhesionLevel::Low);
        assert_eq!((j.mu_band, j.mu), ((0.06, 0.06), 0.06));
        let j = f.fuse(
            Wheelset::FF,
            &axle(Verdict::Level(Level::Low), 0.1),
            None,
            TANGENT,
        );
        assert_eq!(
            (j.level, j.reason),
            (AdhesionLevel::Unknown, UnknownReason::Ambiguous)
        );
    }
}
