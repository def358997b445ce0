//! The nonlinear equations of motion of the full vehicle (eq 1–14 with MODEL.md §3–4).

use crate::adhesion::AdhesionSchedule;
use crate::body::{Body, N_DOF, N_MECH, N_WHEELSETS, Wheelset};
use crate::contact::{ContactModel, WheelsetContact, WheelsetMotion};
use crate::params::VehicleParams;
use crate::suspension::{SuspensionModel, mass_diagonal};
use crate::track::TrackTable;

/// The 28 mechanical states `[y ẏ ψ ψ̇]` per body in eq 55 order (m, m/s, rad, rad/s).
pub type MechState = [f64; N_MECH];

/// What the vehicle runs on: the tabulated track alignment and the adhesion along it.
#[derive(Clone, Copy, Debug)]
pub struct Environment<'a> {
    /// Lateral alignment along the track.
    pub track: &'a TrackTable,
    /// Adhesion along the track.
    pub adhesion: &'a AdhesionSchedule,
}

/// Equations of motion of one vehicle at constant forward speed.
#[derive(Clone, Debug)]
pub struct VehicleDynamics {
    suspension: SuspensionModel,
    inverse_mass: [f64; N_DOF],
    contact: ContactModel,
    wheelset_x: [f64; N_WHEELSETS],
    speed: f64,
}

impl VehicleDynamics {
    /// The vehicle of `params` running at `speed` (m/s).
    pub fn new(params: &VehicleParams, speed: f64) -> Self {
        let mass = mass_diagonal(params);
        VehicleDynamics {
            suspension: SuspensionModel::new(params),
            inverse_mass: mass.map(|m| 1.0 / m),
            contact: ContactModel::new(params),
            wheelset_x: params.wheelset_x(),
            speed,
        }
    }

    /// Forward speed V (m/s).
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Track position of a wheelset at time t (m): V t + its offset from the body centre.
    #[inline]
    pub fn wheelset_position(&self, w: Wheelset, t: f64) -> f64 {
        self.speed * t + self.wheelset_x[w.index()]
    }

    /// Farthest a wheelset stands ahead of, or behind, the body centre (m).
    pub fn wheelset_reach(&self) -> f64 {
        self.wheelset_x.iter().fold(0.0f64, |a, x| a.max(x.abs()))
    }

    /// Wheel–rail forces of the four wheelsets in state `x` at time `t` (s).
    #[inline]
    pub fn contacts(
        &self,
        t: f64,
        x: &MechState,
        env: &Environment,
    ) -> [WheelsetContact; N_WHEELSETS] {
        Wheelset::ALL.map(|w| {
            let pos = self.wheelset_position(w, t);
            let (track_y, track_slope) = env.track.at(pos);
            let motion = WheelsetMotion {
                track_y,
                track_slope,
                ..WheelsetMotion::of_state(x, w)
            };
            self.contact
                .evaluate(&motion, self.speed, &env.adhesion.at(pos))
        })
    }

    /// State derivative ẋ at time `t` (s); also returns the wheel–rail forces used.
    #[inline]
    pub fn derivative(
        &self,
        t: f64,
        x: &MechState,
        env: &Environment,
        dx: &mut MechState,
    ) -> [WheelsetContact; N_WHEELSETS] {
        let mut q = [0.0; N_DOF];
        let mut qd = [0.0; N_DOF];
        for b in Body::ALL {
            q[b.dof_y()] = x[b.state_y()];
            q[b.dof_psi()] = x[b.state_psi()];
            qd[b.dof_y()] = x[b.state_ydot()];
            qd[b.dof_psi()] = x[b.state_psidot()];
        }
        let mut f = [0.0; N_DOF];
        self.suspension.add_forces(&q, &qd, &mut f);
        let contacts = self.contacts(t, x, env);
        for (w, c) in Wheelset::ALL.iter().zip(&contacts) {
            let b = w.body();
            f[b.dof_y()] += c.lumped_force();
            f[b.dof_psi()] += c.lumped_moment();
        }
        for b in Body::ALL {
            dx[b.state_y()] = qd[b.dof_y()];
            dx[b.state_ydot()] = f[b.dof_y()] * self.inverse_mass[b.dof_y()];
            dx[b.state_psi()] = qd[b.dof_psi()];
            dx[b.state_psidot()] = f[b.dof_psi()] * self.inverse_mass[b.dof_psi()];
        }
        contacts
    }

    /// One classical fourth-order Runge–Kutta step of length `h` (s) from time `t`.
    pub fn rk4_step(&self, t: f64, x: &mut MechState, h: f64, env: &Environment) {
        rk4(
            |t, x, dx| {
                self.derivative(t, x, env, dx);
            },
            t,
            x,
            h,
        );
    }
}

/// One classical fourth-order Runge–Kutta step of length `h` from time `t` of ẋ = f(t, x),
/// `f` writing ẋ into its third argument.
#[inline]
pub fn rk4<const N: usize>(
    mut f: impl FnMut(f64, &[f64; N], &mut [f64; N]),
    t: f64,
    x: &mut [f64; N],
    h: f64,
) {
    let mut k1 = [0.0; N];
    f(t, x, &mut k1);
    rk4_from_slope(f, t, x, h, &k1);
}

/// [`rk4`] with the first slope k1 = f(t, x) already known (a caller that evaluated it for
/// another purpose saves one evaluation; the step is the same to the bit).
#[inline]
pub fn rk4_from_slope<const N: usize>(
    mut f: impl FnMut(f64, &[f64; N], &mut [f64; N]),
    t: f64,
    x: &mut [f64; N],
    h: f64,
    k1: &[f64; N],
) {
    let mut k2 = [0.0; N];
    let mut k3 = [0.0; N];
    let mut k4 = [0.0; N];
    let mut tmp = [0.0; N];
    for i in 0..N {
        tmp[i] = x[i] + 0.5 * h * k1[i];
    }
    f(t + 0.5 * h, &tmp, &mut k2);
    for i in 0..N {
        tmp[i] = x[i] + 0.5 * h * k2[i];
    }
    f(t + 0.5 * h, &tmp, &mut k3);
    for i in 0..N {
        tmp[i] = x[i] + h * k3[i];
    }
    f(t + h, &tmp, &mut k4);
    for i in 0..N {
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}
