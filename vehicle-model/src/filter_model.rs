//! The continuous filter model of MODEL.md §8 (eq 39–48): the linear suspension, the wheelset
//! equations m_w ÿ = F + F_sy and I_w ψ̈ = M + M_sψ, and force states driven by noise.
//!
//! State order is eq 55: 28 mechanical states, then F_FF F_FR F_RF F_RR, then M_FF … M_RR.

use nalgebra::DMatrix;

use crate::body::{Body, N_MECH, N_WHEELSETS, Wheelset, mechanical_state_names};
use crate::linear::state_matrix_from;
use crate::params::VehicleParams;
use crate::sensors::{SensorSet, accelerometer_channel, gyro_channel};
use crate::suspension::{SuspensionModel, mass_diagonal};

/// Number of filter states.
pub const N_STATES: usize = N_MECH + 2 * N_WHEELSETS;

/// Index of the lumped lateral force F of a wheelset in the filter state.
pub const fn force_state(w: Wheelset) -> usize {
    N_MECH + w.index()
}

/// Index of the lumped yaw moment M of a wheelset in the filter state.
pub const fn moment_state(w: Wheelset) -> usize {
    N_MECH + N_WHEELSETS + w.index()
}

/// Names of the 36 filter states in eq 55 order.
pub fn state_names() -> Vec<String> {
    let mut n = mechanical_state_names();
    n.extend(Wheelset::ALL.map(|w| format!("F_{}", w.name())));
    n.extend(Wheelset::ALL.map(|w| format!("M_{}", w.name())));
    n
}

/// The continuous state matrix A (36×36, SI).
///
/// `force_time_constant`: `None` gives the paper's random-walk force states (Ḟ = Ṁ = 0 plus
/// noise, eq 47–48); `Some(τ)` first-order Gauss–Markov states Ḟ = −F/τ + w (τ in s).
pub fn continuous_state_matrix(
    p: &VehicleParams,
    force_time_constant: Option<f64>,
) -> DMatrix<f64> {
    let s = SuspensionModel::new(p);
    let mass = mass_diagonal(p);
    let mech = state_matrix_from(&mass, &s.stiffness_matrix(), &s.damping_matrix());
    let mut a = DMatrix::zeros(N_STATES, N_STATES);
    a.view_mut((0, 0), (N_MECH, N_MECH)).copy_from(&mech);
    for w in Wheelset::ALL {
        let b = w.body();
        a[(b.state_ydot(), force_state(w))] = 1.0 / mass[b.dof_y()];
        a[(b.state_psidot(), moment_state(w))] = 1.0 / mass[b.dof_psi()];
        if let Some(tau) = force_time_constant {
            a[(force_state(w), force_state(w))] = -1.0 / tau;
            a[(moment_state(w), moment_state(w))] = -1.0 / tau;
        }
    }
    a
}

/// The measurement matrix C (lateral channels × 36, SI) of a sensor set for the state matrix
/// `a`: one row per [`SensorSet::lateral_channels`], in channel order.
///
/// Full-state channels pick states. Inertial accelerometers measure ÿ, a row of A (which
/// includes the force states for the wheelsets); gyros measure ψ̇. The onboard set's
/// longitudinal channels are not the 36-state filter's measurements.
pub fn measurement_matrix(set: SensorSet, a: &DMatrix<f64>) -> DMatrix<f64> {
    let m = set.lateral_channels();
    let mut c = DMatrix::zeros(m, N_STATES);
    match set {
        SensorSet::FullState | SensorSet::FullStateOnboard => {
            for i in 0..N_MECH {
                c[(i, i)] = 1.0;
            }
        }
        SensorSet::Inertial | SensorSet::Onboard => {
            for b in Body::ALL {
                c.row_mut(accelerometer_channel(b))
                    .copy_from(&a.row(b.state_ydot()));
                c[(gyro_channel(b), b.state_psidot())] = 1.0;
            }
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wheelset_rows_take_the_lumped_forces() {
        let p = VehicleParams::ward2011();
        let a = continuous_state_matrix(&p, None);
        let w = Wheelset::RF;
        assert_eq!(
            a[(w.body().state_ydot(), force_state(w))],
            1.0 / p.inertia.m_w
        );
        assert_eq!(
            a[(w.body().state_psidot(), moment_state(w))],
            1.0 / p.inertia.i_w
        );
        // Force rows are zero for a random walk.
        assert!(a.rows(N_MECH, 8).iter().all(|&v| v == 0.0));
        let c = measurement_matrix(SensorSet::Inertial, &a);
        assert_eq!(
            c[(2 * Body::RF.index(), force_state(w))],
            1.0 / p.inertia.m_w
        );
        assert_eq!(state_names()[force_state(Wheelset::FR)], "F_FR");
        assert_eq!(state_names()[moment_state(Wheelset::RR)], "M_RR");
    }
}
