//! The longitudinal channels of the `onboard` sensor set (MODEL.md §11): per axle a
//! wheel-speed tachometer, the commanded torque as the controllers know it and the WSP flag;
//! a ground-speed radar, a longitudinal accelerometer on the body and the odometry position.
//!
//! Each of these sensors has a seeded error the estimator must not assume away
//! ([`SensorErrors`]): a torque gain error per axle (pad friction and gear efficiency vary),
//! a radar scale error, and the odometer's drift with the axle's true radius between
//! position fixes.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::body::{N_BODIES, N_WHEELSETS, Wheelset};

/// First longitudinal channel: after the 14 lateral/yaw channels of the inertial set.
const FIRST: usize = 2 * N_BODIES;

/// Channel of axle `w`'s tachometer (rad/s).
pub const fn omega_channel(w: Wheelset) -> usize {
    FIRST + w.index()
}

/// Channel of axle `w`'s commanded torque after WSP (N m, + traction, − brake).
pub const fn torque_channel(w: Wheelset) -> usize {
    FIRST + N_WHEELSETS + w.index()
}

/// Channel of axle `w`'s WSP / traction-control flag (1 active, 0 not).
pub const fn wsp_channel(w: Wheelset) -> usize {
    FIRST + 2 * N_WHEELSETS + w.index()
}

/// Channel of the ground-speed radar (m/s).
pub const GROUND_SPEED_CHANNEL: usize = FIRST + 3 * N_WHEELSETS;
/// Channel of the body's longitudinal accelerometer (m/s², + forward).
pub const LONGITUDINAL_ACCELERATION_CHANNEL: usize = GROUND_SPEED_CHANNEL + 1;
/// Channel of the odometry position (m, the route's position coordinate).
pub const ODOMETRY_CHANNEL: usize = GROUND_SPEED_CHANNEL + 2;
/// Number of channels of the `onboard` set.
pub const N_ONBOARD_CHANNELS: usize = ODOMETRY_CHANNEL + 1;
/// Number of longitudinal channels (after the lateral ones, in the onboard and
/// full-state-onboard sets).
pub const N_LONGITUDINAL_CHANNELS: usize = N_ONBOARD_CHANNELS - FIRST;

/// Largest seeded gain error of an axle's torque reading (MODEL.md §11: ±15 %).
pub const TORQUE_GAIN_ERROR: f64 = 0.15;
/// Largest seeded scale error of the ground-speed radar (MODEL.md §11: ±0.5 %).
pub const RADAR_SCALE_ERROR: f64 = 0.005;
/// Distance between position fixes (balises) (m).
pub const BALISE_SPACING: f64 = 1000.0;
/// The axle whose tachometer the odometer integrates: the leading trailer axle.
pub const ODOMETER_AXLE: Wheelset = Wheelset::FF;

/// The seeded errors of one vehicle's sensors, fixed for a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorErrors {
    /// Each axle's torque reading is (1 + e) × the command the axle really gets.
    pub torque_gain: [f64; N_WHEELSETS],
    /// The radar reads (1 + e) × the ground speed.
    pub radar_scale: f64,
}

impl SensorErrors {
    /// Uniform draws within ±[`TORQUE_GAIN_ERROR`] and ±[`RADAR_SCALE_ERROR`] from `rng`.
    pub fn draw(rng: &mut impl Rng) -> Self {
        SensorErrors {
            torque_gain: std::array::from_fn(|_| {
                rng.random_range(-TORQUE_GAIN_ERROR..=TORQUE_GAIN_ERROR)
            }),
            radar_scale: rng.random_range(-RADAR_SCALE_ERROR..=RADAR_SCALE_ERROR),
        }
    }

    /// No errors (a reference run).
    pub fn none() -> Self {
        SensorErrors {
            torque_gain: [0.0; N_WHEELSETS],
            radar_scale: 0.0,
        }
    }
}

/// What the longitudinal sensors sense at a frame: the true state, noise-free.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LongitudinalState {
    /// Each axle's spin Ω (rad/s).
    pub omega: [f64; N_WHEELSETS],
    /// Each axle's torque command after WSP (N m, + traction, − brake).
    pub command: [f64; N_WHEELSETS],
    /// Each axle's WSP or traction control active.
    pub protection_active: [bool; N_WHEELSETS],
    /// Forward speed V (m/s).
    pub speed: f64,
    /// V̇ (m/s²).
    pub acceleration: f64,
    /// Gradient (+ uphill, rise over run).
    pub gradient: f64,
}

/// The odometer: the odometer axle's tachometer at the nominal radius, integrated, and reset
/// to a position fix (σ [`OnboardSensors::balise_sd`]) every [`BALISE_SPACING`] of the true
/// distance travelled. Between fixes it drifts by the radius error (up to ±1 %) and by the
/// axle's creepage (much more when it slides).
#[derive(Clone, Debug)]
struct Odometer {
    distance: f64,
    next_fix: f64,
}

/// The longitudinal sensors of one vehicle.
#[derive(Clone, Debug)]
pub struct OnboardSensors {
    errors: SensorErrors,
    odometer: Odometer,
    nominal_radius: f64,
    gravity: f64,
    balise_sd: f64,
    fixes: ChaCha8Rng,
}

impl OnboardSensors {
    /// Sensors with these `errors`, the nominal rolling radius r0 (m) and gravity g (m/s²);
    /// the position fixes' noise σ `balise_sd` (m) is drawn from `seed`'s own stream.
    pub fn new(
        errors: SensorErrors,
        nominal_radius: f64,
        gravity: f64,
        balise_sd: f64,
        seed: u64,
    ) -> Self {
        let mut fixes = ChaCha8Rng::seed_from_u64(seed);
        fixes.set_stream(4);
        OnboardSensors {
            errors,
            odometer: Odometer {
                distance: 0.0,
                next_fix: BALISE_SPACING,
            },
            nominal_radius,
            gravity,
            balise_sd,
            fixes,
        }
    }

