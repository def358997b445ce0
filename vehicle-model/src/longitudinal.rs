//! Traction, braking and wheel speeds (MODEL.md §10): the running resistance, each axle's
//! spin, the driver/ATO controller that follows the route's speed plan, traction control and
//! wheel slide protection per axle at the frame rate, and the brake hold at stops.

use crate::body::{N_WHEELSETS, Wheelset};

/// Davis running resistance R(V) = 800 + 20 V + 2.5 V² (N), acting against the motion; it
/// fades out below 0.1 m/s so that a train at rest is not pushed backwards.
pub fn running_resistance(v: f64) -> f64 {
    (800.0 + 20.0 * v.abs() + 2.5 * v * v) * (v / 0.1).tanh()
}

/// The traction and brake equipment (MODEL.md §10).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Equipment {
    /// Largest total traction force at the rim (N).
    pub max_traction: f64,
    /// Traction power at the rim (W).
    pub max_power: f64,
    /// Service braking (m/s²).
    pub service_brake: f64,
    /// Emergency braking (m/s²).
    pub emergency_brake: f64,
    /// Spin inertia of each axle (kg m²): trailer axles 120, the motored rear bogie's 1000
    /// (through the gear).
    pub spin_inertia: [f64; N_WHEELSETS],
    /// Which axles are motored.
    pub motored: [bool; N_WHEELSETS],
}

impl Equipment {
    /// MODEL.md §10: 40 kN, 500 kW, 0.9 and 1.2 m/s², brakes on all four axles, the rear
    /// bogie (RF, RR) motored.
    pub fn standard() -> Self {
        Equipment {
            max_traction: 40e3,
            max_power: 500e3,
            service_brake: 0.9,
            emergency_brake: 1.2,
            spin_inertia: Wheelset::ALL.map(|w| match w {
                Wheelset::RF | Wheelset::RR => 1000.0,
                _ => 120.0,
            }),
            motored: Wheelset::ALL.map(|w| matches!(w, Wheelset::RF | Wheelset::RR)),
        }
    }
}

impl Equipment {
    /// The mass the traction and brakes accelerate (kg): the vehicle's and the axles' spin
    /// inertia at the rim, m + Σ J / r0² (the geared motored axles add 34 % to ward2011's
    /// 32 t). The planner and the driver use it.
    pub fn effective_mass(&self, params: &crate::params::VehicleParams) -> f64 {
        let r0 = params.geometry.rolling_radius;
        params.total_mass() + self.spin_inertia.iter().sum::<f64>() / (r0 * r0)
    }
}

/// The speed below which creepages are divided by this floor instead of V (m/s): the spin
/// mode's rate 2 f11 r_w² / (J_w V) reaches about 16 000 s⁻¹ at 1 m/s on a trailer axle, past
/// RK4's stability limit at a 0.25 ms step; at 3 m/s it is 5 600 s⁻¹ (h λ = 1.4, stable).
/// Nobody judges adhesion below 5 m/s.
pub const CREEP_SPEED_FLOOR: f64 = 3.0;

/// The brake torque fades to zero as the wheel's rotation does, over this spin rate (rad/s):
/// a brake is friction, it holds a wheel but never turns it backwards.
pub const BRAKE_FRICTION_SPIN: f64 = 0.05;

/// The torque an axle's brake and motor apply at spin `omega` (N m, + traction): the motor's
/// torque as commanded, the brake's (`brake` ≥ 0, N m) against the rotation.
pub fn applied_torque(traction: f64, brake: f64, omega: f64) -> f64 {
    traction - brake * (omega / BRAKE_FRICTION_SPIN).tanh()
}

/// What the wheel slide protection (or traction control) of one axle is doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProtectionState {
    /// The demand passes.
    Apply,
    /// Slide or spin detected: the torque is dumped.
    Dump,
    /// Recovered: the torque ramps back to the demand.
    Reapply,
}

/// Wheel slide protection / traction control of one axle, stepped at the frame rate, as a
/// WSP valve does: dump when the slip exceeds [`Protection::SLIP_LIMIT`] (or the axle
/// decelerates faster than [`Protection::DECEL_LIMIT`] while braking), hold the dump until the
/// slip is below [`Protection::SLIP_RECOVERED`], then reapply over [`Protection::REAPPLY_S`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Protection {
    state: ProtectionState,
    /// Fraction of the demand let through (0–1).
    factor: f64,
}

