//! The filter design: the continuous model of MODEL.md §8 (A, C, Q, R in SI), its state
//! scaling, and its exact discretisation at the frame period (Φ = e^{AT}, Q_d by Van Loan,
//! R_d = σ² per sample). Everything numerical happens in scaled, whitened units.

use nalgebra::{DMatrix, DVector};
use vehicle_model::VehicleParams;
use vehicle_model::body::{Body, N_DOF, N_MECH};
use vehicle_model::filter_model::{N_STATES, continuous_state_matrix, measurement_matrix};
use vehicle_model::sensors::{NoiseSigmas, SensorSet};
use vehicle_model::suspension::mass_diagonal;

use crate::tuning::Tuning;

/// Scale of each state (its unit in scaled coordinates): 1 mm, 1 cm/s, 1 mrad, 10 mrad/s,
/// 1 kN, 1 kN m. States span 1e-5 m to 1e4 N; in these units they are all O(1).
pub fn state_scale() -> [f64; N_STATES] {
    let mut s = [0.0; N_STATES];
    for b in Body::ALL {
        s[b.state_y()] = 1e-3;
        s[b.state_ydot()] = 1e-2;
        s[b.state_psi()] = 1e-3;
        s[b.state_psidot()] = 1e-2;
    }
    for v in &mut s[N_MECH..] {
        *v = 1e3;
    }
    s
}

/// A measurement row in scaled, whitened units: z/σ = Σ coef · x̃\[index\] + unit noise.
#[derive(Clone, Debug, PartialEq)]
pub struct SparseRow {
    /// (state index, coefficient) of the non-zero entries.
    pub terms: Vec<(usize, f64)>,
}

/// The complete filter design for one vehicle, tuning, sensor set and frame period.
#[derive(Clone, Debug)]
pub struct FilterDesign {
    /// Sensor set.
    pub sensors: SensorSet,
    /// Tuning.
    pub tuning: Tuning,
    /// Frame period T (s).
    pub dt: f64,
    /// Nominal speed used for creepages when frames carry none (m/s).
    pub nominal_speed: f64,
    /// Continuous A (SI, 36×36).
    pub a: DMatrix<f64>,
    /// Measurement matrix C (SI, rows × 36): the channels, then any anchor rows.
    pub c: DMatrix<f64>,
    /// Continuous process noise Q (SI, diagonal).
    pub q: DVector<f64>,
    /// Per-sample measurement noise standard deviations σ (SI), including `r_scale`.
    pub sigma: DVector<f64>,
    /// State scale S (x = S x̃).
    pub scale: [f64; N_STATES],
    /// Φ in scaled units.
    pub phi: DMatrix<f64>,
    /// Q_d in scaled units.
    pub qd: DMatrix<f64>,
    /// Whitened measurement matrix H̃ = diag(1/σ) C S (channels × 36).
    pub h: DMatrix<f64>,
    /// H̃ as sparse rows: the sensor channels, then the anchor pseudo-measurements.
    pub rows: Vec<SparseRow>,
    /// Number of sensor channels (rows past it are pseudo-measurements of value 0).
    pub n_channels: usize,
    /// Initial covariance, scaled, diagonal.
    pub p0: DVector<f64>,
    /// Γ̃ = S⁻¹ ∫₀ᵀ e^{Aτ} dτ B (36 × 14): how a known generalised load held over one frame
    /// (N, N m per `Body::dof_*` coordinate, [`vehicle_model::quasi_static`]) moves the scaled
    /// state.
    pub input_gain: DMatrix<f64>,
    /// 1 / mass or inertia of every coordinate (1/kg, 1/(kg m²)): B's non-zero entries.
    pub inverse_mass: [f64; N_DOF],
}

/// Γ = ∫₀ᵀ e^{Aτ} dτ B, the zero-order-hold input matrix, from the exponential of the
/// augmented matrix [[A, B], [0, 0]] T.
pub fn input_gain(a: &DMatrix<f64>, b: &DMatrix<f64>, dt: f64) -> DMatrix<f64> {
    let (n, m) = b.shape();
    let mut aug = DMatrix::zeros(n + m, n + m);
    aug.view_mut((0, 0), (n, n)).copy_from(&(a * dt));
    aug.view_mut((0, n), (n, m)).copy_from(&(b * dt));
    aug.exp().view((0, n), (n, m)).into_owned()
}

