//! A simulated run: vehicle, speed, track, adhesion schedule, sensors, noise (TOML).

use serde::{Deserialize, Serialize};

use crate::adhesion::{Adhesion, AdhesionChange, AdhesionSchedule};
use crate::error::ModelError;
use crate::polach::{AdhesionLevel, CreepLaw};
use crate::sensors::{NoiseSigmas, SensorSet};
use crate::track::TrackLevel;

/// Track settings of a scenario.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackConfig {
    /// ERRI B176 level: `low` (default), `high` or `none`.
    pub level: TrackLevel,
    /// Seed of the alignment; the scenario's `seed` when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

/// Sensor settings of a scenario.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// `full-state` or `inertial`.
    pub set: SensorSet,
    /// Noise standard deviations (MODEL.md §7 defaults).
    #[serde(default)]
    pub noise: NoiseSigmas,
}

/// Initial conditions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialConditions {
    /// Lateral offset of every body at t = 0 (m).
    pub lateral_offset: f64,
    /// Yaw of every wheelset at t = 0 (rad).
    pub wheelset_yaw: f64,
}

/// A simulated run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name, for reports.
    pub name: String,
    /// Vehicle parameters: a preset name (`ward2011`) or a path to a parameter TOML file
    /// (resolved relative to the scenario file by the command-line tools).
    pub vehicle: String,
    /// Forward speed (m/s); the vehicle's nominal speed when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<f64>,
    /// Master seed: sensor noise, and the track unless `track.seed` is set.
    pub seed: u64,
    /// Sensor sampling rate (Hz).
    pub rate: f64,
    /// Largest RK4 step (s); the step used divides the frame period exactly.
    pub max_step: f64,
    /// Default duration of the run (s).
    pub duration: f64,
    /// Track alignment.
    pub track: TrackConfig,
    /// Adhesion along the track.
    pub adhesion: AdhesionSchedule,
    /// The creep law the adhesion levels follow (MODEL.md §12): `table1` when absent.
    #[serde(default, skip_serializing_if = "is_table1")]
    pub creep_law: CreepLaw,
    /// Sensors and noise.
    pub sensors: SensorConfig,
    /// Initial conditions.
    #[serde(default)]
    pub initial: InitialConditions,
}

/// Names of the built-in scenarios.
pub const SCENARIO_PRESETS: &[&str] = &["dry", "wet", "low", "very-low", "switching"];

fn is_table1(law: &CreepLaw) -> bool {
    *law == CreepLaw::Table1
}

impl Scenario {
    /// A run at one constant adhesion level, 30 s at 1 kHz, low-level track, full-state sensors.
    pub fn constant(level: AdhesionLevel) -> Self {
        Scenario {
            name: level.name().replace('_', "-"),
            vehicle: "ward2011".into(),
            speed: None,
            seed: 1,
            rate: 1000.0,
            max_step: 2.5e-4,
            duration: 30.0,
            track: TrackConfig {
                level: TrackLevel::Low,
                seed: None,
            },
            adhesion: AdhesionSchedule::constant(level),
            creep_law: CreepLaw::Table1,
            sensors: SensorConfig {
                set: SensorSet::FullState,
                noise: NoiseSigmas::default(),
            },
            initial: InitialConditions::default(),
        }
    }

    /// Dry → low → wet → very low, 10 s each at 20 m/s (200 m), 1 s (20 m) transitions.
    pub fn switching() -> Self {
        let mut s = Scenario::constant(AdhesionLevel::Dry);
        s.name = "switching".into();
        s.duration = 40.0;
        s.adhesion = AdhesionSchedule {
            creep_law: Default::default(),
            initial: Adhesion::Level(AdhesionLevel::Dry),
            transition: 20.0,
            changes: [
                (200.0, AdhesionLevel::Low),
                (400.0, AdhesionLevel::Wet),
                (600.0, AdhesionLevel::VeryLow),
            ]
            .into_iter()
            .map(|(at, l)| AdhesionChange {
                at,
                to: Adhesion::Level(l),
            })
            .collect(),
        };
        s
    }

    /// A built-in scenario by name: `dry`, `wet`, `low`, `very-low`, `switching`.
    pub fn preset(name: &str) -> Result<Self, ModelError> {
        match name {
            "switching" => Ok(Scenario::switching()),
            "dry" | "wet" | "low" | "very-low" | "very_low" => {
                Ok(Scenario::constant(AdhesionLevel::from_name(name)?))
            }
            other => Err(ModelError::UnknownPreset {
                kind: "scenario",
                name: other.into(),
                known: SCENARIO_PRESETS.join(", "),
            }),
        }
    }

    /// Parse and validate a scenario file's text.
    pub fn from_toml(text: &str) -> Result<Self, ModelError> {
        let s: Scenario = toml::from_str(text).map_err(ModelError::toml)?;
        s.validate()?;
        Ok(s)
    }

    /// The scenario as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// Track seed in force.
    pub fn track_seed(&self) -> u64 {
        self.track.seed.unwrap_or(self.seed)
    }

    /// Check ranges; errors name the key.
    pub fn validate(&self) -> Result<(), ModelError> {
        if let Some(v) = self.speed
            && !(v.is_finite() && v > 0.5)
        {
            return Err(ModelError::invalid("speed", "must be > 0.5 m/s"));
        }
        if !(self.rate.is_finite() && self.rate > 0.0 && self.rate <= 100_000.0) {
            return Err(ModelError::invalid("rate", "must be in (0, 100000] Hz"));
        }
        if !(self.max_step.is_finite() && self.max_step > 0.0 && self.max_step <= 1e-3) {
            return Err(ModelError::invalid(
                "max_step",
                "must be in (0, 1e-3] s (the fastest mode is ~600 rad/s)",
            ));
        }
        if !(self.duration.is_finite() && self.duration > 0.0) {
            return Err(ModelError::invalid("duration", "must be > 0 s"));
        }
        for (k, v) in [
            ("initial.lateral_offset", self.initial.lateral_offset),
            ("initial.wheelset_yaw", self.initial.wheelset_yaw),
        ] {
            if !v.is_finite() || v.abs() > 0.05 {
                return Err(ModelError::invalid(k, "must be finite and within ±0.05"));
            }
        }
        self.adhesion.validate()?;
        self.sensors.noise.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_round_trip() {
        for name in SCENARIO_PRESETS {
            let s = Scenario::preset(name).unwrap();
            let back = Scenario::from_toml(&s.to_toml()).unwrap();
            assert_eq!(s, back);
        }
    }

    #[test]
    fn errors_name_the_key() {
        let text = Scenario::switching()
            .to_toml()
            .replace("rate = 1000.0", "rate = -5.0");
        let e = Scenario::from_toml(&text).unwrap_err().to_string();
        assert!(e.contains("`rate`"), "{e}");
        let text = Scenario::switching()
            .to_toml()
            .replace("level = \"low\"", "level = \"bumpy\"");
        let e = Scenario::from_toml(&text).unwrap_err().to_string();
        assert!(e.contains("bumpy"), "{e}");
    }
}
