//! Suspension assembled from its spring/damper elements (MODEL.md §3).
//!
//! Every element is a linear deflection `d = eᵀ q` of the 14 coordinates
//! q = [y_FF ψ_FF y_FR ψ_FR … y_V ψ_V] with a stiffness k and a damping f. Its potential energy
//! ½ k d² gives the stiffness matrix contribution k e eᵀ and the generalised force −(k d + f ḋ) e,
//! so the matrices are symmetric and the internal forces balance by construction. The same element
//! list drives both the assembled matrices (linear and filter models) and the fast force
//! evaluation in the simulator.

use nalgebra::SMatrix;

use crate::body::{Body, N_DOF, Wheelset};
use crate::params::VehicleParams;

/// A 14×14 matrix over the coordinates q.
pub type DofMatrix = SMatrix<f64, N_DOF, N_DOF>;

/// One spring/damper: deflection d = Σ coef·q\[index\] (at most three terms).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Element {
    /// What the element is, for reports.
    pub name: &'static str,
    /// (coordinate index, coefficient) pairs of the deflection.
    pub terms: [(usize, f64); 3],
    /// Number of used entries of `terms`.
    pub len: usize,
    /// Stiffness (N/m or N m/rad).
    pub stiffness: f64,
    /// Damping (N s/m or N m s/rad).
    pub damping: f64,
}

impl Element {
    fn new(name: &'static str, terms: &[(usize, f64)], stiffness: f64, damping: f64) -> Self {
        let mut t = [(0, 0.0); 3];
        t[..terms.len()].copy_from_slice(terms);
        Element {
            name,
            terms: t,
            len: terms.len(),
            stiffness,
            damping,
        }
    }

    /// The used (index, coefficient) terms.
    pub fn terms(&self) -> &[(usize, f64)] {
        &self.terms[..self.len]
    }

    /// Deflection eᵀ v of a coordinate (or coordinate-rate) vector.
    #[inline]
    pub fn deflection(&self, v: &[f64; N_DOF]) -> f64 {
        self.terms().iter().map(|&(i, c)| c * v[i]).sum()
    }
}

/// The suspension of one vehicle: its 12 elements.
#[derive(Clone, Debug, PartialEq)]
pub struct SuspensionModel {
    elements: Vec<Element>,
}

impl SuspensionModel {
    /// Build the element list from the parameters.
    pub fn new(p: &VehicleParams) -> Self {
        let s = &p.suspension;
        let l = p.geometry.semi_wheelbase;
        let c = p.geometry.bogie_semi_spacing;
        let mut elements = Vec::with_capacity(12);
        for w in Wheelset::ALL {
            let wb = w.body();
            let bogie = w.bogie();
            let sj = w.axle_sign();
            // d_y = y_w − y_b − s_j L ψ_b
            elements.push(Element::new(
                "primary lateral",
                &[
                    (wb.dof_y(), 1.0),
                    (bogie.dof_y(), -1.0),
                    (bogie.dof_psi(), -sj * l),
                ],
                s.k_y1,
                s.f_y1,
            ));
            // d_ψ = ψ_w − ψ_b
            elements.push(Element::new(
                "primary yaw",
                &[(wb.dof_psi(), 1.0), (bogie.dof_psi(), -1.0)],
                s.k_psi1,
                s.f_psi1,
            ));
        }
        for (bogie, si) in [(Body::BF, 1.0), (Body::BR, -1.0)] {
            // d_2 = y_b − y_v − s_i c ψ_v
            elements.push(Element::new(
                SECONDARY_LATERAL,
                &[
                    (bogie.dof_y(), 1.0),
                    (Body::V.dof_y(), -1.0),
                    (Body::V.dof_psi(), -si * c),
                ],
                s.k_y2,
                s.f_y2,
            ));
            // secondary yaw: ψ_b − ψ_v
            elements.push(Element::new(
                "secondary yaw",
                &[(bogie.dof_psi(), 1.0), (Body::V.dof_psi(), -1.0)],
                s.k_psi2,
                s.f_psi2,
            ));
        }
        SuspensionModel { elements }
    }

    /// The elements.
    pub fn elements(&self) -> &[Element] {
        &self.elements
    }

    /// Stiffness matrix K (N/m, N/rad, N m/m, N m/rad): generalised force −K q.
    pub fn stiffness_matrix(&self) -> DofMatrix {
        self.assemble(|e| e.stiffness)
    }

    /// Damping matrix C (same units per second): generalised force −C q̇.
    pub fn damping_matrix(&self) -> DofMatrix {
        self.assemble(|e| e.damping)
    }

    fn assemble(&self, coef: impl Fn(&Element) -> f64) -> DofMatrix {
        let mut m = DofMatrix::zeros();
        for e in &self.elements {
            let k = coef(e);
            for &(i, ci) in e.terms() {
                for &(j, cj) in e.terms() {
                    m[(i, j)] += k * ci * cj;
                }
            }
        }
        m
    }

    /// Generalised suspension forces −K q − C q̇ (N on y coordinates, N m on ψ coordinates),
    /// added into `out`.
    #[inline]
    pub fn add_forces(&self, q: &[f64; N_DOF], qdot: &[f64; N_DOF], out: &mut [f64; N_DOF]) {
        for e in &self.elements {
            let f = e.stiffness * e.deflection(q) + e.damping * e.deflection(qdot);
            for &(i, c) in e.terms() {
                out[i] -= f * c;
            }
        }
    }
}