    /// The seeded errors.
    pub fn errors(&self) -> &SensorErrors {
        &self.errors
    }

    /// The odometer's distance from the start (m).
    pub fn odometer_distance(&self) -> f64 {
        self.odometer.distance
    }

    /// Noise-free readings into the channels of this module moved by `offset`
    /// ([`crate::SensorSet::longitudinal_offset`]: 0 for the onboard set), the odometry
    /// channel the odometer's distance (the caller maps it to a route position).
    pub fn read(&self, x: &LongitudinalState, out: &mut [f64], offset: usize) {
        for w in Wheelset::ALL {
            let i = w.index();
            out[omega_channel(w) + offset] = x.omega[i];
            out[torque_channel(w) + offset] = (1.0 + self.errors.torque_gain[i]) * x.command[i];
            out[wsp_channel(w) + offset] = if x.protection_active[i] { 1.0 } else { 0.0 };
        }
        out[GROUND_SPEED_CHANNEL + offset] = (1.0 + self.errors.radar_scale) * x.speed;
        out[LONGITUDINAL_ACCELERATION_CHANNEL + offset] =
            x.acceleration + self.gravity * x.gradient;
        out[ODOMETRY_CHANNEL + offset] = self.odometer.distance;
    }

    /// Advance the odometer over a frame of `period` (s) in which the odometer axle turned
    /// from `omega0` to `omega1` (rad/s) and the vehicle reached the true distance
    /// `distance` (m): a fix when it passed the next balise.
    pub fn advance(&mut self, omega0: f64, omega1: f64, period: f64, distance: f64) {
        let o = &mut self.odometer;
        o.distance += 0.5 * (omega0 + omega1) * self.nominal_radius * period;
        if distance >= o.next_fix {
            let z: f64 = StandardNormal.sample(&mut self.fixes);
            o.distance = distance + self.balise_sd * z;
            while o.next_fix <= distance {
                o.next_fix += BALISE_SPACING;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_channels_follow_the_inertial_set_without_gaps() {
        let mut all: Vec<usize> = Wheelset::ALL
            .iter()
            .flat_map(|&w| [omega_channel(w), torque_channel(w), wsp_channel(w)])
            .chain([
                GROUND_SPEED_CHANNEL,
                LONGITUDINAL_ACCELERATION_CHANNEL,
                ODOMETRY_CHANNEL,
            ])
            .collect();
        all.sort_unstable();
        assert_eq!(all, (14..29).collect::<Vec<_>>());
        assert_eq!(N_ONBOARD_CHANNELS, 29);
    }

    #[test]
    fn the_odometer_drifts_with_the_radius_error_and_a_balise_resets_it() {
        let r0 = 0.5;
        let mut s = OnboardSensors::new(SensorErrors::none(), r0, 9.81, 1.0, 7);
        // A true radius 1 % large: the axle turns 1 % slower than r0 assumes.
        let (v, r, dt) = (20.0, 0.505, 1e-3);
        let omega = v / r;
        let mut d = 0.0;
        for _ in 0..49_000 {
            d += v * dt;
            s.advance(omega, omega, dt, d);
        }
        // 980 m true: 1 % short, no fix yet.
        let drift = s.odometer_distance() - d;
        assert!((drift - (r0 / r - 1.0) * d).abs() < 1e-6, "{drift}");
        for _ in 0..2_000 {
            d += v * dt;
            s.advance(omega, omega, dt, d);
        }
        // Past 1000 m: reset to within a few σ, then 20 m of drift at 1 %.
        let after = s.odometer_distance() - d;
        assert!(after.abs() < 4.0 && (after - drift).abs() > 5.0, "{after}");
    }

    #[test]
    fn readings_carry_the_gain_and_scale_errors_and_the_gravity_on_a_gradient() {
        let errors = SensorErrors {
            torque_gain: [0.1, -0.1, 0.0, 0.05],
            radar_scale: 0.004,
        };
        let s = OnboardSensors::new(errors, 0.46, 9.81, 1.0, 1);
        let x = LongitudinalState {
            omega: [40.0; 4],
            command: [-1000.0, -1000.0, 2000.0, 2000.0],
            protection_active: [false, true, false, false],
            speed: 18.4,
            acceleration: -0.5,
            gradient: 0.01,
        };
        let mut out = [0.0; 48];
        s.read(&x, &mut out, 0);
        assert_eq!(out[torque_channel(Wheelset::FF)], -1100.0);
        assert_eq!(out[torque_channel(Wheelset::FR)], -900.0);
        assert_eq!(out[wsp_channel(Wheelset::FR)], 1.0);
        assert_eq!(out[wsp_channel(Wheelset::FF)], 0.0);
        assert!((out[GROUND_SPEED_CHANNEL] - 18.4 * 1.004).abs() < 1e-12);
        assert!((out[LONGITUDINAL_ACCELERATION_CHANNEL] - (-0.5 + 0.0981)).abs() < 1e-12);
        let e = SensorErrors::draw(&mut ChaCha8Rng::seed_from_u64(3));
        assert!(e.torque_gain.iter().all(|g| g.abs() <= TORQUE_GAIN_ERROR));
        assert!(e.radar_scale.abs() <= RADAR_SCALE_ERROR);
    }
}