/// Φ = e^{A T} and Q_d = ∫₀ᵀ e^{A s} Q e^{Aᵀ s} ds by Van Loan's method.
pub fn van_loan(a: &DMatrix<f64>, q: &DMatrix<f64>, dt: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = a.nrows();
    let mut m = DMatrix::zeros(2 * n, 2 * n);
    m.view_mut((0, 0), (n, n)).copy_from(&(-a * dt));
    m.view_mut((0, n), (n, n)).copy_from(&(q * dt));
    m.view_mut((n, n), (n, n)).copy_from(&(a.transpose() * dt));
    let e = m.exp();
    let phi = e.view((n, n), (n, n)).transpose();
    let qd = &phi * e.view((0, n), (n, n));
    let qd = 0.5 * (&qd + qd.transpose());
    (phi, qd)
}

impl FilterDesign {
    /// Build the design. `noise` gives the sensor σ (MODEL.md §7); `dt` is the frame period.
    pub fn new(
        params: &VehicleParams,
        tuning: &Tuning,
        sensors: SensorSet,
        noise: &NoiseSigmas,
        dt: f64,
    ) -> Self {
        let a = continuous_state_matrix(params, tuning.force_time_constant);
        let c = measurement_matrix(sensors, &a);
        let mut q = DVector::zeros(N_STATES);
        let m = &tuning.mechanical;
        for b in Body::ALL {
            q[b.state_y()] = m.y;
            q[b.state_ydot()] = m.ydot;
            q[b.state_psi()] = m.psi;
            q[b.state_psidot()] = m.psidot;
        }
        for i in 0..4 {
            q[N_MECH + i] = tuning.force;
            q[N_MECH + 4 + i] = tuning.moment;
        }
        let sigma = DVector::from_vec(
            sensors
                .channel_sigmas(noise)
                .into_iter()
                .take(c.nrows())
                .map(|s| s * tuning.r_scale.sqrt())
                .collect(),
        );
        let scale = state_scale();
        let s = DVector::from_row_slice(&scale);
        // Ã = S⁻¹ A S, Q̃ = S⁻¹ Q S⁻¹, H̃ = diag(1/σ) C S.
        let a_s = DMatrix::from_fn(N_STATES, N_STATES, |i, j| a[(i, j)] * s[j] / s[i]);
        let q_s = DMatrix::from_diagonal(&DVector::from_fn(N_STATES, |i, _| q[i] / (s[i] * s[i])));
        let (phi, qd) = van_loan(&a_s, &q_s, dt);
        // Anchor pseudo-measurements y_V = ψ_V = ψ_BF = ψ_BR = 0 with the tuning's σ.
        let n_channels = c.nrows();
        let mut c = c;
        let mut sigma = sigma;
        if let Some(anchor) = &tuning.anchor {
            let pseudo = [
                (Body::V.state_y(), anchor.body_lateral_sd),
                (Body::V.state_psi(), anchor.yaw_sd),
                (Body::BF.state_psi(), anchor.yaw_sd),
                (Body::BR.state_psi(), anchor.yaw_sd),
            ];
            let n = c.nrows();
            c = c.insert_rows(n, pseudo.len(), 0.0);
            sigma = sigma.insert_rows(n, pseudo.len(), 0.0);
            for (k, (state, sd)) in pseudo.into_iter().enumerate() {
                c[(n + k, state)] = 1.0;
                sigma[n + k] = sd;
            }
        }
        let h = DMatrix::from_fn(c.nrows(), N_STATES, |i, j| c[(i, j)] * s[j] / sigma[i]);
        let rows = (0..h.nrows())
            .map(|i| SparseRow {
                terms: (0..N_STATES)
                    .filter(|&j| h[(i, j)] != 0.0)
                    .map(|j| (j, h[(i, j)]))
                    .collect(),
            })
            .collect();
        let init = &tuning.initial;
        let mut p0 = DVector::zeros(N_STATES);
        for b in Body::ALL {
            p0[b.state_y()] = init.y;
            p0[b.state_ydot()] = init.ydot;
            p0[b.state_psi()] = init.psi;
            p0[b.state_psidot()] = init.psidot;
        }
        for i in 0..4 {
            p0[N_MECH + i] = init.force;
            p0[N_MECH + 4 + i] = init.moment;
        }
        for i in 0..N_STATES {
            p0[i] = (p0[i] / s[i]).powi(2);
        }
        let mass = mass_diagonal(params);
        let inverse_mass = mass.map(|m| 1.0 / m);
        let mut b_s = DMatrix::zeros(N_STATES, N_DOF);
        for body in Body::ALL {
            b_s[(body.state_ydot(), body.dof_y())] =
                inverse_mass[body.dof_y()] / s[body.state_ydot()];
            b_s[(body.state_psidot(), body.dof_psi())] =
                inverse_mass[body.dof_psi()] / s[body.state_psidot()];
        }
        let input_gain = input_gain(&a_s, &b_s, dt);
        FilterDesign {
            sensors,
            tuning: tuning.clone(),
            dt,
            nominal_speed: params.nominal_speed,
            a,
            c,
            q,
            sigma,
            scale,
            phi,
            qd,
            h,
            rows,
            n_channels,
            p0,
            input_gain,
            inverse_mass,
        }
    }

