//! The discrete algebraic Riccati equation of the filter (an independent check of the
//! per-frame recursion, and the steady state exported with the model).
//!
//! Prior form, in whitened units (R = I):
//! P = Φ P Φᵀ − Φ P Hᵀ (H P Hᵀ + I)⁻¹ H P Φᵀ + Q_d = Φ P (I + G P)⁻¹ Φᵀ + Q_d, G = HᵀH.
//! Solved by the structure-preserving doubling algorithm (quadratic convergence).

use nalgebra::DMatrix;

/// Why the DARE could not be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RiccatiError {
    /// A singular I + G H during doubling.
    #[error("singular matrix in the doubling iteration (the pair is not detectable?)")]
    Singular,
    /// No convergence in the iteration budget.
    #[error("no convergence after {0} doubling steps (unobservable unstable modes?)")]
    NoConvergence(usize),
}

/// Steady-state prior covariance by doubling.
pub fn steady_state_prior(
    phi: &DMatrix<f64>,
    qd: &DMatrix<f64>,
    h: &DMatrix<f64>,
) -> Result<DMatrix<f64>, RiccatiError> {
    let n = phi.nrows();
    let eye = DMatrix::<f64>::identity(n, n);
    let mut a = phi.transpose();
    let mut g = h.transpose() * h;
    let mut x = qd.clone();
    for k in 0..60 {
        let w = (&eye + &g * &x).lu();
        let w_a = w.solve(&a).ok_or(RiccatiError::Singular)?;
        let w_g = w.solve(&g).ok_or(RiccatiError::Singular)?;
        let a_next = &a * &w_a;
        let g_next = &g + &a * &w_g * a.transpose();
        let x_next = &x + a.transpose() * &x * &w_a;
        let change = (&x_next - &x).norm() / x_next.norm().max(f64::MIN_POSITIVE);
        a = a_next;
        g = 0.5 * (&g_next + g_next.transpose());
        x = 0.5 * (&x_next + x_next.transpose());
        if !change.is_finite() {
            return Err(RiccatiError::NoConvergence(k));
        }
        if change < 1e-15 {
            return Ok(x);
        }
    }
    Err(RiccatiError::NoConvergence(60))
}

/// One Riccati step from a prior P: the next prior.
pub fn riccati_step(
    p: &DMatrix<f64>,
    phi: &DMatrix<f64>,
    qd: &DMatrix<f64>,
    h: &DMatrix<f64>,
) -> DMatrix<f64> {
    let m = h.nrows();
    let s = h * p * h.transpose() + DMatrix::<f64>::identity(m, m);
    let ph = p * h.transpose();
    let k = s
        .cholesky()
        .map(|c| c.solve(&ph.transpose()).transpose())
        .unwrap_or_else(|| DMatrix::zeros(p.nrows(), m));
    let post = p - &k * ph.transpose();
    phi * post * phi.transpose() + qd
}

/// Relative residual ‖P − Ric(P)‖_F / ‖P‖_F of a prior covariance.
pub fn dare_residual(
    p: &DMatrix<f64>,
    phi: &DMatrix<f64>,
    qd: &DMatrix<f64>,
    h: &DMatrix<f64>,
) -> f64 {
    (p - riccati_step(p, phi, qd, h)).norm() / p.norm()
}

/// The posterior covariance P − P Hᵀ (H P Hᵀ + I)⁻¹ H P of a prior.
pub fn posterior(p: &DMatrix<f64>, h: &DMatrix<f64>) -> DMatrix<f64> {
    let m = h.nrows();
    let s = h * p * h.transpose() + DMatrix::<f64>::identity(m, m);
    let ph = p * h.transpose();
    match s.cholesky() {
        Some(c) => p - &ph * c.solve(&ph.transpose()),
        None => p.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn doubling_solves_a_scalar_dare() {
        // Scalar: p = a² p / (1 + p) + q with a = 0.9, q = 1 (h = 1).
        let (a, q) = (0.9f64, 1.0f64);
        let p = steady_state_prior(
            &DMatrix::from_element(1, 1, a),
            &DMatrix::from_element(1, 1, q),
            &DMatrix::from_element(1, 1, 1.0),
        )
        .unwrap()[(0, 0)];
        // p² + p(1 − a² − q) − q = 0
        let b = 1.0 - a * a - q;
        let exact = (-b + (b * b + 4.0 * q).sqrt()) / 2.0;
        assert!((p - exact).abs() < 1e-13, "{p} vs {exact}");
    }
}
