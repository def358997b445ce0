//! Polach's creep-force law without spin (paper eq 29–38, MODEL.md §4).

use serde::{Deserialize, Serialize};

use crate::error::ModelError;
use crate::params::VehicleParams;

/// Adhesion parameters of the Polach law (Table 1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolachParams {
    /// μ0: maximum friction coefficient (dimensionless).
    pub mu0: f64,
    /// A = μ∞/μ0: ratio of the friction at infinite slip velocity to μ0 (dimensionless).
    pub a: f64,
    /// B: exponential friction decrease with slip velocity (s/m).
    pub b: f64,
    /// k_A: reduction factor in the area of adhesion (dimensionless).
    pub k_a: f64,
    /// k_S: reduction factor in the area of slip, k_S ≤ k_A ≤ 1 (dimensionless).
    pub k_s: f64,
}

/// The four adhesion levels of the paper's Table 1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AdhesionLevel {
    /// Dry rail: μ0 = 0.55, B = 0.6 s/m.
    Dry,
    /// Wet rail: μ0 = 0.30, B = 0.2 s/m.
    Wet,
    /// Low adhesion: μ0 = 0.06, B = 0.2 s/m.
    Low,
    /// Very low adhesion (leaf film): μ0 = 0.03, B = 0.1 s/m.
    VeryLow,
}

impl AdhesionLevel {
    /// All levels, from dry to very low.
    pub const ALL: [AdhesionLevel; 4] = [
        AdhesionLevel::Dry,
        AdhesionLevel::Wet,
        AdhesionLevel::Low,
        AdhesionLevel::VeryLow,
    ];

    /// Table 1 parameters of this level (the `table1` creep law).
    pub const fn params(self) -> PolachParams {
        CreepLaw::Table1.params(self)
    }

    /// Name used in files and JSON: `dry`, `wet`, `low`, `very_low`.
    pub const fn name(self) -> &'static str {
        match self {
            AdhesionLevel::Dry => "dry",
            AdhesionLevel::Wet => "wet",
            AdhesionLevel::Low => "low",
            AdhesionLevel::VeryLow => "very_low",
        }
    }

    /// Parse `dry`, `wet`, `low`, `very_low` (or `very-low`).
    pub fn from_name(name: &str) -> Result<Self, ModelError> {
        match name {
            "dry" => Ok(AdhesionLevel::Dry),
            "wet" => Ok(AdhesionLevel::Wet),
            "low" => Ok(AdhesionLevel::Low),
            "very_low" | "very-low" => Ok(AdhesionLevel::VeryLow),
            other => Err(ModelError::UnknownPreset {
                kind: "adhesion",
                name: other.into(),
                known: "dry, wet, low, very_low".into(),
            }),
        }
    }

    /// The level whose μ0 is nearest to `mu0` (in log scale, since the levels span 0.03–0.55).
    pub fn nearest(mu0: f64) -> AdhesionLevel {
        let mut best = AdhesionLevel::Dry;
        let mut best_d = f64::INFINITY;
        for l in AdhesionLevel::ALL {
            let d = (mu0.ln() - l.params().mu0.ln()).abs();
            if d < best_d {
                best_d = d;
                best = l;
            }
        }
        best
    }
}

/// Which parameters the four adhesion levels take (MODEL.md §12).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CreepLaw {
    /// The paper's Table 1: k_A = 1, k_S = 0.4 at every level, so the initial creep slope is
    /// the same on dry and wet rail.
    #[default]
    Table1,
    /// Polach (2005, Wear 258): k_A/k_S 1.00/0.40 on dry rail and 0.30/0.10 on wet, low and
    /// very low (the wet reduction given to the contaminated levels is an assumption); μ0, A
    /// and B as Table 1.
    Polach2005,
}

impl CreepLaw {
    /// Both presets.
    pub const ALL: [CreepLaw; 2] = [CreepLaw::Table1, CreepLaw::Polach2005];

