//! The linearised vehicle (creep coefficients at the Polach initial slope), its modes and its
//! linear critical speed.

use nalgebra::{Complex, DMatrix};

use crate::body::{Body, N_DOF, N_MECH, Wheelset};
use crate::params::VehicleParams;
use crate::polach::{ContactPatch, PolachParams};
use crate::suspension::{DofMatrix, SuspensionModel, mass_diagonal};

/// Index in the 28-state vector of the position of coordinate `dof`, and of its rate (+1).
fn state_of_dof(dof: usize) -> usize {
    let body = dof / 2;
    4 * body + 2 * (dof % 2)
}

/// Build the first-order state matrix (eq 55 layout) of M q̈ + C q̇ + K q = 0.
pub fn state_matrix_from(mass: &[f64; N_DOF], k: &DofMatrix, c: &DofMatrix) -> DMatrix<f64> {
    let mut a = DMatrix::zeros(N_MECH, N_MECH);
    for i in 0..N_DOF {
        let pi = state_of_dof(i);
        a[(pi, pi + 1)] = 1.0;
        for j in 0..N_DOF {
            let pj = state_of_dof(j);
            a[(pi + 1, pj)] = -k[(i, j)] / mass[i];
            a[(pi + 1, pj + 1)] = -c[(i, j)] / mass[i];
        }
    }
    a
}

/// Linear wheel–rail stiffness and damping added to the suspension's (per wheelset):
/// F = −2 f22 (ẏ/V − ψ) − (Wλ/l0) y,  M = −2 f11 l0 (l0 ψ̇/V + λ y/r0) + W l0 λ ψ.
pub fn wheel_rail_matrices(
    p: &VehicleParams,
    speed: f64,
    adhesion: &PolachParams,
) -> (DofMatrix, DofMatrix) {
    let (f11, f22) = ContactPatch::new(p).initial_slope(adhesion);
    let g = &p.geometry;
    let (l0, lambda, r0) = (g.half_contact_distance, g.conicity, g.rolling_radius);
    let w = p.axle_load();
    let mut k = DofMatrix::zeros();
    let mut c = DofMatrix::zeros();
    for ws in Wheelset::ALL {
        let b = ws.body();
        let (y, psi) = (b.dof_y(), b.dof_psi());
        k[(y, y)] += w * lambda / l0;
        k[(y, psi)] += -2.0 * f22;
        c[(y, y)] += 2.0 * f22 / speed;
        k[(psi, y)] += 2.0 * f11 * l0 * lambda / r0;
        k[(psi, psi)] += -w * l0 * lambda;
        c[(psi, psi)] += 2.0 * f11 * l0 * l0 / speed;
    }
    (k, c)
}

/// The linear steady state in a curve of constant curvature `kappa` (1/m, + left) and cant
/// `cant` (m, + right rail high) at `speed` (m/s), with the creep coefficients of `adhesion`
/// at zero creepage, no flange contact and the bump stops not reached: the 14 coordinates
/// relative to the track (y, ψ per body, `Body::dof_*` order). It solves K q = f with K the
/// suspension's and [`wheel_rail_matrices`]' stiffness, and f the cant-deficiency loads
/// −m a_cd, the curving offsets of the suspension (the centreline at x from the body centre
/// lies κ x²/2 aside with heading κ x) and the creep moment −2 f11 l0² κ of the curving term
/// of ξ_x. An independent check of the nonlinear curving simulation (`curving`).
pub fn steady_curving(
    p: &VehicleParams,
    speed: f64,
    kappa: f64,
    cant: f64,
    adhesion: &PolachParams,
) -> [f64; N_DOF] {
    let k_susp = SuspensionModel::new(p).stiffness_matrix();
    let (k_wr, _) = wheel_rail_matrices(p, speed, adhesion);
    let (f11, _) = ContactPatch::new(p).initial_slope(adhesion);
    let l0 = p.geometry.half_contact_distance;
    let a_cd =
        speed * speed * kappa - p.geometry.gravity * cant / (2.0 * crate::route::HALF_RAIL_SPAN);
    let mut q_track = nalgebra::SVector::<f64, N_DOF>::zeros();
    for b in Body::ALL {
        let x = p.body_x(b);
        q_track[b.dof_y()] = kappa * x * x / 2.0;
        q_track[b.dof_psi()] = kappa * x;
    }
    let mut f = -(k_susp * q_track);
    for b in Body::ALL {
        f[b.dof_y()] -= p.mass_and_inertia(b).0 * a_cd;
    }
    for w in Wheelset::ALL {
        f[w.body().dof_psi()] -= 2.0 * f11 * l0 * l0 * kappa;
    }
    let q = (k_susp + k_wr)
        .lu()
        .solve(&f)
        .expect("the curving stiffness is regular");
    std::array::from_fn(|i| q[i])
}

