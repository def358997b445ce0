//! Vehicle, suspension and contact parameters (MODEL.md §2), loaded from TOML.

use serde::{Deserialize, Serialize};

use crate::error::ModelError;

/// Masses and yaw inertias of the rigid bodies.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Inertia {
    /// m_w: wheelset mass (kg).
    pub m_w: f64,
    /// I_w: wheelset yaw inertia (kg m²).
    pub i_w: f64,
    /// m_b: bogie frame mass (kg).
    pub m_b: f64,
    /// I_b: bogie frame yaw inertia (kg m²).
    pub i_b: f64,
    /// m_v: vehicle body mass (kg).
    pub m_v: f64,
    /// I_v: vehicle body yaw inertia (kg m²).
    pub i_v: f64,
}

/// Primary (wheelset–bogie) and secondary (bogie–body) suspension.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Suspension {
    /// k_y1: primary lateral stiffness per wheelset (N/m).
    pub k_y1: f64,
    /// f_y1: primary lateral damping per wheelset (N s/m).
    pub f_y1: f64,
    /// k_ψ1: primary yaw stiffness per wheelset (N m/rad).
    pub k_psi1: f64,
    /// f_ψ1: primary yaw damping per wheelset (N m s/rad).
    pub f_psi1: f64,
    /// k_y2: secondary lateral stiffness per bogie (N/m).
    pub k_y2: f64,
    /// f_y2: secondary lateral damping per bogie (N s/m).
    pub f_y2: f64,
    /// k_ψ2: secondary yaw stiffness per bogie (N m/rad); not in the paper, 0 in `ward2011`.
    pub k_psi2: f64,
    /// f_ψ2: secondary yaw damping per bogie (N m s/rad); not in the paper, 0 in `ward2011`.
    pub f_psi2: f64,
}

/// Vehicle and wheel–rail geometry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geometry {
    /// L: semi-wheelbase of a bogie (m).
    pub semi_wheelbase: f64,
    /// c: semi-distance of the bogie centres (m).
    pub bogie_semi_spacing: f64,
    /// λ: effective wheel conicity (dimensionless).
    pub conicity: f64,
    /// r0: nominal rolling radius (m).
    pub rolling_radius: f64,
    /// l0: half distance between the two wheels' contact points (m).
    pub half_contact_distance: f64,
    /// g: gravitational acceleration (m/s²).
    pub gravity: f64,
}

/// Hertzian contact patch and Kalker coefficients.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Contact {
    /// a: longitudinal semi-axis of the contact ellipse (m).
    pub semi_axis_a: f64,
    /// b: lateral semi-axis of the contact ellipse (m).
    pub semi_axis_b: f64,
    /// G: combined shear modulus of wheel and rail (Pa).
    pub shear_modulus: f64,
    /// c11: Kalker's longitudinal creep coefficient (dimensionless).
    pub c11: f64,
    /// c22: Kalker's lateral creep coefficient (dimensionless).
    pub c22: f64,
}

/// Flange contact, modelled as a lateral spring outside the flangeway clearance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Flange {
    /// δ_f: flangeway clearance, wheelset lateral displacement relative to the rail at which
    /// the flange touches (m).
    pub clearance: f64,
    /// k_f: lateral stiffness of the flange contact (N/m).
    pub stiffness: f64,
}

/// The complete parameter set of the vehicle (MODEL.md §2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleParams {
    /// Name of the parameter set, for reports.
    pub name: String,
    /// V: nominal forward speed (m/s); scenarios may override it.
    pub nominal_speed: f64,
    /// Masses and inertias.
    pub inertia: Inertia,
    /// Suspension stiffness and damping.
    pub suspension: Suspension,
    /// Geometry.
    pub geometry: Geometry,
    /// Contact patch.
    pub contact: Contact,
    /// Flange contact.
    pub flange: Flange,
}

/// Names of the built-in parameter presets.
pub const PRESETS: &[&str] = &["ward2011"];

impl VehicleParams {
    /// The `ward2011` preset: Table 2 of the paper with the wheelset and body masses swapped back,
    /// and the geometry and contact values MODEL.md §2 fixes.
    pub fn ward2011() -> Self {
        VehicleParams {
            name: "ward2011".into(),
            nominal_speed: 20.0,
            inertia: Inertia {
                m_w: 1250.0,
                i_w: 700.0,
                m_b: 2500.0,
                i_b: 3500.0,
                m_v: 22000.0,
                i_v: 30000.0,
            },
            suspension: Suspension {
                k_y1: 40e6,
                f_y1: 0.0,
                k_psi1: 2.5e6,
                f_psi1: 0.0,
                k_y2: 0.1e6,
                f_y2: 0.06e6,
                k_psi2: 0.0,
                f_psi2: 0.0,
            },
            geometry: Geometry {
                semi_wheelbase: 1.25,
                bogie_semi_spacing: 8.0,
                conicity: 0.15,
                rolling_radius: 0.45,
                half_contact_distance: 0.75,
                gravity: 9.81,
            },
            contact: Contact {
                semi_axis_a: 5.26e-3,
                semi_axis_b: 3.96e-3,
                shear_modulus: 8.2e10,
                c11: 4.44,
                c22: 4.09,
            },
            flange: Flange {
                clearance: 8e-3,
                stiffness: 10e6,
            },
        }
    }

    /// A built-in preset by name.
    pub fn preset(name: &str) -> Result<Self, ModelError> {
        match name {
            "ward2011" => Ok(Self::ward2011()),
            other => Err(ModelError::UnknownPreset {
                kind: "vehicle",
                name: other.to_string(),
                known: PRESETS.join(", "),
            }),
        }
    }

