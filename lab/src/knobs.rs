//! Shared by the exploration examples `sweep` and `falsecheck`: the classifier settings they
//! take from environment variables.
use adhesion_monitor::{ClassifierConfig, EvidencePooling};

/// What an experiment sets: the classifier's settings, and the research settings that live
/// in the lab only.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// The product classifier's settings.
    pub classifier: ClassifierConfig,
    /// Lag of the force estimates behind the creepage estimates (s): each force is paired
    /// with the creepage from this long before ([`crate::CreepageDelay`]); 0 in the product.
    pub force_lag_s: f64,
}

impl Settings {
    /// `classifier`, with no research setting.
    pub fn of(classifier: ClassifierConfig) -> Self {
        Settings {
            classifier,
            force_lag_s: 0.0,
        }
    }

    /// The force lag in estimates at `rate` (Hz).
    pub fn force_lag_samples(&self, rate: f64) -> usize {
        (self.force_lag_s * rate).round().max(0.0) as usize
    }
}

/// Sets one setting from a number.
pub type Set = fn(&mut Settings, f64);

/// The settings, by environment variable: `HOP` (`hop_s`), `LAG` (`force_lag_s`, lab only),
/// `SIGF` (`sigma_force`), `SIGX` (`sigma_creepage`), `K` (`samples_per_independent`),
/// `DRIFT` (`evidence_drift_per_s`), `STEP` (`evidence_step_limit`), `REL`
/// (`relative_error`), `CAP` (`evidence_cap`), `HUBER`, `LATFRAC` (`min_lateral_fraction`),
/// `BOGIE` (1: the evidence per bogie, 0: per vehicle, see [`EvidencePooling`]), `ALONG`
/// (1: use samples whose force points along the creepage, `skip_force_along_creepage` off),
/// `MIN_FORCE` and `MIN_CREEPAGE`.
pub const CLASSIFIER_KNOBS: [(&str, Set); 15] = [
    ("HOP", |s, v| s.classifier.hop_s = v),
    ("LAG", |s, v| s.force_lag_s = v),
    ("SIGF", |s, v| s.classifier.sigma_force = v),
    ("SIGX", |s, v| s.classifier.sigma_creepage = v),
    ("K", |s, v| s.classifier.samples_per_independent = v),
    ("DRIFT", |s, v| s.classifier.evidence_drift_per_s = v),
    ("STEP", |s, v| s.classifier.evidence_step_limit = v),
    ("REL", |s, v| s.classifier.relative_error = v),
    ("CAP", |s, v| s.classifier.evidence_cap = v),
    ("HUBER", |s, v| s.classifier.huber = v),
    ("LATFRAC", |s, v| s.classifier.min_lateral_fraction = v),
    ("BOGIE", |s, v| {
        s.classifier.evidence_pooling = if v > 0.0 {
            EvidencePooling::Bogie
        } else {
            EvidencePooling::Vehicle
        }
    }),
    ("ALONG", |s, v| {
        s.classifier.skip_force_along_creepage = v == 0.0
    }),
    ("MIN_FORCE", |s, v| s.classifier.min_force = v),
    ("MIN_CREEPAGE", |s, v| s.classifier.min_creepage = v),
];