    /// The Polach parameters of `level` under this law.
    pub const fn params(self, level: AdhesionLevel) -> PolachParams {
        let (mu0, b) = match level {
            AdhesionLevel::Dry => (0.55, 0.6),
            AdhesionLevel::Wet => (0.30, 0.2),
            AdhesionLevel::Low => (0.06, 0.2),
            AdhesionLevel::VeryLow => (0.03, 0.1),
        };
        let (k_a, k_s) = match (self, level) {
            (CreepLaw::Table1, _) | (CreepLaw::Polach2005, AdhesionLevel::Dry) => (1.0, 0.4),
            (CreepLaw::Polach2005, _) => (0.3, 0.1),
        };
        PolachParams {
            mu0,
            a: 0.4,
            b,
            k_a,
            k_s,
        }
    }

    /// Name used in files and on the command line: `table1`, `polach2005`.
    pub const fn name(self) -> &'static str {
        match self {
            CreepLaw::Table1 => "table1",
            CreepLaw::Polach2005 => "polach2005",
        }
    }

    /// Parse `table1` or `polach2005`.
    pub fn from_name(name: &str) -> Result<Self, ModelError> {
        CreepLaw::ALL
            .into_iter()
            .find(|l| l.name() == name)
            .ok_or_else(|| ModelError::UnknownPreset {
                kind: "creep law",
                name: name.into(),
                known: "table1, polach2005".into(),
            })
    }
}

impl PolachParams {
    /// Check ranges; the error names `key.field`.
    pub fn validate(&self, key: &str) -> Result<(), ModelError> {
        let checks = [
            ("mu0", self.mu0 > 0.0 && self.mu0.is_finite()),
            ("a", (0.0..=1.0).contains(&self.a)),
            ("b", self.b >= 0.0 && self.b.is_finite()),
            ("k_a", self.k_a > 0.0 && self.k_a <= 1.0),
            ("k_s", self.k_s > 0.0 && self.k_s <= self.k_a),
        ];
        for (field, ok) in checks {
            if !ok {
                return Err(ModelError::invalid(
                    format!("{key}.{field}"),
                    "out of range (need μ0 > 0, 0 ≤ A ≤ 1, B ≥ 0, 0 < k_S ≤ k_A ≤ 1)",
                ));
            }
        }
        Ok(())
    }

    /// Linear interpolation between two parameter sets, `t` in [0, 1].
    pub fn lerp(&self, other: &PolachParams, t: f64) -> PolachParams {
        let f = |a: f64, b: f64| a + (b - a) * t;
        PolachParams {
            mu0: f(self.mu0, other.mu0),
            a: f(self.a, other.a),
            b: f(self.b, other.b),
            k_a: f(self.k_a, other.k_a),
            k_s: f(self.k_s, other.k_s),
        }
    }

    /// Friction coefficient at slip velocity `w` (m/s), eq 35.
    #[inline]
    pub fn friction(&self, w: f64) -> f64 {
        self.mu0 * ((1.0 - self.a) * (-self.b * w).exp() + self.a)
    }
}

/// The contact patch quantities the Polach law needs, derived once from the parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactPatch {
    /// Q: wheel load (N).
    pub wheel_load: f64,
    /// G a b: shear modulus times the semi-axes (N).
    pub gab: f64,
    /// Kalker c11 (dimensionless).
    pub c11: f64,
    /// Kalker c22 (dimensionless).
    pub c22: f64,
}

impl ContactPatch {
    /// From the vehicle parameters.
    pub fn new(p: &VehicleParams) -> Self {
        let c = &p.contact;
        ContactPatch {
            wheel_load: p.wheel_load(),
            gab: c.shear_modulus * c.semi_axis_a * c.semi_axis_b,
            c11: c.c11,
            c22: c.c22,
        }
    }

    /// The patch under wheel load `q` (N): the semi-axes a, b scale with Q^(1/3), so G a b
    /// with Q^(2/3); Kalker's coefficients (set by a/b) stay.
    #[inline]
    pub fn at_load(&self, q: f64) -> ContactPatch {
        if q == self.wheel_load {
            return *self;
        }
        ContactPatch {
            wheel_load: q,
            gab: self.gab * (q / self.wheel_load).max(0.0).cbrt().powi(2),
            ..*self
        }
    }

    /// Kalker's linear creep coefficients (f11, f22) at the Polach initial slope,
    /// ((k_A + k_S)/2) G a b c_jj (N per unit creepage).
    pub fn initial_slope(&self, adhesion: &PolachParams) -> (f64, f64) {
        let k = 0.5 * (adhesion.k_a + adhesion.k_s);
        (k * self.gab * self.c11, k * self.gab * self.c22)
    }

