//! The wear number Tγ of a wheelset (MODEL.md §13) from the estimates: the energy its two
//! contacts dissipate per metre rolled (J/m).
//!
//! Each wheel's creep force lies along its creepage (the model has no spin): the left wheel's
//! longitudinal creepage is ξ̄_x + ξ_x, the right's ξ̄_x − ξ_x (ξ_x the yaw and conicity term,
//! l0 (ψ̇ + V κ) / V + λ y / r0), both wheels' lateral one ξ_y = ẏ/V − ψ, and every product of a
//! force with its creepage has one sign. So the sum over the wheels of |F ξ| is, exactly,
//!
//! Tγ = F_x ξ̄_x − (M_c / l0) ξ_x − F_c ξ_y,
//!
//! with F_x the longitudinal force of both wheels, M_c = l0 (F_x,R − F_x,L) the creep yaw
//! moment and F_c the lateral creep force: the lumped force and moment the filter estimates
//! less their gravitational and flange parts, which the kinematics decide. No per-wheel split
//! of the forces is needed. What the estimator cannot know is the track's irregularity under
//! the wheelset (the truth's y − y_t): λ y_t / r0 is about 3e-4 of ξ_x per millimetre, small
//! against a curve's l0 κ (1.9e-3 at 400 m), not on straight track, where Tγ is well under
//! 1 J/m anyway. The model has no spin and no flange creep, so its Tγ in tight curves is low
//! (MODEL.md §13).
//!
//! Pure: numbers in, a number out.

use vehicle_model::contact::{ContactModel, WheelsetMotion};

/// What the wear number of one wheelset is made of.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WheelsetWear {
    /// The wheelset's motion relative to the design track (y, ẏ, ψ relative, ψ̇ relative).
    pub motion: WheelsetMotion,
    /// Forward speed V (m/s).
    pub speed: f64,
    /// The track's curvature under the wheelset (1/m).
    pub curvature: f64,
    /// The lumped lateral force F (creep + gravitational + flange, N).
    pub force: f64,
    /// The lumped yaw moment M (creep + gravitational, N m).
    pub moment: f64,
    /// F_x of both wheels (N, + forward).
    pub longitudinal_force: f64,
    /// ξ̄_x (+ traction).
    pub mean_creepage: f64,
}

/// Tγ of both wheels of the wheelset (J/m); NaN when an input is.
pub fn wear_number(contact: &ContactModel, w: &WheelsetWear) -> f64 {
    let mut motion = w.motion;
    // The longitudinal creepage takes the yaw rate in space: relative to the track plus V κ.
    motion.psidot += w.speed * w.curvature;
    let k = contact.without_creep(&motion, w.speed);
    let l0 = contact.half_contact_distance;
    let creep_force = w.force - k.gravity_force - k.flange_force;
    let creep_moment = w.moment - k.gravity_moment;
    w.longitudinal_force * w.mean_creepage
        - creep_moment / l0 * k.creepage_x
        - creep_force * k.creepage_y
}

#[cfg(test)]
mod tests {
    use super::*;
    use vehicle_model::contact::WheelsetMotion;
    use vehicle_model::{AdhesionLevel, VehicleParams};

    #[test]
    fn it_equals_the_contact_models_wheel_by_wheel_wear_number() {
        let p = VehicleParams::ward2011();
        let contact = ContactModel::new(&p);
        let adhesion = AdhesionLevel::Wet.params();
        let (speed, curvature) = (18.0, 1.0 / 600.0);
        // Curving in braking, unequal wheel loads, a flange near: every term of the identity.
        for (y, mean_creepage, loads) in [
            (-4e-3, -8e-4, [40e3, 38e3]),
            (2e-3, 1.5e-3, [36e3, 42e3]),
            (-9e-3, -2e-3, [45e3, 33e3]),
        ] {
            let motion = WheelsetMotion {
                y,
                ydot: 0.004,
                psi: -1.2e-3,
                psidot: 0.003,
                track_y: 0.0,
                track_slope: 0.0,
            };
            let mut in_space = motion;
            in_space.psidot += speed * curvature;
            let truth =
                contact.evaluate_per_wheel(&in_space, speed, mean_creepage, loads, &adhesion);
            let estimate = wear_number(
                &contact,
                &WheelsetWear {
                    motion,
                    speed,
                    curvature,
                    force: truth.lumped_force(),
                    moment: truth.lumped_moment(),
                    longitudinal_force: truth.longitudinal_force,
                    mean_creepage,
                },
            );
            let wheels = truth.wear_number[0] + truth.wear_number[1];
            assert!(wheels > 1.0, "{wheels} J/m");
            assert!(
                (estimate - wheels).abs() < 1e-9 * wheels,
                "{estimate} against {wheels} J/m"
            );
        }
    }
}