    /// A covariance in scaled units converted to SI: S P̃ S.
    pub fn covariance_to_si(&self, p: &DMatrix<f64>) -> DMatrix<f64> {
        DMatrix::from_fn(N_STATES, N_STATES, |i, j| {
            p[(i, j)] * self.scale[i] * self.scale[j]
        })
    }

    /// Φ in SI: S Φ̃ S⁻¹.
    pub fn phi_si(&self) -> DMatrix<f64> {
        DMatrix::from_fn(N_STATES, N_STATES, |i, j| {
            self.phi[(i, j)] * self.scale[i] / self.scale[j]
        })
    }

    /// R_d in SI: σ² per sample, diagonal.
    pub fn rd_si(&self) -> DVector<f64> {
        self.sigma.map(|s| s * s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn van_loan_matches_quadrature() {
        // Q_d = ∫₀ᵀ e^{As} Q e^{Aᵀs} ds by Simpson's rule, Φ = e^{AT}.
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, -40.0, -0.8, 2.0, 0.0, 0.0, -0.5]);
        let q = DMatrix::from_diagonal(&DVector::from_row_slice(&[0.0, 2.0, 5.0]));
        let dt = 0.2;
        let (phi, qd) = van_loan(&a, &q, dt);
        assert!((&phi - (&a * dt).exp()).norm() < 1e-13);
        let n = 2000;
        let h = dt / n as f64;
        let integrand = |s: f64| {
            let e = (&a * s).exp();
            &e * &q * e.transpose()
        };
        let mut sum = integrand(0.0) + integrand(dt);
        for k in 1..n {
            sum += integrand(k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
        }
        let reference = sum * (h / 3.0);
        let rel = (&qd - &reference).norm() / reference.norm();
        assert!(rel < 1e-10, "relative error {rel:e}");
    }

    #[test]
    fn the_input_gain_is_the_integral_of_the_state_transition() {
        // Γ = ∫₀ᵀ e^{Aτ} dτ B by Simpson's rule; and A Γ = (Φ − I) B for any A.
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, -40.0, -0.8, 2.0, 0.0, 0.0, -0.5]);
        let b = DMatrix::from_row_slice(3, 2, &[0.0, 0.0, 1.5, 0.0, 0.0, -2.0]);
        let dt = 0.2;
        let gamma = input_gain(&a, &b, dt);
        let n = 2000;
        let h = dt / n as f64;
        let mut sum = DMatrix::identity(3, 3) + (&a * dt).exp();
        for k in 1..n {
            sum += (&a * (k as f64 * h)).exp() * if k % 2 == 1 { 4.0 } else { 2.0 };
        }
        let reference = sum * (h / 3.0) * &b;
        let rel = (&gamma - &reference).norm() / reference.norm();
        assert!(rel < 1e-10, "relative error {rel:e}");
        let identity = &a * &gamma - ((&a * dt).exp() - DMatrix::identity(3, 3)) * &b;
        assert!(identity.norm() < 1e-12 * b.norm());
    }

    #[test]
    fn full_state_rows_pick_one_state_each() {
        let d = FilterDesign::new(
            &VehicleParams::ward2011(),
            &Tuning::tuned_default(),
            SensorSet::FullState,
            &NoiseSigmas::default(),
            1e-3,
        );
        assert_eq!(d.rows.len(), 28);
        assert!(
            d.rows
                .iter()
                .enumerate()
                .all(|(i, r)| r.terms.len() == 1 && r.terms[0].0 == i)
        );
        // y_FF: scale 1 mm over σ 20 µm.
        assert!((d.rows[0].terms[0].1 - 50.0).abs() < 1e-9);
    }
}
