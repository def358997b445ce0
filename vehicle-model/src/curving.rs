//! The vehicle on a route at a constant forward speed (MODEL.md §9): every body's y and ψ are
//! relative to the track centreline and tangent at that body's own position, each body feels
//! the cant-deficiency load −m a_cd and the yaw load −I d(Vκ)/dt, the suspension deflects by
//! the curving offsets the track's geometry imposes between bodies, the secondary lateral
//! suspension meets its bump stops, and each wheelset's longitudinal creepage carries the
//! curving term l0 κ (so that the pure-rolling line is y = −r0 l0 κ / λ).
//!
//! The spin degree of freedom, traction and braking and the speed from the force balance are
//! [`crate::route_simulation`]'s, on top of these equations; [`TrackGeometry`] is shared with
//! the estimator's known inputs ([`crate::quasi_static`]).

use crate::adhesion::AdhesionSchedule;
use crate::body::{Body, N_BODIES, N_DOF, N_WHEELSETS, Wheelset};
use crate::contact::{ContactModel, WheelsetContact, WheelsetMotion};
use crate::dynamics::{MechState, rk4};
use crate::params::VehicleParams;
use crate::route::{Route, TrackPoint};
use crate::suspension::{SuspensionModel, mass_diagonal};
use crate::track::TrackTable;

/// Secondary lateral bump stops (MODEL.md §9): free play either side (m) and the stiffness
/// beyond it (N/m).
pub const BUMP_STOP_PLAY: f64 = 0.040;
/// See [`BUMP_STOP_PLAY`].
pub const BUMP_STOP_STIFFNESS: f64 = 2e6;

/// What the vehicle runs on along a route.
#[derive(Clone, Copy, Debug)]
pub struct RouteEnvironment<'a> {
    /// The route's geometry in the frame of travel.
    pub route: &'a Route,
    /// Track irregularities on top, by distance travelled.
    pub irregularity: &'a TrackTable,
    /// Adhesion by route position ([`Route::position`]).
    pub adhesion: &'a AdhesionSchedule,
}

/// Where and how fast the vehicle runs at an instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Travel {
    /// Distance travelled by the body centre (m).
    pub s: f64,
    /// Forward speed V (m/s).
    pub v: f64,
    /// Its rate V̇ (m/s²).
    pub vdot: f64,
    /// The speed that divides the creepages (m/s): V, or a floor under it at low speed
    /// (the spin equation's stiffness grows as 1/V).
    pub creep_speed: f64,
}

/// Centre-of-gravity heights (m) of body, bogie and wheelset for the load transfer
/// (MODEL.md §9).
pub const CG_HEIGHTS: (f64, f64, f64) = (1.4, 0.6, 0.45);

/// The track's geometry at every body of a vehicle: where each one is and the centreline's
/// offsets from the body centre's tangent.
#[derive(Clone, Copy, Debug)]
pub struct TrackGeometry {
    /// The track at each body (`Body::index` order; gradient NaN, see
    /// [`Route::alignment_at`]).
    pub point: [TrackPoint; N_BODIES],
    /// Centreline lateral position and heading at each body, relative to the body centre's
    /// tangent (m, rad, `Body::dof_*` order): the coordinates a body on the centreline would
    /// have, which deflect the suspension between bodies.
    pub q_track: [f64; N_DOF],
    /// Their rates at speed V (m/s, rad/s).
    pub qdot_track: [f64; N_DOF],
}

impl TrackGeometry {
    /// The geometry under a vehicle whose body centre is `s` metres along `route`, at speed
    /// `v` (m/s), with its bodies `body_x` metres ahead of the centre (`Body::index` order).
    pub fn at(route: &Route, s: f64, v: f64, body_x: &[f64; N_BODIES]) -> Self {
        let mut piece = usize::MAX;
        let point = Body::ALL.map(|b| route.alignment_near(s + body_x[b.index()], &mut piece));
        let centre = point[Body::V.index()];
        let mut q_track = [0.0; N_DOF];
        let mut qdot_track = [0.0; N_DOF];
        for b in Body::ALL {
            let p = point[b.index()];
            let dx = body_x[b.index()];
            // The rigid motion of the body centre's tangent subtracted: it deflects nothing.
            q_track[b.dof_y()] = p.lateral - centre.lateral - centre.heading * dx;
            q_track[b.dof_psi()] = p.heading - centre.heading;
            qdot_track[b.dof_y()] = v * (p.heading - centre.heading - centre.curvature * dx);
            qdot_track[b.dof_psi()] = v * (p.curvature - centre.curvature);
        }
        TrackGeometry {
            point,
            q_track,
            qdot_track,
        }
    }
}