    /// Parse and validate a parameter file's text.
    pub fn from_toml(text: &str) -> Result<Self, ModelError> {
        let params: VehicleParams = toml::from_str(text).map_err(ModelError::toml)?;
        params.validate()?;
        Ok(params)
    }

    /// The parameter set as TOML, with a header explaining the units.
    pub fn to_toml(&self) -> String {
        let body = toml::to_string_pretty(self).unwrap_or_default();
        format!(
            "# Vehicle parameters (SI units): masses kg, inertias kg m², stiffness N/m or N m/rad,\n\
             # damping N s/m or N m s/rad, lengths m, speed m/s, shear modulus Pa.\n\
             # See MODEL.md §2 for the meaning of each symbol.\n{body}"
        )
    }

    /// Check every value is finite and in its physical range; the error names the key.
    pub fn validate(&self) -> Result<(), ModelError> {
        let i = &self.inertia;
        let s = &self.suspension;
        let g = &self.geometry;
        let c = &self.contact;
        let f = &self.flange;
        let positive = [
            ("nominal_speed", self.nominal_speed),
            ("inertia.m_w", i.m_w),
            ("inertia.i_w", i.i_w),
            ("inertia.m_b", i.m_b),
            ("inertia.i_b", i.i_b),
            ("inertia.m_v", i.m_v),
            ("inertia.i_v", i.i_v),
            ("geometry.semi_wheelbase", g.semi_wheelbase),
            ("geometry.bogie_semi_spacing", g.bogie_semi_spacing),
            ("geometry.rolling_radius", g.rolling_radius),
            ("geometry.half_contact_distance", g.half_contact_distance),
            ("geometry.gravity", g.gravity),
            ("contact.semi_axis_a", c.semi_axis_a),
            ("contact.semi_axis_b", c.semi_axis_b),
            ("contact.shear_modulus", c.shear_modulus),
            ("contact.c11", c.c11),
            ("contact.c22", c.c22),
            ("flange.clearance", f.clearance),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(ModelError::invalid(
                    key,
                    format!("must be positive and finite, got {v}"),
                ));
            }
        }
        let non_negative = [
            ("suspension.k_y1", s.k_y1),
            ("suspension.f_y1", s.f_y1),
            ("suspension.k_psi1", s.k_psi1),
            ("suspension.f_psi1", s.f_psi1),
            ("suspension.k_y2", s.k_y2),
            ("suspension.f_y2", s.f_y2),
            ("suspension.k_psi2", s.k_psi2),
            ("suspension.f_psi2", s.f_psi2),
            ("geometry.conicity", g.conicity),
            ("flange.stiffness", f.stiffness),
        ];
        for (key, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ModelError::invalid(
                    key,
                    format!("must be non-negative and finite, got {v}"),
                ));
            }
        }
        Ok(())
    }

    /// W: axle load, (m_v + 2 m_b + 4 m_w) g / 4 (N).
    pub fn axle_load(&self) -> f64 {
        self.total_mass() * self.geometry.gravity / 4.0
    }

    /// m_total: the vehicle's mass, body, bogies and wheelsets (kg).
    pub fn total_mass(&self) -> f64 {
        let i = &self.inertia;
        i.m_v + 2.0 * i.m_b + 4.0 * i.m_w
    }

    /// Q: vertical load of one wheel, W / 2 (N).
    pub fn wheel_load(&self) -> f64 {
        self.axle_load() / 2.0
    }

    /// Mass (kg) and yaw inertia (kg m²) of a body.
    pub fn mass_and_inertia(&self, body: crate::Body) -> (f64, f64) {
        use crate::Body::*;
        let i = &self.inertia;
        match body {
            FF | FR | RF | RR => (i.m_w, i.i_w),
            BF | BR => (i.m_b, i.i_b),
            V => (i.m_v, i.i_v),
        }
    }

    /// Longitudinal position of a body relative to the vehicle body centre (m).
    pub fn body_x(&self, body: crate::Body) -> f64 {
        crate::body::body_x(
            body,
            self.geometry.bogie_semi_spacing,
            self.geometry.semi_wheelbase,
        )
    }

    /// Longitudinal position of each wheelset relative to the vehicle body centre (m),
    /// positive ahead, in eq 55 order.
    pub fn wheelset_x(&self) -> [f64; crate::N_WHEELSETS] {
        crate::Wheelset::ALL.map(|w| self.body_x(w.body()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn preset_round_trips_through_toml() {
        let p = VehicleParams::ward2011();
        let text = p.to_toml();
        let back = VehicleParams::from_toml(&text).expect("preset parses");
        assert_eq!(p, back);
    }

    #[test]
    fn loads_match_model_md() {
        let p = VehicleParams::ward2011();
        assert!((p.axle_load() - 78.48e3).abs() < 10.0);
        assert!((p.wheel_load() - 39.24e3).abs() < 5.0);
    }

    #[test]
    fn bad_value_names_its_key() {
        let text = VehicleParams::ward2011()
            .to_toml()
            .replace("m_b = 2500.0", "m_b = -1.0");
        let err = VehicleParams::from_toml(&text).unwrap_err().to_string();
        assert!(err.contains("inertia.m_b"), "{err}");
    }

    #[test]
    fn unknown_key_is_rejected() {
        let text = VehicleParams::ward2011()
            .to_toml()
            .replace("m_b = 2500.0", "m_bogie = 2500.0");
        let err = VehicleParams::from_toml(&text).unwrap_err().to_string();
        assert!(err.contains("m_bogie"), "{err}");
    }
}