    /// The magnitude F(s) of the creep force of one wheel (N) for creepages (ξ_x, ξ_y) at
    /// speed `speed` (m/s), divided by the combined creepage s = √(ξ_x² + ξ_y²).
    ///
    /// Returning F(s)/s keeps the law smooth at s → 0, where it tends to
    /// ((k_A + k_S)/2) G a b c_jj. The force components are then −(F/s) ξ_x and −(F/s) ξ_y.
    #[inline]
    pub fn force_per_creepage(&self, xi_x: f64, xi_y: f64, speed: f64, adh: &PolachParams) -> f64 {
        let s2 = xi_x * xi_x + xi_y * xi_y;
        let s = s2.sqrt();
        if s < 1e-14 {
            // Direction undefined: take the lateral coefficient (the term multiplies ξ → 0).
            return 0.5 * (adh.k_a + adh.k_s) * self.gab * self.c22;
        }
        let cx = self.c11 * xi_x / s;
        let cy = self.c22 * xi_y / s;
        let c_jj = (cx * cx + cy * cy).sqrt();
        let mu = adh.friction(speed * s);
        let q = self.wheel_load;
        // ε / s = π G a b c_jj / (4 Q μ)
        let eps_per_s = std::f64::consts::PI * self.gab * c_jj / (4.0 * q * mu);
        let eps = eps_per_s * s;
        let ka_eps = adh.k_a * eps;
        let f = (2.0 * q * mu / std::f64::consts::PI)
            * (ka_eps / (1.0 + ka_eps * ka_eps) + (adh.k_s * eps).atan());
        f / s
    }

    /// The creep curve of one wheel along the unit creepage direction (`ux`, `uy`) =
    /// (ξ_x, ξ_y)/s: F as a function of s alone, its Kalker coefficient c_jj worked out once.
    pub fn along(&self, ux: f64, uy: f64) -> CreepCurve {
        let c_jj = (self.c11 * ux).hypot(self.c22 * uy);
        CreepCurve {
            wheel_load: self.wheel_load,
            eps_mu_per_s: std::f64::consts::PI * self.gab * c_jj / (4.0 * self.wheel_load),
        }
    }

    /// Adhesion coefficient F/Q of one wheel under pure lateral creepage ξ_y (the paper's
    /// Fig 2 curves), at speed `speed` (m/s).
    pub fn adhesion_coefficient(&self, xi_y: f64, speed: f64, adh: &PolachParams) -> f64 {
        self.force(0.0, xi_y, speed, adh) / self.wheel_load
    }

    /// F(s) of one wheel (N).
    pub fn force(&self, xi_x: f64, xi_y: f64, speed: f64, adh: &PolachParams) -> f64 {
        self.force_per_creepage(xi_x, xi_y, speed, adh) * xi_x.hypot(xi_y)
    }

    /// The inverse of the longitudinal creep curve of one axle: the |ξ̄_x| at which both
    /// wheels carry |F_x| = `axle_force` (N) at `speed` (m/s), no lateral creepage, on the
    /// curve's rising part below ξ = 0.02; `None` when the curve at 0.02 carries less, as
    /// beyond its peak there, and when the force or the speed is not finite.
    ///
    /// Newton's method on the closed-form slope ([`CreepCurve::force_and_derivatives`]),
    /// kept inside a bracket [lo, hi] with F(lo) < |F_x| ≤ F(hi) that every step narrows and
    /// bisects when a step would leave it, so it finds the first crossing as bisection does,
    /// to 1e-14 relative in ξ, in 4–10 evaluations of the law (up to 15 within 1 % of its peak)
    /// where bisection took 51.
    pub fn axle_creepage(&self, axle_force: f64, speed: f64, adh: &PolachParams) -> Option<f64> {
        const TOP: f64 = 2e-2;
        if !(axle_force.is_finite() && speed.is_finite()) {
            return None;
        }
        let curve = self.along(1.0, 0.0);
        let residual = |xi: f64| {
            let [f, slope, _] = curve.force_and_derivatives(xi, speed, adh);
            (2.0 * f - axle_force, 2.0 * slope)
        };
        if residual(TOP).0 < 0.0 {
            return None;
        }
        let (mut lo, mut hi) = (0.0, TOP);
        // The initial slope's line: the curve lies below it, so this is on the low side.
        let mut xi =
            (axle_force / (2.0 * curve.force_and_derivatives(0.0, speed, adh)[1])).clamp(0.0, TOP);
        for _ in 0..100 {
            let (r, slope) = residual(xi);
            if r == 0.0 {
                return Some(xi);
            }
            if r < 0.0 {
                lo = xi;
            } else {
                hi = xi;
            }
            let newton = xi - r / slope;
            let next = if slope > 0.0 && newton >= lo && newton <= hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            if (next - xi).abs() <= 1e-14 * next || hi - lo <= 1e-14 * hi {
                return Some(next);
            }
            xi = next;
        }
        Some(xi)
    }
}

