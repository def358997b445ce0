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

/// Weak pseudo-measurements that anchor what inertial sensors cannot see (on tangent track,
/// on average, all are zero): the body's absolute lateral position y_V, and the yaw angles
/// ψ_V, ψ_BF, ψ_BR. A bogie with its wheelsets can yaw rigidly without deflecting any spring
/// when the secondary yaw stiffness is zero (as in `ward2011`), so gyros see only its rate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Anchor {
    /// Standard deviation of the pseudo-measurement y_V = 0 (m).
    pub body_lateral_sd: f64,
    /// Standard deviation of the pseudo-measurements ψ_V = ψ_BF = ψ_BR = 0 (rad).
    pub yaw_sd: f64,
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
    /// Pseudo-measurements anchoring the body's absolute position and yaw (needed with
    /// inertial sensors only, where those are unobservable).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub anchor: Option<Anchor>,
    /// Initial standard deviations.
    pub initial: InitialSd,
}

/// Names of the built-in tunings.
pub const TUNINGS: &[&str] = &["paper", "default", "inertial"];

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
            anchor: None,
            initial: INITIAL,
        }
    }

    /// The tuning for the inertial sensor set (README, "Inertial sensors"): Gauss–Markov force
    /// states and a weak anchor of the body's absolute position and yaw.
    pub fn inertial() -> Self {
        Tuning {
            name: "inertial".into(),
            // τ, q_F and q_M chosen on seed 11 by the worst R² over every F and M at the four
            // levels (`examples/tune_inertial.rs`): faster Gauss–Markov states with more moment
            // noise follow the leading wheelsets' flange impacts at very low adhesion.
            force_time_constant: Some(0.04),
            force: 3e6,
            moment: 1e7,
            // Then R at half the sensor variances (`RSCALES`, chosen on seeds 11-13 and
            // checked on seeds 1-9): a wider filter bandwidth for the same impacts.
            r_scale: 0.5,
            anchor: Some(Anchor {
                body_lateral_sd: 5e-3,
                yaw_sd: 1e-3,
            }),
            ..Self::tuned_default()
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
            anchor: None,
            initial: INITIAL,
        }
    }

    /// The built-in tuning for a sensor set: `default` for full-state, `inertial` for the
    /// inertial and onboard sets (the filter uses the same 14 lateral channels of both).
    pub fn for_sensors(set: vehicle_model::SensorSet) -> Self {
        match set {
            vehicle_model::SensorSet::FullState | vehicle_model::SensorSet::FullStateOnboard => {
                Self::tuned_default()
            }
            vehicle_model::SensorSet::Inertial | vehicle_model::SensorSet::Onboard => {
                Self::inertial()
            }
        }
    }

    /// A built-in tuning by name.
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "paper" => Some(Self::paper()),
            "default" => Some(Self::tuned_default()),
            "inertial" => Some(Self::inertial()),
            _ => None,
        }
    }

    /// A built-in tuning by name (`paper`, `default`, `inertial`) or a tuning TOML file; the
    /// error names the file and the key.
    pub fn load(spec: &str) -> Result<Self, String> {
        if let Some(t) = Self::preset(spec) {
            return Ok(t);
        }
        let text = std::fs::read_to_string(spec).map_err(|e| {
            format!("tuning `{spec}` is neither paper, default, inertial nor a readable file ({e})")
        })?;
        Self::from_toml(&text).map_err(|e| format!("{spec}: {e}"))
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
        if let Some(a) = &self.anchor
            && !(a.body_lateral_sd > 0.0
                && a.yaw_sd > 0.0
                && a.body_lateral_sd.is_finite()
                && a.yaw_sd.is_finite())
        {
            return Err("key `anchor`: standard deviations must be > 0 and finite".into());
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