impl Default for Protection {
    fn default() -> Self {
        Protection {
            state: ProtectionState::Apply,
            factor: 1.0,
        }
    }
}

impl Protection {
    /// Slip (|ξ̄_x|) at which the valve dumps.
    pub const SLIP_LIMIT: f64 = 0.10;
    /// Slip below which it reapplies.
    pub const SLIP_RECOVERED: f64 = 0.02;
    /// Axle deceleration at the rim that dumps while braking (m/s²).
    pub const DECEL_LIMIT: f64 = 4.0;
    /// Time to reapply the full demand (s).
    pub const REAPPLY_S: f64 = 0.5;

    /// Step once per frame of `period` (s) with the axle's slip |ξ̄_x| and its rim
    /// acceleration (m/s², + speeding up) while `braking` or in traction; the fraction of the
    /// demand to let through until the next frame.
    pub fn step(&mut self, slip: f64, rim_accel: f64, braking: bool, period: f64) -> f64 {
        let sliding = slip > Self::SLIP_LIMIT || (braking && rim_accel < -Self::DECEL_LIMIT);
        self.state = match self.state {
            ProtectionState::Apply | ProtectionState::Reapply if sliding => ProtectionState::Dump,
            ProtectionState::Dump if slip < Self::SLIP_RECOVERED => ProtectionState::Reapply,
            s => s,
        };
        self.factor = match self.state {
            ProtectionState::Dump => 0.0,
            ProtectionState::Reapply => {
                let f = (self.factor + period / Self::REAPPLY_S).min(1.0);
                if f >= 1.0 {
                    self.state = ProtectionState::Apply;
                }
                f
            }
            ProtectionState::Apply => 1.0,
        };
        self.factor
    }

    /// The valve is dumping or reapplying.
    pub fn active(&self) -> bool {
        self.state != ProtectionState::Apply
    }

    /// Its state.
    pub fn state(&self) -> ProtectionState {
        self.state
    }
}

/// The axle torques commanded for one frame (N m): the motor's (+) and the brake's (≥ 0),
/// after WSP.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AxleCommand {
    /// Motor torque (N m, + forward).
    pub traction: [f64; N_WHEELSETS],
    /// Brake torque magnitude (N m).
    pub brake: [f64; N_WHEELSETS],
    /// WSP or traction control active per axle.
    pub protection_active: [bool; N_WHEELSETS],
}

impl AxleCommand {
    /// The signed command per axle as the controllers know it (+ traction, − brake).
    pub fn signed(&self) -> [f64; N_WHEELSETS] {
        std::array::from_fn(|i| self.traction[i] - self.brake[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_valve_dumps_on_a_slide_holds_and_reapplies_over_half_a_second() {
        let mut p = Protection::default();
        assert_eq!(p.step(0.001, -1.0, true, 1e-3), 1.0);
        assert_eq!(p.step(0.15, -1.0, true, 1e-3), 0.0, "slip past 0.1 dumps");
        assert_eq!(p.step(0.05, 2.0, true, 1e-3), 0.0, "held until recovered");
        let f = p.step(0.01, 2.0, true, 1e-3);
        assert!((f - 0.002).abs() < 1e-12 && p.active());
        let mut last = f;
        for _ in 0..600 {
            last = p.step(0.001, 0.0, true, 1e-3);
        }
        assert_eq!(last, 1.0);
        assert!(!p.active());
        // A fast deceleration dumps while braking, not in traction.
        let mut q = Protection::default();
        assert_eq!(q.step(0.01, -5.0, false, 1e-3), 1.0);
        assert_eq!(q.step(0.01, -5.0, true, 1e-3), 0.0);
    }

    #[test]
    fn resistance_opposes_motion_and_vanishes_at_rest() {
        assert_eq!(running_resistance(0.0), 0.0);
        assert!((running_resistance(20.0) - (800.0 + 400.0 + 1000.0)).abs() < 1e-6);
        assert!(running_resistance(-1.0) < 0.0);
        // A brake at rest holds but does not turn the wheel.
        assert_eq!(applied_torque(0.0, 5e3, 0.0), 0.0);
        assert!(applied_torque(0.0, 5e3, 10.0) < -4.99e3);
    }
}