/// Equations of motion of the vehicle's lateral and yaw states on a route.
#[derive(Clone, Debug)]
pub struct CurvingDynamics {
    suspension: SuspensionModel,
    mass: [f64; N_DOF],
    inverse_mass: [f64; N_DOF],
    contact: ContactModel,
    body_x: [f64; N_BODIES],
    speed: f64,
    /// Distance travelled by the body centre at t = 0 (m).
    start: f64,
    /// Wheel load transfer per m/s² of cant deficiency, per wheelset (N).
    transfer_per_acd: [f64; N_WHEELSETS],
}

/// The quasi-static lateral load transfer of one axle (N per m/s² of cant deficiency): the
/// outer wheel gains it and the inner loses it. The body over four axles, each bogie over
/// its two, each wheelset its own, at [`CG_HEIGHTS`] over the rail span.
pub fn load_transfer_per_acd(params: &VehicleParams) -> f64 {
    let i = &params.inertia;
    let (h_v, h_b, h_w) = CG_HEIGHTS;
    let span = 2.0 * crate::route::HALF_RAIL_SPAN;
    i.m_v * h_v / 4.0 / span + i.m_b * h_b / 2.0 / span + i.m_w * h_w / span
}

impl CurvingDynamics {
    /// The vehicle of `params` at `speed` (m/s), its body centre `start` metres along the
    /// route at t = 0.
    pub fn new(params: &VehicleParams, speed: f64, start: f64) -> Self {
        let mass = mass_diagonal(params);
        let per_axle = load_transfer_per_acd(params);
        CurvingDynamics {
            suspension: SuspensionModel::new(params),
            mass,
            inverse_mass: mass.map(|m| 1.0 / m),
            contact: ContactModel::new(params),
            body_x: Body::ALL.map(|b| params.body_x(b)),
            speed,
            start,
            transfer_per_acd: [per_axle; N_WHEELSETS],
        }
    }

    /// Forward speed V (m/s) of the constant-speed equations.
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Distance travelled by body `b` at time `t` (m), at the constant speed.
    #[inline]
    pub fn body_s(&self, b: Body, t: f64) -> f64 {
        self.start + self.speed * t + self.body_x[b.index()]
    }

    /// Where the vehicle is at time `t` at the constant speed.
    pub fn travel(&self, t: f64) -> Travel {
        Travel {
            s: self.start + self.speed * t,
            v: self.speed,
            vdot: 0.0,
            creep_speed: self.speed,
        }
    }

    /// Longitudinal position of body `b` ahead of the body centre (m).
    pub fn body_x(&self, b: Body) -> f64 {
        self.body_x[b.index()]
    }

    /// The contact model.
    pub fn contact_model(&self) -> &ContactModel {
        &self.contact
    }

    fn geometry(&self, travel: &Travel, route: &Route) -> TrackGeometry {
        TrackGeometry::at(route, travel.s, travel.v, &self.body_x)
    }

    /// The wheel loads (N, left and right) under the quasi-static lateral load transfer of
    /// the cant deficiency at each wheelset: the outer wheel (the right one for a_cd > 0)
    /// gains what the inner loses.
    fn wheel_loads(&self, w: Wheelset, a_cd: f64) -> [f64; 2] {
        let q = self.contact.patch.wheel_load;
        let dq = self.transfer_per_acd[w.index()] * a_cd;
        [q - dq, q + dq]
    }