impl SuspensionModel {
    /// The secondary lateral elements, which meet the bump stops.
    pub fn bump_stop_elements(&self) -> impl Iterator<Item = &Element> {
        self.elements.iter().filter(|e| e.name == SECONDARY_LATERAL)
    }

    /// The secondary lateral bump stops: beyond a free play of ±`play` (m) of the secondary
    /// lateral deflection, a spring of `stiffness` (N/m), its forces added into `out`.
    #[inline]
    pub fn add_bump_stop_forces(
        &self,
        q: &[f64; N_DOF],
        play: f64,
        stiffness: f64,
        out: &mut [f64; N_DOF],
    ) {
        for e in self.elements.iter().filter(|e| e.name == SECONDARY_LATERAL) {
            let d = e.deflection(q);
            let excess = d.abs() - play;
            if excess > 0.0 {
                let f = stiffness * excess * d.signum();
                for &(i, c) in e.terms() {
                    out[i] -= f * c;
                }
            }
        }
    }
}

/// The name of the secondary lateral elements.
const SECONDARY_LATERAL: &str = "secondary lateral";

/// The diagonal mass matrix: m on y coordinates (kg), I on ψ coordinates (kg m²).
pub fn mass_diagonal(p: &VehicleParams) -> [f64; N_DOF] {
    let mut m = [0.0; N_DOF];
    for b in Body::ALL {
        let (mass, inertia) = p.mass_and_inertia(b);
        m[b.dof_y()] = mass;
        m[b.dof_psi()] = inertia;
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random_q(rng: &mut impl Rng) -> [f64; N_DOF] {
        let mut q = [0.0; N_DOF];
        for v in &mut q {
            *v = rng.random_range(-0.01..0.01);
        }
        q
    }

    fn params_with_all_dampers() -> VehicleParams {
        let mut p = VehicleParams::ward2011();
        p.suspension.f_y1 = 1e4;
        p.suspension.f_psi1 = 2e3;
        p.suspension.k_psi2 = 1e5;
        p.suspension.f_psi2 = 3e4;
        p
    }

    #[test]
    fn matrices_are_symmetric() {
        let s = SuspensionModel::new(&params_with_all_dampers());
        for m in [s.stiffness_matrix(), s.damping_matrix()] {
            assert!(m.norm() > 0.0);
            assert!((m - m.transpose()).norm() <= 1e-12 * m.norm());
        }
    }

    #[test]
    fn matches_paper_primary_force_eq15() {
        // F_syFF = k_y1 (y_BF + L ψ_BF − y_FF): the force on the front wheelset.
        let p = VehicleParams::ward2011();
        let s = SuspensionModel::new(&p);
        let mut q = [0.0; N_DOF];
        q[Body::FF.dof_y()] = 1e-3;
        q[Body::BF.dof_y()] = 4e-4;
        q[Body::BF.dof_psi()] = 2e-4;
        let mut f = [0.0; N_DOF];
        s.add_forces(&q, &[0.0; N_DOF], &mut f);
        let l = p.geometry.semi_wheelbase;
        let expected = p.suspension.k_y1 * (4e-4 + l * 2e-4 - 1e-3);
        assert!((f[Body::FF.dof_y()] - expected).abs() < 1e-9 * expected.abs());
    }

    #[test]
    fn internal_forces_and_moments_balance() {
        let p = params_with_all_dampers();
        let s = SuspensionModel::new(&p);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..100 {
            let q = random_q(&mut rng);
            let qd = random_q(&mut rng);
            let mut f = [0.0; N_DOF];
            s.add_forces(&q, &qd, &mut f);
            let scale: f64 = f.iter().map(|v| v.abs()).sum();
            let sum_force: f64 = Body::ALL.iter().map(|b| f[b.dof_y()]).sum();
            // Moment about the body centre: body moments plus x × lateral force.
            let sum_moment: f64 = Body::ALL
                .iter()
                .map(|&b| f[b.dof_psi()] + p.body_x(b) * f[b.dof_y()])
                .sum();
            assert!(sum_force.abs() <= 1e-12 * scale, "force sum {sum_force}");
            assert!(sum_moment.abs() <= 1e-11 * scale, "moment sum {sum_moment}");
        }
    }

    #[test]
    fn rigid_motion_deflects_nothing() {
        let p = params_with_all_dampers();
        let s = SuspensionModel::new(&p);
        let k = s.stiffness_matrix();
        // Rigid lateral translation and rigid yaw about the body centre.
        let mut shift = nalgebra::SVector::<f64, N_DOF>::zeros();
        let mut yaw = nalgebra::SVector::<f64, N_DOF>::zeros();
        for b in Body::ALL {
            shift[b.dof_y()] = 1.0;
            yaw[b.dof_y()] = p.body_x(b);
            yaw[b.dof_psi()] = 1.0;
        }
        assert!((k * shift).norm() < 1e-6 * k.norm());
        assert!((k * yaw).norm() < 1e-6 * k.norm());
    }
}
