//! Filter tunings: process noise Q (continuous), measurement noise scaling and initial
//! uncertainty. `paper` is eq 56; `default` is the tuned one (README, "Tuning").

use serde::{Deserialize, Serialize};

/// Continuous process-noise spectral densities of the mechanical states, per quantity.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MechanicalNoise {
    /// On every lateral displacement y (m²/s).
    pub y: f64,
    /// On every lateral velocity ẏ ((m/s)²/s).
    pub ydot: f64,
    /// On every yaw angle ψ (rad²/s).
    pub psi: f64,
    /// On every yaw rate ψ̇ ((rad/s)²/s).
    pub psidot: f64,
}

/// Initial standard deviations of the state (after a start or a reset).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSd {
    /// Lateral displacements (m).
    pub y: f64,
    /// Lateral velocities (m/s).
    pub ydot: f64,
    /// Yaw angles (rad).
    pub psi: f64,
    /// Yaw rates (rad/s).
    pub psidot: f64,
    /// Lumped forces (N).
    pub force: f64,
    /// Lumped moments (N m).
    pub moment: f64,
}

/// A filter tuning.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tuning {
    /// Name, for reports.
    pub name: String,
    /// Q of the 28 mechanical states.
    pub mechanical: MechanicalNoise,
    /// Q of the four lumped lateral forces F (N²/s).
    pub force: f64,
    /// Q of the four lumped yaw moments M ((N m)²/s).
    pub moment: f64,
    /// Force-state model: absent for the paper's random walk (Ḟ = 0 + noise); a time constant
    /// τ (s) for first-order Gauss–Markov states Ḟ = −F/τ + w.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub force_time_constant: Option<f64>,
    /// Factor on the measurement noise variances R (1 = the sensor σ²).
    pub r_scale: f64,
    /// Initial standard deviations.
    pub initial: InitialSd,
}

/// Names of the built-in tunings.
pub const TUNINGS: &[&str] = &["paper", "default"];

const INITIAL: InitialSd = InitialSd {
    y: 5e-3,
    ydot: 5e-2,
    psi: 5e-3,
    psidot: 5e-2,
    force: 5e3,
    moment: 5e3,
};

impl Tuning {
    /// The paper's eq 56: Q = diag(1 × 28, 1e9 × 8).
    pub fn paper() -> Self {
        Tuning {
            name: "paper".into(),
            mechanical: MechanicalNoise {
                y: 1.0,
                ydot: 1.0,
                psi: 1.0,
                psidot: 1.0,
            },
            force: 1e9,
            moment: 1e9,
            force_time_constant: None,
            r_scale: 1.0,
            initial: INITIAL,
        }
    }

    /// The tuned default (see the README's "Tuning" section for how it was chosen).
    pub fn tuned_default() -> Self {
        Tuning {
            name: "default".into(),
            mechanical: MechanicalNoise {
                y: 1e-12,
                ydot: 1e-10,
                psi: 1e-12,
                psidot: 1e-10,
            },
            force: 1e7,
            moment: 1e6,
            force_time_constant: None,
            r_scale: 1.0,
            initial: INITIAL,
        }
    }

    /// A built-in tuning by name.
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "paper" => Some(Self::paper()),
            "default" => Some(Self::tuned_default()),
            _ => None,
        }
    }

    /// Parse and check a tuning file's text.
    pub fn from_toml(text: &str) -> Result<Self, String> {
        let t: Tuning = toml::from_str(text).map_err(|e| {
            e.to_string()
                .split_whitespace()
                .collect::<Vec<_>>()
                .join(" ")
        })?;
        t.validate()?;
        Ok(t)
    }

    /// The tuning as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// Check every value; the error names the key.
    pub fn validate(&self) -> Result<(), String> {
        let m = &self.mechanical;
        let i = &self.initial;
        for (k, v) in [
            ("mechanical.y", m.y),
            ("mechanical.ydot", m.ydot),
            ("mechanical.psi", m.psi),
            ("mechanical.psidot", m.psidot),
            ("force", self.force),
            ("moment", self.moment),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("key `{k}`: must be ≥ 0 and finite, got {v}"));
            }
        }
        for (k, v) in [
            ("r_scale", self.r_scale),
            ("initial.y", i.y),
            ("initial.ydot", i.ydot),
            ("initial.psi", i.psi),
            ("initial.psidot", i.psidot),
            ("initial.force", i.force),
            ("initial.moment", i.moment),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("key `{k}`: must be > 0 and finite, got {v}"));
            }
        }
        if let Some(tau) = self.force_time_constant
            && !(tau.is_finite() && tau > 0.0)
        {
            return Err(format!(
                "key `force_time_constant`: must be > 0 s, got {tau}"
            ));
        }
        Ok(())
    }
}