    fn contacts_at(
        &self,
        travel: &Travel,
        x: &MechState,
        geometry: &TrackGeometry,
        env: &RouteEnvironment,
        mean_creepage: Option<&[f64; N_WHEELSETS]>,
    ) -> [WheelsetContact; N_WHEELSETS] {
        Wheelset::ALL.map(|w| {
            let b = w.body();
            let s = travel.s + self.body_x[b.index()];
            let (track_y, track_slope) = env.irregularity.at(s);
            let point = geometry.point[b.index()];
            let mut motion = WheelsetMotion {
                track_y,
                track_slope,
                ..WheelsetMotion::of_state(x, w)
            };
            // The longitudinal creepage takes the wheelset's yaw rate in space: relative to
            // the track plus the tangent's V κ.
            motion.psidot += travel.v * point.curvature;
            let adhesion = env.adhesion.at(env.route.position(s));
            match mean_creepage {
                None => self
                    .contact
                    .evaluate(&motion, travel.creep_speed, &adhesion),
                Some(xi) => self.contact.evaluate_per_wheel(
                    &motion,
                    travel.creep_speed,
                    xi[w.index()],
                    self.wheel_loads(w, point.cant_deficiency_acceleration(travel.v)),
                    &adhesion,
                ),
            }
        })
    }

    /// Wheel–rail forces of the four wheelsets in state `x` at time `t`, at the constant
    /// speed.
    pub fn contacts(
        &self,
        t: f64,
        x: &MechState,
        env: &RouteEnvironment,
    ) -> [WheelsetContact; N_WHEELSETS] {
        let travel = self.travel(t);
        let geometry = self.geometry(&travel, env.route);
        self.contacts_at(&travel, x, &geometry, env, None)
    }

    /// Cant-deficiency acceleration at each body (m/s²) at time `t`, at the constant speed.
    pub fn cant_deficiency(&self, t: f64, route: &Route) -> [f64; N_BODIES] {
        Body::ALL.map(|b| {
            route
                .at(self.body_s(b, t))
                .cant_deficiency_acceleration(self.speed)
        })
    }

    /// The derivative of the 28 track-relative states at `travel`, with the wheel–rail
    /// forces: lumped when `mean_creepage` is `None`, wheel by wheel with the load transfer
    /// otherwise. The forces are computed first and passed to `loads`, which returns V̇ (the
    /// yaw load d(Vκ)/dt = V² dκ/ds + V̇ κ needs it); `travel.vdot` is not read.
    pub fn derivative_with(
        &self,
        travel: &Travel,
        x: &MechState,
        env: &RouteEnvironment,
        mean_creepage: Option<&[f64; N_WHEELSETS]>,
        dx: &mut MechState,
        vdot_of: impl FnOnce(&[WheelsetContact; N_WHEELSETS]) -> f64,
    ) -> [WheelsetContact; N_WHEELSETS] {
        let geometry = self.geometry(travel, env.route);
        let mut q = [0.0; N_DOF];
        let mut qd = [0.0; N_DOF];
        for b in Body::ALL {
            q[b.dof_y()] = x[b.state_y()] + geometry.q_track[b.dof_y()];
            q[b.dof_psi()] = x[b.state_psi()] + geometry.q_track[b.dof_psi()];
            qd[b.dof_y()] = x[b.state_ydot()] + geometry.qdot_track[b.dof_y()];
            qd[b.dof_psi()] = x[b.state_psidot()] + geometry.qdot_track[b.dof_psi()];
        }
        let mut f = [0.0; N_DOF];
        self.suspension.add_forces(&q, &qd, &mut f);
        self.suspension
            .add_bump_stop_forces(&q, BUMP_STOP_PLAY, BUMP_STOP_STIFFNESS, &mut f);
        let contacts = self.contacts_at(travel, x, &geometry, env, mean_creepage);
        for (w, c) in Wheelset::ALL.iter().zip(&contacts) {
            let b = w.body();
            f[b.dof_y()] += c.lumped_force();
            f[b.dof_psi()] += c.lumped_moment();
        }
        let vdot = vdot_of(&contacts);
        let v = travel.v;
        for b in Body::ALL {
            let p = geometry.point[b.index()];
            let a_cd = p.cant_deficiency_acceleration(v);
            let yaw_accel = v * v * p.curvature_rate + vdot * p.curvature;
            dx[b.state_y()] = x[b.state_ydot()];
            dx[b.state_ydot()] = f[b.dof_y()] * self.inverse_mass[b.dof_y()] - a_cd;
            dx[b.state_psi()] = x[b.state_psidot()];
            dx[b.state_psidot()] = f[b.dof_psi()] * self.inverse_mass[b.dof_psi()] - yaw_accel;
        }
        contacts
    }