/// The creep curve F(s) of one wheel along a fixed creepage direction
/// ([`ContactPatch::along`]): the Polach force magnitude as a function of the combined
/// creepage s, with its first two derivatives, for a search along the curve. The law is
/// the one of [`ContactPatch::force_per_creepage`], written out again to be differentiated;
/// a test holds the two to 1e-12.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CreepCurve {
    /// Q (N).
    wheel_load: f64,
    /// ε μ / s = π G a b c_jj / (4 Q) (per unit creepage).
    eps_mu_per_s: f64,
}

impl CreepCurve {
    /// F(s) (N), dF/ds (N per unit creepage) and d²F/ds² at combined creepage `s` ≥ 0 and
    /// speed `speed` (m/s): the law of [`ContactPatch::force`] differentiated in closed
    /// form, μ(V s) and ε(s) = (ε μ / s) s / μ included, at the cost of one evaluation.
    #[inline]
    pub fn force_and_derivatives(&self, s: f64, speed: f64, adh: &PolachParams) -> [f64; 3] {
        // μ(V s) and its derivatives in s.
        let rate = adh.b * speed;
        let decay = adh.mu0 * (1.0 - adh.a) * (-rate * s).exp();
        let mu = decay + adh.mu0 * adh.a;
        let (dmu, ddmu) = (-rate * decay, rate * rate * decay);
        // ε = K s / μ, K = ε μ / s.
        let k = self.eps_mu_per_s;
        let eps = k * s / mu;
        let deps = k * (mu - s * dmu) / (mu * mu);
        let ddeps = -k * (s * ddmu * mu + 2.0 * dmu * (mu - s * dmu)) / (mu * mu * mu);
        // h(ε) = k_A ε/(1 + (k_A ε)²) + atan(k_S ε), F = (2 Q/π) μ h.
        let (ka, ks) = (adh.k_a * eps, adh.k_s * eps);
        let (da, ds) = (1.0 + ka * ka, 1.0 + ks * ks);
        let h = ka / da + ks.atan();
        let dh = adh.k_a * (1.0 - ka * ka) / (da * da) + adh.k_s / ds;
        let ddh = adh.k_a * adh.k_a * 2.0 * ka * (ka * ka - 3.0) / (da * da * da)
            - 2.0 * adh.k_s * adh.k_s * ks / (ds * ds);
        let c = 2.0 * self.wheel_load / std::f64::consts::PI;
        [
            c * mu * h,
            c * (dmu * h + mu * dh * deps),
            c * (ddmu * h + 2.0 * dmu * dh * deps + mu * (ddh * deps * deps + dh * ddeps)),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn patch() -> ContactPatch {
        ContactPatch::new(&VehicleParams::ward2011())
    }

    #[test]
    fn reference_values_of_model_md() {
        // −F_y of one wheel (kN) under pure lateral creepage, V = 20 m/s.
        let table = [
            (1e-4, [0.489, 0.488, 0.471, 0.425]),
            (1e-3, [4.671, 4.248, 1.663, 0.960]),
            (1e-2, [14.744, 9.426, 2.205, 1.139]),
        ];
        let p = patch();
        for (xi, row) in table {
            for (level, expected) in AdhesionLevel::ALL.into_iter().zip(row) {
                let f = p.force(0.0, xi, 20.0, &level.params()) / 1e3;
                let rel = (f - expected).abs() / expected;
                assert!(rel < 0.005, "{level:?} ξ={xi}: {f} kN vs {expected} kN");
            }
        }
    }

    #[test]
    fn the_creep_curve_along_a_direction_is_the_law_and_its_derivatives_the_law_differentiated() {
        let p = patch().at_load(61e3);
        for level in AdhesionLevel::ALL {
            let adh = level.params();
            for (ux, uy) in [(1.0, 0.0), (0.0, 1.0), (0.6, -0.8)] {
                let curve = p.along(ux, uy);
                for s in [0.0, 1e-5, 3e-4, 2e-3, 1e-2, 5e-2] {
                    let [f, slope, curvature] = curve.force_and_derivatives(s, 25.0, &adh);
                    let law = p.force(ux * s, uy * s, 25.0, &adh);
                    assert!(
                        (f - law).abs() <= 1e-12 * law.abs().max(1.0),
                        "{level:?} {s}"
                    );
                    // Central differences of the value and the slope, step 1e-6 of s (at
                    // s = 0: one-sided, where the curvature is 0).
                    let h = 1e-6 * s.max(1e-4);
                    let (below, above) = ((s - h).max(0.0), s + h);
                    let at = |x: f64| curve.force_and_derivatives(x, 25.0, &adh);
                    let numeric = [
                        (at(above)[0] - at(below)[0]) / (above - below),
                        (at(above)[1] - at(below)[1]) / (above - below),
                    ];
                    let scale = [
                        slope.abs().max(1e-3 * p.gab),
                        curvature.abs().max(1e3 * p.gab),
                    ];
                    for (k, exact) in [slope, curvature].into_iter().enumerate() {
                        assert!(
                            (exact - numeric[k]).abs() < 1e-4 * scale[k],
                            "{level:?} {s} derivative {}: {exact} vs {}",
                            k + 1,
                            numeric[k]
                        );
                    }
                }
                // At s = 0 the slope is the initial one, ((k_A + k_S)/2) G a b c_jj.
                let (f11, f22) = p.initial_slope(&adh);
                let initial = (f11 * ux).hypot(f22 * uy);
                let at_zero = curve.force_and_derivatives(0.0, 25.0, &adh)[1];
                assert!((at_zero - initial).abs() < 1e-9 * initial, "{level:?}");
            }
        }
    }

    #[test]
    fn the_axle_creepage_inverts_the_longitudinal_curve_below_its_peak() {
        let p = patch();
        for level in AdhesionLevel::ALL {
            let adh = level.params();
            for xi in [1e-5, 3e-4, 2e-3] {
                let force = 2.0 * p.force(xi, 0.0, 25.0, &adh);
                let back = p.axle_creepage(force, 25.0, &adh).unwrap();
                assert!((back - xi).abs() < 1e-12, "{level:?} {xi}: {back}");
            }
            // More than the wheels can carry.
            assert_eq!(p.axle_creepage(2.0 * p.wheel_load, 25.0, &adh), None);
        }
    }

    #[test]
    fn the_axle_creepage_is_the_first_crossing_bisection_finds() {
        // Bisection to 2e-17 on [0, 0.02], as the search was before Newton's method, is the
        // independent solution; forces up to the most the curve carries there, and just
        // below its peak, where the slope vanishes.
        let p = patch();
        for level in AdhesionLevel::ALL {
            let adh = level.params();
            for speed in [3.0, 20.0, 45.0] {
                let f = |xi: f64| 2.0 * p.force(xi, 0.0, speed, &adh);
                let bisect = |target: f64| {
                    let (mut lo, mut hi) = (0.0, 2e-2);
                    for _ in 0..50 {
                        let mid = 0.5 * (lo + hi);
                        if f(mid) < target {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    0.5 * (lo + hi)
                };
                let peak = (0..=2000)
                    .map(|k| f(1e-5 * f64::from(k)))
                    .fold(0.0_f64, f64::max);
                for share in [1e-3, 0.1, 0.5, 0.9, 0.99, 0.999_999] {
                    let target = share * peak;
                    let newton = p.axle_creepage(target, speed, &adh);
                    if f(2e-2) < target {
                        assert_eq!(newton, None, "{level:?} {speed} {share}");
                        continue;
                    }
                    let (newton, reference) = (newton.unwrap(), bisect(target));
                    assert!(
                        (newton - reference).abs() <= 1e-12 * reference + 1e-16,
                        "{level:?} {speed} {share}: {newton} against {reference}"
                    );
                }
                // A non-finite input has no creepage (not a NaN after 100 steps).
                assert_eq!(p.axle_creepage(f64::NAN, speed, &adh), None);
                assert_eq!(p.axle_creepage(0.5 * peak, f64::NAN, &adh), None);
            }
        }
    }

    #[test]
    fn initial_slope_is_kalker_times_mean_reduction() {
        let p = patch();
        for level in AdhesionLevel::ALL {
            let adh = level.params();
            let (f11, f22) = p.initial_slope(&adh);
            let xi = 1e-9;
            let lat = p.force(0.0, xi, 20.0, &adh) / xi;
            let lon = p.force(xi, 0.0, 20.0, &adh) / xi;
            assert!((lat - f22).abs() < 1e-6 * f22, "{lat} vs {f22}");
            assert!((lon - f11).abs() < 1e-6 * f11);
            // The s → 0 guard returns the same limit.
            assert!((p.force_per_creepage(0.0, 0.0, 20.0, &adh) - f22).abs() < 1e-9 * f22);
        }
    }

    #[test]
    fn force_tends_to_mu_q_at_large_creepage() {
        let p = patch();
        for level in AdhesionLevel::ALL {
            let adh = level.params();
            let s = 5.0;
            let mu = adh.friction(20.0 * s);
            let f = p.force(0.0, s, 20.0, &adh);
            let limit = mu * p.wheel_load;
            assert!(
                (f - limit).abs() < 0.01 * limit,
                "{level:?}: {f} vs {limit}"
            );
        }
    }

    #[test]
    fn nearest_level_recovers_presets() {
        for l in AdhesionLevel::ALL {
            assert_eq!(AdhesionLevel::nearest(l.params().mu0), l);
            assert_eq!(AdhesionLevel::from_name(l.name()).unwrap(), l);
        }
    }

    #[test]
    fn polach2005_lowers_the_initial_slope_off_dry_rail_and_keeps_the_saturation() {
        let p = patch();
        let slope = |law: CreepLaw, l| p.initial_slope(&law.params(l)).1;
        let dry = slope(CreepLaw::Polach2005, AdhesionLevel::Dry);
        assert_eq!(dry, slope(CreepLaw::Table1, AdhesionLevel::Dry));
        for level in [
            AdhesionLevel::Wet,
            AdhesionLevel::Low,
            AdhesionLevel::VeryLow,
        ] {
            // ((k_A + k_S)/2) G a b c22: (0.3 + 0.1)/(1.0 + 0.4) of dry's.
            let ratio = slope(CreepLaw::Polach2005, level) / dry;
            assert!((ratio - 0.4 / 1.4).abs() < 1e-12, "{level:?}: {ratio}");
            assert_eq!(slope(CreepLaw::Table1, level), dry);
            // At ξ = 1e-4 the table1 levels are within 14 % of dry (MODEL.md's table); under
            // polach2005 every contaminated level gives under a third of dry's force.
            let f = |law: CreepLaw| p.force(0.0, 1e-4, 20.0, &law.params(level));
            let f_dry = p.force(0.0, 1e-4, 20.0, &AdhesionLevel::Dry.params());
            assert!(f(CreepLaw::Table1) > 0.85 * f_dry);
            assert!(f(CreepLaw::Polach2005) < 0.33 * f_dry, "{level:?}");
            // Full slip still reaches μ Q: k_A, k_S shape the curve, not its limit.
            let adh = CreepLaw::Polach2005.params(level);
            let limit = adh.friction(20.0 * 5.0) * p.wheel_load;
            let big = p.force(0.0, 5.0, 20.0, &adh);
            assert!(
                (big - limit).abs() < 0.02 * limit,
                "{level:?}: {big} vs {limit}"
            );
        }
        for law in CreepLaw::ALL {
            assert_eq!(CreepLaw::from_name(law.name()).unwrap(), law);
            for l in AdhesionLevel::ALL {
                law.params(l).validate("law").unwrap();
            }
        }
        assert!(CreepLaw::from_name("polach").is_err());
    }
}