/// The linearised 28×28 state matrix at `speed` (m/s) with the creep coefficients of `adhesion`.
pub fn linear_state_matrix(p: &VehicleParams, speed: f64, adhesion: &PolachParams) -> DMatrix<f64> {
    let s = SuspensionModel::new(p);
    let (kw, cw) = wheel_rail_matrices(p, speed, adhesion);
    state_matrix_from(
        &mass_diagonal(p),
        &(s.stiffness_matrix() + kw),
        &(s.damping_matrix() + cw),
    )
}

/// One linear mode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mode {
    /// Eigenvalue λ (1/s).
    pub eigenvalue: Complex<f64>,
    /// Damped frequency Im λ / 2π (Hz).
    pub frequency_hz: f64,
    /// Damping ratio −Re λ / |λ| (dimensionless; negative means unstable).
    pub damping_ratio: f64,
    /// The body whose coordinates dominate the mode shape, and whether it is mainly yaw.
    pub dominant: (Body, bool),
}

/// The modes of the linear vehicle: one per conjugate pair (Im λ ≥ 0) and each real eigenvalue,
/// sorted by damping ratio (least damped first).
pub fn modes(p: &VehicleParams, speed: f64, adhesion: &PolachParams) -> Vec<Mode> {
    let a = linear_state_matrix(p, speed, adhesion);
    let eig = a.clone().complex_eigenvalues();
    let mut out: Vec<Mode> = eig
        .iter()
        .filter(|l| l.im >= 0.0)
        .map(|&l| Mode {
            eigenvalue: l,
            frequency_hz: l.im / (2.0 * std::f64::consts::PI),
            damping_ratio: if l.norm() > 0.0 {
                -l.re / l.norm()
            } else {
                0.0
            },
            dominant: dominant_body(&a, l),
        })
        .collect();
    out.sort_by(|x, y| x.damping_ratio.total_cmp(&y.damping_ratio));
    out
}

/// Which body's displacement dominates the eigenvector of `lambda` (by inverse iteration).
fn dominant_body(a: &DMatrix<f64>, lambda: Complex<f64>) -> (Body, bool) {
    let n = a.nrows();
    let shift = lambda + Complex::new(1e-6 * (1.0 + lambda.norm()), 0.0);
    let ac: DMatrix<Complex<f64>> =
        a.map(|v| Complex::new(v, 0.0)) - DMatrix::identity(n, n) * shift;
    let Some(lu) = Some(ac.lu()) else {
        return (Body::V, false);
    };
    let mut v = DMatrix::from_element(n, 1, Complex::new(1.0, 0.0));
    for _ in 0..3 {
        match lu.solve(&v) {
            Some(x) => {
                let norm = x.norm();
                if norm == 0.0 || !norm.is_finite() {
                    break;
                }
                v = x / Complex::new(norm, 0.0);
            }
            None => break,
        }
    }
    let mut best = (Body::V, false);
    let mut best_mag = -1.0;
    for b in Body::ALL {
        // Compare lateral displacement (m) with yaw times a 1 m lever.
        for (idx, is_yaw) in [(b.state_y(), false), (b.state_psi(), true)] {
            let m = v[idx].norm();
            if m > best_mag {
                best_mag = m;
                best = (b, is_yaw);
            }
        }
    }
    best
}

/// Largest real part of the eigenvalues at a speed (1/s).
pub fn max_real_part(p: &VehicleParams, speed: f64, adhesion: &PolachParams) -> f64 {
    linear_state_matrix(p, speed, adhesion)
        .complex_eigenvalues()
        .iter()
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Where the linear vehicle loses stability.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CriticalSpeed {
    /// Speed at which the least-damped mode's real part crosses zero (m/s).
    pub speed: f64,
    /// Frequency of that mode there, the hunting frequency (Hz).
    pub hunting_frequency_hz: f64,
}

/// Search [v_min, v_max] (m/s) for the lowest speed where the linear model becomes unstable:
/// a scan in 1 m/s steps, then bisection to 1e-4 m/s.
pub fn critical_speed(
    p: &VehicleParams,
    adhesion: &PolachParams,
    v_min: f64,
    v_max: f64,
) -> Option<CriticalSpeed> {
    let f = |v: f64| max_real_part(p, v, adhesion);
    let mut lo = v_min;
    if f(lo) > 0.0 {
        return None;
    }
    let mut hi = None;
    let mut v = v_min;
    while v < v_max {
        let next = (v + 1.0).min(v_max);
        if f(next) > 0.0 {
            lo = v;
            hi = Some(next);
            break;
        }
        v = next;
    }
    let mut hi = hi?;
    while hi - lo > 1e-4 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let speed = 0.5 * (lo + hi);
    let lead = modes(p, speed, adhesion)
        .into_iter()
        .next()
        .map(|m| m.frequency_hz)
        .unwrap_or(0.0);
    Some(CriticalSpeed {
        speed,
        hunting_frequency_hz: lead,
    })
}
