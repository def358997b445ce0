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
    /// F_x: longitudinal creep force of both wheels, the rail's on the wheelset, + forward
    /// (N); zero when the contact is lumped (no mean longitudinal creepage).
    pub longitudinal_force: f64,
    /// ξ̄_x = (Ω r_w − V)/V: mean longitudinal creepage, + in traction (0 when lumped).
    pub mean_creepage_x: f64,
    /// The wheels' dissipated power per metre rolled, Tγ = |F_x ξ_x| + |F_y ξ_y| (J/m), left
    /// and right (MODEL.md §13); zero when the contact is lumped.
    pub wear_number: [f64; 2],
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
        let base = self.without_creep(m, speed);
        let (xi_x, xi_y) = (base.creepage_x, base.creepage_y);
        let f_per_s = self.patch.force_per_creepage(xi_x, xi_y, speed, adhesion);
        WheelsetContact {
            creep_force: -2.0 * f_per_s * xi_y,
            creep_moment: -2.0 * self.half_contact_distance * f_per_s * xi_x,
            ..base
        }
    }

    /// The creepages and the gravitational and flange forces of a wheelset; no creep force
    /// (what the kinematics alone decide, whatever the adhesion).
    #[inline]
    pub fn without_creep(&self, m: &WheelsetMotion, speed: f64) -> WheelsetContact {
        let (xi_x, xi_y) = self.creepages(m, speed);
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
            creep_force: 0.0,
            creep_moment: 0.0,
            gravity_force: -(w_lambda / l0) * y_r,
            gravity_moment: w_lambda * l0 * psi_r,
            flange_force,
            longitudinal_force: 0.0,
            mean_creepage_x: 0.0,
            wear_number: [0.0; 2],
        }
    }

    /// All forces on a wheelset evaluated wheel by wheel, with a mean longitudinal creepage
    /// `mean_creepage` (+ traction) and the wheel loads `loads` (N, left and right; the Hertz
    /// semi-axes scale with Q^(1/3)). In the traction convention the left wheel's creepage is
    /// ξ̄_x + ξ_x and the right one's ξ̄_x − ξ_x, ξ_x the yaw/conicity term of
    /// [`ContactModel::creepages`] (MODEL.md §10 states them the other way round, which would
    /// turn the yaw creep moment's sign; see docs/corrections.md). Each wheel's longitudinal
    /// force is +(F/s) ξ, its lateral one −(F/s) ξ_y. With ξ̄_x = 0 and equal loads this is
    /// [`ContactModel::evaluate`].
    #[inline]
    pub fn evaluate_per_wheel(
        &self,
        m: &WheelsetMotion,
        speed: f64,
        mean_creepage: f64,
        loads: [f64; 2],
        adhesion: &PolachParams,
    ) -> WheelsetContact {
        let lumped = self.without_creep(m, speed);
        let (xi_x, xi_y) = (lumped.creepage_x, lumped.creepage_y);
        let l0 = self.half_contact_distance;
        let mut fx = [0.0; 2];
        let mut fy = 0.0;
        let mut wear = [0.0; 2];
        for (i, (xi, q)) in [
            (mean_creepage + xi_x, loads[0]),
            (mean_creepage - xi_x, loads[1]),
        ]
        .into_iter()
        .enumerate()
        {
            let patch = self.patch.at_load(q);
            let f_per_s = patch.force_per_creepage(xi, xi_y, speed, adhesion);
            fx[i] = f_per_s * xi;
            let fy_wheel = -f_per_s * xi_y;
            fy += fy_wheel;
            wear[i] = (fx[i] * xi).abs() + (fy_wheel * xi_y).abs();
        }
        WheelsetContact {
            creep_force: fy,
            // Left wheel at +l0, right at −l0: M = −y F_x summed.
            creep_moment: l0 * (fx[1] - fx[0]),
            longitudinal_force: fx[0] + fx[1],
            mean_creepage_x: mean_creepage,
            wear_number: wear,
            ..lumped
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::polach::AdhesionLevel;

    fn motion() -> WheelsetMotion {
        WheelsetMotion {
            y: 2e-3,
            ydot: 0.01,
            psi: -1e-3,
            psidot: 0.02,
            track_y: 5e-4,
            track_slope: 1e-4,
        }
    }

    #[test]
    fn wheel_by_wheel_without_mean_creepage_is_the_lumped_contact() {
        let p = VehicleParams::ward2011();
        let c = ContactModel::new(&p);
        let q = p.wheel_load();
        for level in AdhesionLevel::ALL {
            let adh = level.params();
            let lumped = c.evaluate(&motion(), 20.0, &adh);
            let wheels = c.evaluate_per_wheel(&motion(), 20.0, 0.0, [q, q], &adh);
            for (a, b) in [
                (lumped.creep_force, wheels.creep_force),
                (lumped.creep_moment, wheels.creep_moment),
            ] {
                assert!((a - b).abs() <= 1e-9 * a.abs().max(1.0), "{a} vs {b}");
            }
            assert!(wheels.longitudinal_force.abs() < 1e-9 * lumped.creep_moment.abs());
        }
    }

    #[test]
    fn braking_pulls_back_traction_pushes_on_and_the_loaded_wheel_carries_more() {
        let p = VehicleParams::ward2011();
        let c = ContactModel::new(&p);
        let q = p.wheel_load();
        let still = WheelsetMotion::default();
        let adh = AdhesionLevel::Dry.params();
        let braking = c.evaluate_per_wheel(&still, 20.0, -1e-3, [q, q], &adh);
        let traction = c.evaluate_per_wheel(&still, 20.0, 1e-3, [q, q], &adh);
        assert!(braking.longitudinal_force < 0.0 && traction.longitudinal_force > 0.0);
        assert!((braking.longitudinal_force + traction.longitudinal_force).abs() < 1e-9);
        assert!(
            braking.creep_moment.abs() < 1e-9,
            "no yaw from equal wheels"
        );
        // Deep in saturation the force follows the load: the heavier right wheel pulls more,
        // and its larger pull on the right yaws the wheelset (M = l0 (F_xR − F_xL)).
        let shifted = c.evaluate_per_wheel(&still, 20.0, -0.05, [0.8 * q, 1.2 * q], &adh);
        assert!(shifted.creep_moment < 0.0, "{}", shifted.creep_moment);
        // Tγ: |F_x ξ_x| per wheel.
        let w = braking.wear_number;
        assert!((w[0] - (braking.longitudinal_force / 2.0 * 1e-3).abs()).abs() < 1e-9);
    }
}
