//! Shared by the exploration examples `sweep` and `falsecheck`: the classifier settings they
//! take from environment variables.
use adhesion_monitor::{ClassifierConfig, EvidencePooling};

/// Sets one classifier setting from a number.
pub type Set = fn(&mut ClassifierConfig, f64);

/// The classifier settings, by environment variable: `HOP` (`hop_s`), `LAG` (`force_lag_s`),
/// `SIGF` (`sigma_force`), `SIGX` (`sigma_creepage`), `K` (`samples_per_independent`),
/// `DRIFT` (`evidence_drift_per_s`), `STEP` (`evidence_step_limit`), `REL`
/// (`relative_error`), `CAP` (`evidence_cap`), `HUBER`, `LATFRAC` (`min_lateral_fraction`),
/// `BOGIE` (1: the evidence per bogie, 0: per vehicle, see [`EvidencePooling`]), `ALONG`
/// (1: use samples whose force points along the creepage, `skip_force_along_creepage` off),
/// `MIN_FORCE` and `MIN_CREEPAGE`.
pub const CLASSIFIER_KNOBS: [(&str, Set); 15] = [
    ("HOP", |c, v| c.hop_s = v),
    ("LAG", |c, v| c.force_lag_s = v),
    ("SIGF", |c, v| c.sigma_force = v),
    ("SIGX", |c, v| c.sigma_creepage = v),
    ("K", |c, v| c.samples_per_independent = v),
    ("DRIFT", |c, v| c.evidence_drift_per_s = v),
    ("STEP", |c, v| c.evidence_step_limit = v),
    ("REL", |c, v| c.relative_error = v),
    ("CAP", |c, v| c.evidence_cap = v),
    ("HUBER", |c, v| c.huber = v),
    ("LATFRAC", |c, v| c.min_lateral_fraction = v),
    ("BOGIE", |c, v| {
        c.evidence_pooling = if v > 0.0 {
            EvidencePooling::Bogie
        } else {
            EvidencePooling::Vehicle
        }
    }),
    ("ALONG", |c, v| c.skip_force_along_creepage = v == 0.0),
    ("MIN_FORCE", |c, v| c.min_force = v),
    ("MIN_CREEPAGE", |c, v| c.min_creepage = v),
];
