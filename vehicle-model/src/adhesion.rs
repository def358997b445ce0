//! Adhesion along the track: constant, or piecewise with linear transitions (Fig 5).

use serde::{Deserialize, Serialize};

use crate::error::ModelError;
use crate::polach::{AdhesionLevel, CreepLaw, PolachParams};

/// An adhesion condition: a Table 1 level by name, or explicit Polach parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Adhesion {
    /// One of the four presets (`dry`, `wet`, `low`, `very_low`).
    Level(AdhesionLevel),
    /// Explicit parameters.
    Custom(PolachParams),
}

impl Adhesion {
    /// The Polach parameters of this condition under the `table1` law.
    pub fn params(&self) -> PolachParams {
        self.params_under(CreepLaw::Table1)
    }

    /// The Polach parameters of this condition: a level's under `law`, explicit ones as given.
    pub fn params_under(&self, law: CreepLaw) -> PolachParams {
        match self {
            Adhesion::Level(l) => law.params(*l),
            Adhesion::Custom(p) => *p,
        }
    }
}

/// A change of adhesion at a position along the track.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdhesionChange {
    /// Track position where the transition starts (m from the start of the run).
    pub at: f64,
    /// The condition after the transition.
    pub to: Adhesion,
}

/// The adhesion condition as a function of track position.
///
/// Before the first change the `initial` condition holds; each change interpolates the five
/// Polach parameters linearly over `transition` metres starting at its position. The levels
/// named take their parameters from the creep law of the run (a scenario's or route's
/// `creep_law`), which a schedule file does not set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdhesionSchedule {
    /// The condition at the start of the track.
    pub initial: Adhesion,
    /// Length of every transition (m).
    #[serde(default)]
    pub transition: f64,
    /// The changes, in increasing position.
    #[serde(default)]
    pub changes: Vec<AdhesionChange>,
    /// The creep law the named levels follow: set by the run, not read from the file.
    #[serde(skip)]
    pub creep_law: CreepLaw,
}

impl AdhesionSchedule {
    /// The same condition everywhere.
    pub fn constant(level: AdhesionLevel) -> Self {
        AdhesionSchedule {
            creep_law: Default::default(),
            initial: Adhesion::Level(level),
            transition: 0.0,
            changes: Vec::new(),
        }
    }

    /// This schedule with its named levels under `law`.
    pub fn with_creep_law(mut self, law: CreepLaw) -> Self {
        self.creep_law = law;
        self
    }

    /// Check ordering and ranges; errors name `adhesion.<field>`.
    pub fn validate(&self) -> Result<(), ModelError> {
        self.initial
            .params_under(self.creep_law)
            .validate("adhesion.initial")?;
        if !(self.transition.is_finite() && self.transition >= 0.0) {
            return Err(ModelError::invalid("adhesion.transition", "must be ≥ 0 m"));
        }
        let mut last = f64::NEG_INFINITY;
        for (i, c) in self.changes.iter().enumerate() {
            if !c.at.is_finite() || c.at < last + self.transition {
                return Err(ModelError::invalid(
                    format!("adhesion.changes[{i}].at"),
                    "changes must be in increasing position, at least one transition apart",
                ));
            }
            c.to.params_under(self.creep_law)
                .validate(&format!("adhesion.changes[{i}].to"))?;
            last = c.at;
        }
        Ok(())
    }

    /// Polach parameters in force at track position `x` (m).
    pub fn at(&self, x: f64) -> PolachParams {
        let mut current = self.initial.params_under(self.creep_law);
        for c in &self.changes {
            if x < c.at {
                break;
            }
            let target = c.to.params_under(self.creep_law);
            if self.transition > 0.0 && x < c.at + self.transition {
                return current.lerp(&target, (x - c.at) / self.transition);
            }
            current = target;
        }
        current
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn piecewise_schedule_interpolates() {
        let s = AdhesionSchedule {
            creep_law: Default::default(),
            initial: Adhesion::Level(AdhesionLevel::Dry),
            transition: 20.0,
            changes: vec![AdhesionChange {
                at: 200.0,
                to: Adhesion::Level(AdhesionLevel::Low),
            }],
        };
        s.validate().unwrap();
        assert_eq!(s.at(100.0).mu0, 0.55);
        assert!((s.at(210.0).mu0 - 0.305).abs() < 1e-12);
        assert_eq!(s.at(250.0).mu0, 0.06);
    }

    #[test]
    fn parses_names_and_custom_tables() {
        let s: AdhesionSchedule = toml::from_str(
            "initial = \"wet\"\ntransition = 5.0\n[[changes]]\nat = 10.0\nto = { mu0 = 0.1, a = 0.4, b = 0.3, k_a = 1.0, k_s = 0.4 }\n",
        )
        .unwrap();
        assert_eq!(s.initial, Adhesion::Level(AdhesionLevel::Wet));
        assert_eq!(s.at(100.0).mu0, 0.1);
    }

    #[test]
    fn unordered_changes_are_rejected() {
        let s = AdhesionSchedule {
            creep_law: Default::default(),
            initial: Adhesion::Level(AdhesionLevel::Dry),
            transition: 20.0,
            changes: vec![
                AdhesionChange {
                    at: 200.0,
                    to: Adhesion::Level(AdhesionLevel::Low),
                },
                AdhesionChange {
                    at: 210.0,
                    to: Adhesion::Level(AdhesionLevel::Wet),
                },
            ],
        };
        let e = s.validate().unwrap_err().to_string();
        assert!(e.contains("adhesion.changes[1].at"), "{e}");
    }
}