    /// State derivative ẋ of the track-relative states at time `t` at the constant speed;
    /// also the wheel–rail forces used.
    pub fn derivative(
        &self,
        t: f64,
        x: &MechState,
        env: &RouteEnvironment,
        dx: &mut MechState,
    ) -> [WheelsetContact; N_WHEELSETS] {
        self.derivative_with(&self.travel(t), x, env, None, dx, |_| 0.0)
    }

    /// One RK4 step of length `h` from time `t`.
    pub fn rk4_step(&self, t: f64, x: &mut MechState, h: f64, env: &RouteEnvironment) {
        rk4(
            |t, x, dx| {
                self.derivative(t, x, env, dx);
            },
            t,
            x,
            h,
        );
    }

    /// The total mass (kg).
    pub fn total_mass(&self) -> f64 {
        Body::ALL.iter().map(|b| self.mass[b.dof_y()]).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adhesion::AdhesionSchedule;
    use crate::dynamics::{Environment, VehicleDynamics};
    use crate::polach::AdhesionLevel;
    use crate::route::{Direction, RouteFile, SegmentKind, SegmentSpec, Side};
    use crate::track::{TrackAlignment, TrackLevel};

    /// A route of one long curve of `radius` (m) and `cant` (mm) to the left, or a tangent
    /// when `radius` is infinite, with a line speed of `speed`.
    fn one_curve(radius: f64, cant_mm: f64, speed: f64) -> Route {
        let segment = if radius.is_finite() {
            SegmentSpec {
                kind: SegmentKind::Curve,
                length_m: 5000.0,
                radius_m: Some(radius),
                side: Some(Side::Left),
                cant_mm: Some(cant_mm),
            }
        } else {
            SegmentSpec {
                kind: SegmentKind::Tangent,
                length_m: 5000.0,
                radius_m: None,
                side: None,
                cant_mm: None,
            }
        };
        Route::new(RouteFile {
            id: "test".into(),
            direction: Direction::Up,
            line_speed_ms: speed,
            segment: vec![segment],
            gradient: Vec::new(),
            speed_limit: Vec::new(),
            stop: Vec::new(),
            creep_law: Default::default(),
            adhesion: AdhesionSchedule::constant(AdhesionLevel::Dry),
        })
        .unwrap()
    }

    /// The steady state in a curve: the linear solution as the start, then `seconds` of
    /// smooth track at `speed`. Returns the dynamics, the final time and state.
    fn settle(
        p: &VehicleParams,
        route: &Route,
        speed: f64,
        seconds: f64,
    ) -> (CurvingDynamics, f64, MechState) {
        let kappa = route.at(2500.0).curvature;
        let cant = route.at(2500.0).cant;
        let q = crate::linear::steady_curving(p, speed, kappa, cant, &AdhesionLevel::Dry.params());
        let mut x = [0.0; crate::body::N_MECH];
        for b in Body::ALL {
            x[b.state_y()] = q[b.dof_y()];
            x[b.state_psi()] = q[b.dof_psi()];
        }
        let dynamics = CurvingDynamics::new(p, speed, 500.0);
        let smooth = TrackAlignment::new(TrackLevel::None, 1).tabulate(0.0, 5000.0);
        let adhesion = AdhesionSchedule::constant(AdhesionLevel::Dry);
        let env = RouteEnvironment {
            route,
            irregularity: &smooth,
            adhesion: &adhesion,
        };
        let h = 2.5e-4;
        let n = (seconds / h).round() as usize;
        for i in 0..n {
            dynamics.rk4_step(i as f64 * h, &mut x, h, &env);
        }
        (dynamics, n as f64 * h, x)
    }

    fn environment<'a>(
        route: &'a Route,
        smooth: &'a TrackTable,
        adhesion: &'a AdhesionSchedule,
    ) -> RouteEnvironment<'a> {
        RouteEnvironment {
            route,
            irregularity: smooth,
            adhesion,
        }
    }

    #[test]
    fn in_a_steady_curve_the_wheelsets_carry_the_inertial_load_and_the_moments_balance() {
        let p = VehicleParams::ward2011();
        let m_total = p.total_mass();
        let c = p.geometry.bogie_semi_spacing;
        let smooth = TrackAlignment::new(TrackLevel::None, 1).tabulate(0.0, 5000.0);
        let adhesion = AdhesionSchedule::constant(AdhesionLevel::Dry);
        // (radius m, cant mm, speed m/s): three cant deficiencies per radius.
        let cases = [
            (400.0, 100.0, 16.17),
            (400.0, 100.0, 20.53),
            (400.0, 100.0, 24.11),
            (1000.0, 61.16, 20.0),
            (1000.0, 0.0, 20.0),
            (1000.0, 0.0, 28.28),
            (3000.0, 76.45, 30.0),
            (3000.0, 45.87, 30.0),
            (3000.0, 0.0, 30.0),
        ];
        for (radius, cant, speed) in cases {
            let route = one_curve(radius, cant, speed);
            // The body's lateral mode on the soft secondary settles slowly: 8 s.
            let (d, t, x) = settle(&p, &route, speed, 8.0);
            let env = environment(&route, &smooth, &adhesion);
            let a_cd = d.cant_deficiency(t, &route)[Body::V.index()];
            let contacts = d.contacts(t, &x, &env);
            let sum_f: f64 = contacts.iter().map(|c| c.lumped_force()).sum();
            let sum_m: f64 = Wheelset::ALL
                .iter()
                .zip(&contacts)
                .map(|(w, c)| c.lumped_moment() + p.body_x(w.body()) * c.lumped_force())
                .sum();
            // 2 % of the inertial load, and at least 2 % of that of 0.1 m/s² where a_cd ≈ 0.
            let scale = m_total * a_cd.abs().max(0.1);
            assert!(
                (sum_f - m_total * a_cd).abs() <= 0.02 * scale,
                "R {radius} h {cant} V {speed}: Σ F {sum_f:.0} N against m a_cd {:.0} N",
                m_total * a_cd
            );
            assert!(
                sum_m.abs() <= 0.02 * scale * c,
                "R {radius} h {cant} V {speed}: Σ (M + x F) {sum_m:.0} N m"
            );
        }
    }

    /// Each wheelset's steady lateral offset (m) in a 3000 m curve at balanced cant, 30 m/s.
    fn offsets_on_3000_m(p: &VehicleParams) -> [f64; N_WHEELSETS] {
        let (radius, speed) = (3000.0, 30.0);
        let route = one_curve(radius, 45.87, speed);
        let (_, _, x) = settle(p, &route, speed, 4.0);
        Wheelset::ALL.map(|w| x[w.body().state_y()])
    }

    #[test]
    fn on_a_large_radius_the_steady_state_is_the_linear_one() {
        let p = VehicleParams::ward2011();
        let y = offsets_on_3000_m(&p);
        let q = crate::linear::steady_curving(
            &p,
            30.0,
            1.0 / 3000.0,
            0.04587,
            &AdhesionLevel::Dry.params(),
        );
        let largest = y.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for w in Wheelset::ALL {
            let linear = q[w.body().dof_y()];
            assert!(
                (y[w.index()] - linear).abs() <= 0.02 * largest,
                "{}: y {} against the linear {linear}",
                w.name(),
                y[w.index()]
            );
        }
    }

    #[test]
    fn radial_wheelsets_run_on_the_pure_rolling_line_and_stiff_ones_either_side_of_it() {
        let mut p = VehicleParams::ward2011();
        let g = p.geometry.clone();
        let line = -g.rolling_radius * g.half_contact_distance / (3000.0 * g.conicity);
        // Nearly free primary yaw: each wheelset steers radially, onto the line (within
        // 10 %: 0.80 mm against 0.75 mm measured, the lateral creep that yaws it).
        p.suspension.k_psi1 = 1e3;
        for (w, y) in Wheelset::ALL.iter().zip(offsets_on_3000_m(&p)) {
            assert!(
                (y - line).abs() <= 0.10 * line.abs(),
                "{}: {y} against the pure-rolling line {line}",
                w.name()
            );
        }
        // ward2011's stiff primary yaw (2.5 MN m/rad) holds the wheelsets near the bogie's
        // tangent: the leading wheelset runs outside the line, the trailing one inside, and
        // their mean is 1.00 mm against the line's 0.75 mm (the steering moment).
        let y = offsets_on_3000_m(&VehicleParams::ward2011());
        for (lead, trail) in [(0, 1), (2, 3)] {
            assert!(y[lead] < line && y[trail] > line, "{y:?} against {line}");
            let mean = (y[lead] + y[trail]) / 2.0;
            assert!(
                (mean / line - 1.34).abs() < 0.05,
                "mean {mean} against the line {line}"
            );
        }
    }

    #[test]
    fn flange_contact_starts_where_the_linear_leading_wheelset_reaches_the_clearance() {
        let p = VehicleParams::ward2011();
        // At balanced cant the linear steady offsets grow as κ: the leading wheelset's reaches
        // the 8 mm flangeway clearance at this radius.
        let q = crate::linear::steady_curving(&p, 12.0, 1e-3, 0.0, &AdhesionLevel::Dry.params());
        let y_lead = q[Body::FF.dof_y()].abs() * 1000.0;
        let onset = y_lead / p.flange.clearance;
        assert!((450.0..700.0).contains(&onset), "onset {onset} m");
        let flange = |radius: f64| {
            let speed = 12.0;
            let cant = speed * speed / radius * 1.5 / 9.81 * 1000.0;
            let route = one_curve(radius, cant, speed);
            let (d, t, x) = settle(&p, &route, speed, 3.0);
            let smooth = TrackAlignment::new(TrackLevel::None, 1).tabulate(0.0, 5000.0);
            let adhesion = AdhesionSchedule::constant(AdhesionLevel::Dry);
            let env = environment(&route, &smooth, &adhesion);
            d.contacts(t, &x, &env).map(|c| c.flange_force.abs())
        };
        assert_eq!(
            flange(1.1 * onset),
            [0.0; N_WHEELSETS],
            "none above the onset"
        );
        let below = flange(0.9 * onset);
        assert!(
            below[0] > 0.0 && below[2] > 0.0,
            "leading wheelsets below: {below:?}"
        );
        assert!(
            below[1] == 0.0 && below[3] == 0.0,
            "trailing ones not: {below:?}"
        );
    }

    #[test]
    fn on_a_straight_route_it_is_the_tangent_track_dynamics_bit_for_bit() {
        let p = VehicleParams::ward2011();
        let speed = 20.0;
        let route = one_curve(f64::INFINITY, 0.0, speed);
        let track = TrackAlignment::new(TrackLevel::Low, 3).tabulate(-20.0, 3000.0);
        let adhesion = AdhesionSchedule::constant(AdhesionLevel::Wet);
        let tangent = VehicleDynamics::new(&p, speed);
        let curving = CurvingDynamics::new(&p, speed, 0.0);
        let mut x = [0.0; crate::body::N_MECH];
        x[Body::FF.state_y()] = 2e-3;
        x[Body::RR.state_psi()] = -1e-3;
        let mut y = x;
        let env = Environment {
            track: &track,
            adhesion: &adhesion,
        };
        let route_env = environment(&route, &track, &adhesion);
        for i in 0..2000 {
            let t = i as f64 * 2.5e-4;
            tangent.rk4_step(t, &mut x, 2.5e-4, &env);
            curving.rk4_step(t, &mut y, 2.5e-4, &route_env);
        }
        assert_eq!(x.map(f64::to_bits), y.map(f64::to_bits));
    }
}
