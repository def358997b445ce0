//! Wheel–rail forces of one wheelset (truth model only, MODEL.md §4): Polach creep forces
//! lumped over both wheels, gravitational stiffness and the flange spring.

use crate::body::Wheelset;
use crate::params::VehicleParams;
use crate::polach::{ContactPatch, PolachParams};

/// Kinematics of one wheelset relative to the track.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WheelsetMotion {
    /// y_w: lateral displacement (m).
    pub y: f64,
    /// ẏ_w: lateral velocity (m/s).
    pub ydot: f64,
    /// ψ_w: yaw angle (rad).
    pub psi: f64,
    /// ψ̇_w: yaw rate (rad/s).
    pub psidot: f64,
    /// y_t: track alignment at the wheelset (m).
    pub track_y: f64,
    /// dy_t/dx: track alignment slope at the wheelset (rad).
    pub track_slope: f64,
}

impl WheelsetMotion {
    /// The motion of wheelset `w` in the mechanical states `x` (eq 55 order, SI), on a
    /// perfectly aligned track (`track_y` and `track_slope` 0).
    #[inline]
    pub fn of_state(x: &[f64], w: Wheelset) -> Self {
        let b = w.body();
        WheelsetMotion {
            y: x[b.state_y()],
            ydot: x[b.state_ydot()],
            psi: x[b.state_psi()],
            psidot: x[b.state_psidot()],
            track_y: 0.0,
            track_slope: 0.0,
        }
    }
}

/// The forces on one wheelset and the creepages that produced them.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WheelsetContact {
    /// ξ_x = l0 ψ̇/V + λ y_r/r0: longitudinal creepage of the right wheel (left is −ξ_x).
    pub creepage_x: f64,
    /// ξ_y = ẏ/V − ψ: lateral creepage of both wheels.
    pub creepage_y: f64,
    /// Lumped lateral creep force of both wheels (N).
    pub creep_force: f64,
    /// Lumped yaw creep moment of both wheels (N m).
    pub creep_moment: f64,
    /// Gravitational stiffness force −(W λ / l0) y_r (N).
    pub gravity_force: f64,
    /// Gravitational yaw moment +W l0 λ ψ_r (N m).
    pub gravity_moment: f64,
    /// Flange contact force (N); zero inside the clearance.
    pub flange_force: f64,
}

impl WheelsetContact {
    /// F: the lumped lateral force the filter estimates (creep + gravitational + flange, N).
    pub fn lumped_force(&self) -> f64 {
        self.creep_force + self.gravity_force + self.flange_force
    }

    /// M: the lumped yaw moment the filter estimates (creep + gravitational, N m).
    pub fn lumped_moment(&self) -> f64 {
        self.creep_moment + self.gravity_moment
    }
}

/// Contact constants of one vehicle, derived once from the parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactModel {
    /// Contact patch for the Polach law.
    pub patch: ContactPatch,
    /// λ: conicity.
    pub conicity: f64,
    /// r0: rolling radius (m).
    pub rolling_radius: f64,
    /// l0: half contact distance (m).
    pub half_contact_distance: f64,
    /// W: axle load (N).
    pub axle_load: f64,
    /// δ_f: flangeway clearance (m).
    pub flange_clearance: f64,
    /// k_f: flange stiffness (N/m).
    pub flange_stiffness: f64,
}

impl ContactModel {
    /// From the vehicle parameters.
    pub fn new(p: &VehicleParams) -> Self {
        ContactModel {
            patch: ContactPatch::new(p),
            conicity: p.geometry.conicity,
            rolling_radius: p.geometry.rolling_radius,
            half_contact_distance: p.geometry.half_contact_distance,
            axle_load: p.axle_load(),
            flange_clearance: p.flange.clearance,
            flange_stiffness: p.flange.stiffness,
        }
    }

    /// Creepages (ξ_x, ξ_y) of a wheelset at forward speed `speed` (m/s).
    #[inline]
    pub fn creepages(&self, m: &WheelsetMotion, speed: f64) -> (f64, f64) {
        let y_r = m.y - m.track_y;
        let xi_x = self.half_contact_distance * m.psidot / speed
            + self.conicity * y_r / self.rolling_radius;
        let xi_y = m.ydot / speed - m.psi;
        (xi_x, xi_y)
    }

    /// All forces on a wheelset.
    #[inline]
    pub fn evaluate(
        &self,
        m: &WheelsetMotion,
        speed: f64,
        adhesion: &PolachParams,
    ) -> WheelsetContact {
        let (xi_x, xi_y) = self.creepages(m, speed);
        let f_per_s = self.patch.force_per_creepage(xi_x, xi_y, speed, adhesion);
        let l0 = self.half_contact_distance;
        let y_r = m.y - m.track_y;
        let psi_r = m.psi - m.track_slope;
        let w_lambda = self.axle_load * self.conicity;
        let excess = y_r.abs() - self.flange_clearance;
        let flange_force = if excess > 0.0 {
            -self.flange_stiffness * excess * y_r.signum()
        } else {
            0.0
        };
        WheelsetContact {
            creepage_x: xi_x,
            creepage_y: xi_y,
            creep_force: -2.0 * f_per_s * xi_y,
            creep_moment: -2.0 * l0 * f_per_s * xi_x,
            gravity_force: -(w_lambda / l0) * y_r,
            gravity_moment: w_lambda * l0 * psi_r,
            flange_force,
        }
    }
}
