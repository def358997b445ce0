//! Observability of the filter model for a set of measurement rows, in scaled units.
//!
//! The observability Gramian over a horizon N·T, W = Σ_{k<N} (Φᵀ)ᵏ H̃ᵀ H̃ Φᵏ, is built by
//! doubling (W₂ₙ = Wₙ + (Φⁿ)ᵀ Wₙ Φⁿ). Its eigenvalues measure how much the measurements over
//! the horizon tell about each direction of the (scaled) state: a direction whose eigenvalue
//! is below `tolerance` × the largest is unobservable. The eigenvectors of those directions
//! are named by their dominant states.

use nalgebra::DMatrix;
use vehicle_model::filter_model::{N_STATES, state_names};

use crate::design::FilterDesign;
use crate::riccati;

/// One direction of the state space.
#[derive(Clone, Debug, PartialEq)]
pub struct Direction {
    /// Gramian eigenvalue relative to the largest.
    pub relative_information: f64,
    /// The states that make up the direction (name, component), largest first.
    pub states: Vec<(String, f64)>,
}

/// What the measurements can and cannot tell.
#[derive(Clone, Debug, PartialEq)]
pub struct ObservabilityReport {
    /// Number of states.
    pub n: usize,
    /// Rank of the Gramian at the tolerance.
    pub rank: usize,
    /// Relative tolerance used.
    pub tolerance: f64,
    /// Horizon of the Gramian (s).
    pub horizon_s: f64,
    /// The unobservable directions.
    pub unobservable: Vec<Direction>,
    /// Steady-state posterior σ of F_FF … F_RR (N) and M_FF … M_RR (N m); `None` when the
    /// Riccati equation has no stabilising solution (unobservable unstable modes).
    pub steady_sd: Option<[f64; 8]>,
}

/// Analyse `design` using only its measurement rows `rows` (indices into `design.rows`).
pub fn analyse(
    design: &FilterDesign,
    rows: &[usize],
    horizon_s: f64,
    tolerance: f64,
) -> ObservabilityReport {
    let h = DMatrix::from_fn(rows.len(), N_STATES, |i, j| design.h[(rows[i], j)]);
    let mut w = h.transpose() * &h;
    let mut phi_n = design.phi.clone();
    let steps = (horizon_s / design.dt).max(1.0).log2().ceil() as usize;
    for _ in 0..steps {
        w = &w + phi_n.transpose() * &w * &phi_n;
        w = 0.5 * (&w + w.transpose());
        phi_n = &phi_n * &phi_n;
    }
    let eig = w.symmetric_eigen();
    let max = eig
        .eigenvalues
        .iter()
        .copied()
        .fold(0.0f64, f64::max)
        .max(f64::MIN_POSITIVE);
    let names = state_names();
    let mut order: Vec<usize> = (0..N_STATES).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let mut unobservable = Vec::new();
    for &k in &order {
        let rel = eig.eigenvalues[k].max(0.0) / max;
        if rel >= tolerance {
            break;
        }
        let v = eig.eigenvectors.column(k);
        let vmax = v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let mut states: Vec<(String, f64)> = (0..N_STATES)
            .filter(|&i| v[i].abs() >= 0.25 * vmax)
            .map(|i| (names[i].clone(), v[i] / vmax))
            .collect();
        states.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
        unobservable.push(Direction {
            relative_information: rel,
            states,
        });
    }
    let steady_sd = riccati::steady_state_prior(&design.phi, &design.qd, &h)
        .ok()
        .map(|p| {
            let post = riccati::posterior(&p, &h);
            std::array::from_fn(|k| {
                let i = N_STATES - 8 + k;
                post[(i, i)].max(0.0).sqrt() * design.scale[i]
            })
        });
    ObservabilityReport {
        n: N_STATES,
        rank: N_STATES - unobservable.len(),
        tolerance,
        horizon_s,
        unobservable,
        steady_sd,
    }
}
