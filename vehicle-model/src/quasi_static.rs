//! What the filter knows of a route where the vehicle is (MODEL.md §9, issue #21): the
//! loads the track's geometry puts on every body, and the quasi-static curving solution that
//! carries them, as known inputs to the 36-state filter.
//!
//! The filter's states are the truth's: every body's y and ψ relative to the track at its
//! own position. There the equations of motion gain known generalised loads: the suspension
//! deflected by the curving offsets between bodies (−K_s q_track − C_s q̇_track), the
//! cant-deficiency load −m a_cd and the tangent's yaw load −I (V² dκ/ds + V̇ κ). The inertial
//! sensors observe only the sum of what the wheelsets carry (Σ F = m a_cd in a steady curve),
//! so the split between wheelsets comes from the model: the linear steady solution of the
//! vehicle at the initial creep slope of dry rail, with the curving term −2 f11 l0² κ of each
//! wheelset's yaw moment ([`crate::linear::steady_curving`] solved for the per-body geometry of
//! a transition too). Its forces are the known quasi-static part of every F and M; the filter's
//! force states carry the rest. The secondary lateral bump stops (MODEL.md §9) enter the
//! steady solution (an active-set solve, rank-one updates of the precomputed compliance) and,
//! as [`QuasiStaticCurving::bump_stop_load`] of the filter's own estimate, its known load.
//! Pure: no I/O, no allocation per call.

use crate::body::{Body, N_BODIES, N_DOF, N_WHEELSETS, Wheelset};
use crate::curving::TrackGeometry;
use crate::linear::wheel_rail_matrices;
use crate::params::VehicleParams;
use crate::polach::{AdhesionLevel, ContactPatch};
use crate::route::Route;
use crate::suspension::{DofMatrix, SuspensionModel, mass_diagonal};

/// The known inputs at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurvingInput {
    /// Known generalised load on every coordinate (N, N m; `Body::dof_*` order): the
    /// suspension's curving offsets, −m a_cd, the tangent's yaw load and, at each wheelset,
    /// the quasi-static force and moment.
    pub load: [f64; N_DOF],
    /// Quasi-static lumped lateral force F of each wheelset (N).
    pub force: [f64; N_WHEELSETS],
    /// Quasi-static lumped yaw moment M of each wheelset (N m).
    pub moment: [f64; N_WHEELSETS],
    /// The quasi-static coordinates relative to the track (m, rad; `Body::dof_*` order).
    pub coordinates: [f64; N_DOF],
    /// Cant-deficiency acceleration a_cd at each body (m/s², `Body::index` order): what a
    /// lateral accelerometer reads beyond ÿ.
    pub cant_deficiency: [f64; N_BODIES],
    /// The tangent's yaw rate V κ at each body (rad/s): what a gyro reads beyond ψ̇.
    pub tangent_yaw_rate: [f64; N_BODIES],
    /// The centreline's coordinates at each body relative to the body centre's tangent
    /// (m, rad): added to the track-relative coordinates, the suspension's deflections.
    pub track: [f64; N_DOF],
}

impl CurvingInput {
    /// Tangent track at rest: every input zero.
    pub const NONE: CurvingInput = CurvingInput {
        load: [0.0; N_DOF],
        force: [0.0; N_WHEELSETS],
        moment: [0.0; N_WHEELSETS],
        coordinates: [0.0; N_DOF],
        cant_deficiency: [0.0; N_BODIES],
        tangent_yaw_rate: [0.0; N_BODIES],
        track: [0.0; N_DOF],
    };
}

/// The model behind [`CurvingInput`]: the suspension, the masses and the inverse of the
/// vehicle's quasi-static stiffness (suspension plus the creep and gravitational stiffness of
/// the wheelsets).
#[derive(Clone, Debug)]
pub struct QuasiStaticCurving {
    suspension: SuspensionModel,
    mass: [f64; N_DOF],
    body_x: [f64; N_BODIES],
    wheel_rail_stiffness: DofMatrix,
    compliance: DofMatrix,
    /// 2 f11 l0² (N m per 1/m of curvature): the curving term of each yaw moment.
    curving_moment: f64,
    /// The secondary lateral elements' deflection vectors e (deflection eᵀ q).
    stops: [Vector; N_STOPS],
    /// C e of each: the compliance's response to a unit bump-stop load.
    stop_response: [Vector; N_STOPS],
}

type Vector = nalgebra::SVector<f64, N_DOF>;

/// One secondary lateral element per bogie.
const N_STOPS: usize = 2;

impl QuasiStaticCurving {
    /// The model of `params`, with the creep coefficients of dry rail at zero creepage.
    pub fn new(params: &VehicleParams) -> Self {
        let adhesion = AdhesionLevel::Dry.params();
        let suspension = SuspensionModel::new(params);
        // The creep stiffness does not depend on speed; only its damping does.
        let (wheel_rail_stiffness, _) = wheel_rail_matrices(params, 1.0, &adhesion);
        let compliance = (suspension.stiffness_matrix() + wheel_rail_stiffness)
            .try_inverse()
            .expect("the curving stiffness is regular");
        let (f11, _) = ContactPatch::new(params).initial_slope(&adhesion);
        let l0 = params.geometry.half_contact_distance;
        let mut stops = [Vector::zeros(); N_STOPS];
        let mut n = 0;
        for e in suspension.bump_stop_elements() {
            for &(i, c) in e.terms() {
                stops[n][i] += c;
            }
            n += 1;
        }
        assert_eq!(n, N_STOPS, "one secondary lateral element per bogie");
        let stop_response = stops.map(|e| compliance * e);
        QuasiStaticCurving {
            stops,
            stop_response,
            suspension,
            mass: mass_diagonal(params),
            body_x: Body::ALL.map(|b| params.body_x(b)),
            wheel_rail_stiffness,
            compliance,
            curving_moment: 2.0 * f11 * l0 * l0,
        }
    }

    /// Longitudinal position of each body ahead of the body centre (m).
    pub fn body_x(&self) -> &[f64; N_BODIES] {
        &self.body_x
    }

    /// The inputs with the body centre `s` metres along `route` (distance travelled), at
    /// speed `v` (m/s) and acceleration `vdot` (m/s²).
    pub fn at(&self, route: &Route, s: f64, v: f64, vdot: f64) -> CurvingInput {
        self.of_geometry(&TrackGeometry::at(route, s, v, &self.body_x), v, vdot)
    }

    /// The inputs on `geometry` at speed `v` and acceleration `vdot`.
    pub fn of_geometry(&self, geometry: &TrackGeometry, v: f64, vdot: f64) -> CurvingInput {
        let mut load = [0.0; N_DOF];
        self.suspension
            .add_forces(&geometry.q_track, &geometry.qdot_track, &mut load);
        let mut cant_deficiency = [0.0; N_BODIES];
        let mut tangent_yaw_rate = [0.0; N_BODIES];
        for b in Body::ALL {
            let p = geometry.point[b.index()];
            let a_cd = p.cant_deficiency_acceleration(v);
            cant_deficiency[b.index()] = a_cd;
            tangent_yaw_rate[b.index()] = v * p.curvature;
            load[b.dof_y()] -= self.mass[b.dof_y()] * a_cd;
            load[b.dof_psi()] -=
                self.mass[b.dof_psi()] * (v * v * p.curvature_rate + vdot * p.curvature);
        }
        // The steady solution: (K_s + K_wr) q = load − the curving term of each yaw moment.
        let mut rhs = nalgebra::SVector::<f64, N_DOF>::from(load);
        let curving =
            Wheelset::ALL.map(|w| self.curving_moment * geometry.point[w.body().index()].curvature);
        for (w, c) in Wheelset::ALL.iter().zip(&curving) {
            rhs[w.body().dof_psi()] -= c;
        }
        let q = self.with_bump_stops(self.compliance * rhs, &geometry.q_track);
        let wheel_rail = -(self.wheel_rail_stiffness * q);
        let force = Wheelset::ALL.map(|w| wheel_rail[w.body().dof_y()]);
        let moment = Wheelset::ALL.map(|w| wheel_rail[w.body().dof_psi()] - curving[w.index()]);
        for w in Wheelset::ALL {
            let b = w.body();
            load[b.dof_y()] += force[w.index()];
            load[b.dof_psi()] += moment[w.index()];
        }
        CurvingInput {
            load,
            force,
            moment,
            coordinates: std::array::from_fn(|i| q[i]),
            cant_deficiency,
            tangent_yaw_rate,
            track: geometry.q_track,
        }
    }

    /// The steady solution with the bump stops that it reaches: from the free solution
    /// `free` = C rhs, each active stop adds the load −k (eᵀ(q + q_track) − ±play) e, solved
    /// by the Woodbury identity on C (at most two stops), until the active set settles.
    fn with_bump_stops(&self, free: Vector, track: &[f64; N_DOF]) -> Vector {
        use crate::curving::{BUMP_STOP_PLAY, BUMP_STOP_STIFFNESS};
        let track = Vector::from(*track);
        let k = BUMP_STOP_STIFFNESS;
        let mut q = free;
        let mut active = [0.0; N_STOPS];
        for _ in 0..4 {
            // The side each stop is on (±1) or 0.
            let side = self.stops.map(|e| {
                let d = e.dot(&(q + track));
                if d.abs() > BUMP_STOP_PLAY {
                    d.signum()
                } else {
                    0.0
                }
            });
            let settled = side == active;
            active = side;
            if settled {
                break;
            }
            // (K + k Σ e eᵀ) q = rhs + k Σ e b with b = ±play − eᵀ q_track, over the active.
            let mut r = free;
            let mut b = [0.0; N_STOPS];
            for i in 0..N_STOPS {
                if active[i] != 0.0 {
                    b[i] = active[i] * BUMP_STOP_PLAY - self.stops[i].dot(&track);
                    r += k * b[i] * self.stop_response[i];
                }
            }
            // q = r − C U (I/k + Uᵀ C U)⁻¹ Uᵀ r over the active stops.
            q = r;
            match (active[0] != 0.0, active[1] != 0.0) {
                (false, false) => {}
                (true, true) => {
                    let m = nalgebra::Matrix2::from_fn(|a, c| {
                        self.stops[a].dot(&self.stop_response[c])
                            + if a == c { 1.0 / k } else { 0.0 }
                    });
                    let y = nalgebra::Vector2::new(self.stops[0].dot(&r), self.stops[1].dot(&r));
                    let z = m.lu().solve(&y).unwrap_or_else(nalgebra::Vector2::zeros);
                    q -= z[0] * self.stop_response[0] + z[1] * self.stop_response[1];
                }
                (one, _) => {
                    let i = if one { 0 } else { 1 };
                    let z = self.stops[i].dot(&r)
                        / (1.0 / k + self.stops[i].dot(&self.stop_response[i]));
                    q -= z * self.stop_response[i];
                }
            }
        }
        q
    }

    /// The bump stops' load (N; `Body::dof_*` order) at the track-relative coordinates
    /// `coordinates` (m, rad) under `input`'s geometry: what the filter adds to the known
    /// load from its own estimate.
    pub fn bump_stop_load(&self, coordinates: &[f64; N_DOF], input: &CurvingInput) -> [f64; N_DOF] {
        use crate::curving::{BUMP_STOP_PLAY, BUMP_STOP_STIFFNESS};
        let mut q = *coordinates;
        for (v, t) in q.iter_mut().zip(&input.track) {
            *v += t;
        }
        let mut f = [0.0; N_DOF];
        self.suspension
            .add_bump_stop_forces(&q, BUMP_STOP_PLAY, BUMP_STOP_STIFFNESS, &mut f);
        f
    }
}

/// Speeds (m/s) of the nonlinear steady solutions tabulated per curve: 5, 6, … 35.
const TABLE_SPEEDS: std::ops::RangeInclusive<usize> = 5..=35;

/// The nonlinear steady solution of one curve of a route, as a correction to the linear one.
#[derive(Clone, Debug)]
struct CurveCorrection {
    /// The curve's segment in route-distance terms (m).
    s0: f64,
    s1: f64,
    /// Its curvature (1/m, frame of travel).
    curvature: f64,
    /// Per tabulated speed: nonlinear minus linear F, M (N, N m) and coordinates (m, rad),
    /// or `None` where the steady solve did not converge.
    delta: Vec<Option<Correction>>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Correction {
    force: [f64; N_WHEELSETS],
    moment: [f64; N_WHEELSETS],
    coordinates: [f64; N_DOF],
}

/// [`QuasiStaticCurving`] on one route, with the nonlinear steady solution of each of its
/// curves: the linear solution everywhere, plus in and around each curve the difference the
/// creep law's saturation, the flange and the load transfer make there (MODEL.md §4, §9), at
/// dry rail under the route's creep law, tabulated by speed and scaled in the transitions by
/// the fraction of the curve's curvature reached. The adhesion actually in force is not known
/// to the estimator; on wet or contaminated rail in a tight curve the split differs again.
#[derive(Clone, Debug)]
pub struct RouteCurving {
    linear: QuasiStaticCurving,
    curves: Vec<CurveCorrection>,
}

impl RouteCurving {
    /// The route's curves solved for the vehicle `params` (a few tens of milliseconds).
    pub fn new(params: &VehicleParams, route: &Route) -> Self {
        let linear = QuasiStaticCurving::new(params);
        let curves = route_curves(route)
            .into_iter()
            .map(|(s0, s1)| {
                let mid = 0.5 * (s0 + s1);
                let curvature = route.at(mid).curvature;
                let delta = TABLE_SPEEDS
                    .map(|v| steady_correction(params, &linear, route, mid, v as f64))
                    .collect();
                CurveCorrection {
                    s0,
                    s1,
                    curvature,
                    delta,
                }
            })
            .collect();
        RouteCurving { linear, curves }
    }

    /// The linear model underneath.
    pub fn linear(&self) -> &QuasiStaticCurving {
        &self.linear
    }

    /// [`QuasiStaticCurving::at`] with the nonlinear correction of the curve at or next to
    /// `s`.
    pub fn at(&self, route: &Route, s: f64, v: f64, vdot: f64) -> CurvingInput {
        let mut input = self.linear.at(route, s, v, vdot);
        let centre = route.alignment_at(s).curvature;
        // The nearest curve whose curvature has the sign of this point's.
        let Some(curve) = self
            .curves
            .iter()
            .filter(|c| c.curvature * centre > 0.0)
            .min_by(|a, b| distance_to(a, s).total_cmp(&distance_to(b, s)))
        else {
            return input;
        };
        let fraction = (centre / curve.curvature).clamp(0.0, 1.0);
        let Some(delta) = interpolate(&curve.delta, v) else {
            return input;
        };
        for w in 0..N_WHEELSETS {
            let b = Wheelset::ALL[w].body();
            input.force[w] += fraction * delta.force[w];
            input.moment[w] += fraction * delta.moment[w];
            input.load[b.dof_y()] += fraction * delta.force[w];
            input.load[b.dof_psi()] += fraction * delta.moment[w];
        }
        for (q, d) in input.coordinates.iter_mut().zip(&delta.coordinates) {
            *q += fraction * d;
        }
        input
    }
}

fn distance_to(c: &CurveCorrection, s: f64) -> f64 {
    if s < c.s0 {
        c.s0 - s
    } else if s > c.s1 {
        s - c.s1
    } else {
        0.0
    }
}

/// The correction at speed `v`, linear between the tabulated speeds (none outside them, or
/// next to a speed that did not converge).
fn interpolate(table: &[Option<Correction>], v: f64) -> Option<Correction> {
    let lo = *TABLE_SPEEDS.start() as f64;
    let x = (v - lo).clamp(0.0, (table.len() - 1) as f64);
    let i = (x.floor() as usize).min(table.len() - 2);
    let f = x - i as f64;
    let (a, b) = (table[i]?, table[i + 1]?);
    let mix = |p: f64, q: f64| p + f * (q - p);
    Some(Correction {
        force: std::array::from_fn(|k| mix(a.force[k], b.force[k])),
        moment: std::array::from_fn(|k| mix(a.moment[k], b.moment[k])),
        coordinates: std::array::from_fn(|k| mix(a.coordinates[k], b.coordinates[k])),
    })
}

/// Distance ranges (m, frame of travel) of the route's constant-curvature curves.
fn route_curves(route: &Route) -> Vec<(f64, f64)> {
    route
        .sections()
        .into_iter()
        .filter(|s| s.kind == crate::route::SegmentKind::Curve)
        .map(|s| {
            let (a, b) = (route.distance_at(s.from_m), route.distance_at(s.to_m));
            (a.min(b), a.max(b))
        })
        .collect()
}

/// The nonlinear steady state of the vehicle at `v` with its centre at `s` in a curve
/// (smooth track, dry rail under the route's creep law), by Newton's method on the 14
/// accelerations from the linear solution, minus the linear one.
fn steady_correction(
    params: &VehicleParams,
    linear: &QuasiStaticCurving,
    route: &Route,
    s: f64,
    v: f64,
) -> Option<Correction> {
    use crate::adhesion::AdhesionSchedule;
    use crate::curving::{CurvingDynamics, RouteEnvironment};
    use crate::track::{TrackAlignment, TrackLevel};
    let lin = linear.at(route, s, v, 0.0);
    let dynamics = CurvingDynamics::new(params, v, s);
    let smooth = TrackAlignment::new(TrackLevel::None, 1).tabulate(s - 100.0, s + 100.0);
    let adhesion = AdhesionSchedule::constant(AdhesionLevel::Dry).with_creep_law(route.creep_law());
    let env = RouteEnvironment {
        route,
        irregularity: &smooth,
        adhesion: &adhesion,
    };
    let residual = |q: &[f64; N_DOF]| -> nalgebra::SVector<f64, N_DOF> {
        let mut x = [0.0; crate::body::N_MECH];
        for b in Body::ALL {
            x[b.state_y()] = q[b.dof_y()];
            x[b.state_psi()] = q[b.dof_psi()];
        }
        let mut dx = [0.0; crate::body::N_MECH];
        dynamics.derivative(0.0, &x, &env, &mut dx);
        let mut r = nalgebra::SVector::<f64, N_DOF>::zeros();
        for b in Body::ALL {
            r[b.dof_y()] = dx[b.state_ydot()];
            r[b.dof_psi()] = dx[b.state_psidot()];
        }
        r
    };
    let mut q = lin.coordinates;
    let mut converged = false;
    for _ in 0..20 {
        let r = residual(&q);
        if r.amax() < 1e-7 {
            converged = true;
            break;
        }
        let mut jacobian = DofMatrix::zeros();
        for j in 0..N_DOF {
            let mut qp = q;
            let h = 1e-7;
            qp[j] += h;
            let column = (residual(&qp) - r) / h;
            jacobian.set_column(j, &column);
        }
        let step = jacobian.lu().solve(&(-r))?;
        for (v, d) in q.iter_mut().zip(step.iter()) {
            *v += d;
        }
    }
    if !converged {
        return None;
    }
    let mut x = [0.0; crate::body::N_MECH];
    for b in Body::ALL {
        x[b.state_y()] = q[b.dof_y()];
        x[b.state_psi()] = q[b.dof_psi()];
    }
    let contacts = dynamics.contacts(0.0, &x, &env);
    Some(Correction {
        force: std::array::from_fn(|w| contacts[w].lumped_force() - lin.force[w]),
        moment: std::array::from_fn(|w| contacts[w].lumped_moment() - lin.moment[w]),
        coordinates: std::array::from_fn(|i| q[i] - lin.coordinates[i]),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::route::RouteFile;

    fn steady_curve_route(radius: f64, cant_mm: f64) -> Route {
        let text = format!(
            "id = \"steady\"\ndirection = \"up\"\nline_speed_ms = 20.0\n\
             [[segment]]\nkind = \"tangent\"\nlength_m = 200.0\n\
             [[segment]]\nkind = \"transition\"\nlength_m = 60.0\n\
             [[segment]]\nkind = \"curve\"\nlength_m = 600.0\nradius_m = {radius}\nside = \"left\"\ncant_mm = {cant_mm}\n\
             [[segment]]\nkind = \"transition\"\nlength_m = 60.0\n\
             [[segment]]\nkind = \"tangent\"\nlength_m = 200.0\n\
             [adhesion]\ninitial = \"dry\"\n"
        );
        Route::new(RouteFile::from_toml(&text).expect("route parses")).expect("route is valid")
    }

    /// ΣF − m_total a_cd (N) and Σ(M + x F) (N m) of the quasi-static forces: both zero when
    /// the wheelsets carry the vehicle's load in a steady curve (MODEL.md §9).
    fn imbalance(p: &VehicleParams, input: &CurvingInput) -> (f64, f64) {
        let a_cd = input.cant_deficiency[Body::V.index()];
        let sum_f: f64 = input.force.iter().sum();
        let sum_m: f64 = Wheelset::ALL
            .iter()
            .map(|&w| input.moment[w.index()] + p.body_x(w.body()) * input.force[w.index()])
            .sum();
        (sum_f - p.total_mass() * a_cd, sum_m)
    }

    #[test]
    fn in_a_steady_curve_the_wheelsets_carry_the_vehicles_load_and_balance_its_yaw() {
        let p = VehicleParams::ward2011();
        let model = QuasiStaticCurving::new(&p);
        for (radius, cant, v) in [
            (1200.0, 100.0, 30.0),
            (400.0, 150.0, 22.0),
            (800.0, 0.0, 15.0),
        ] {
            let route = steady_curve_route(radius, cant);
            let input = model.at(&route, 560.0, v, 0.0);
            let a_cd = input.cant_deficiency[Body::V.index()];
            let load = p.total_mass() * a_cd.abs();
            let (force, moment) = imbalance(&p, &input);
            assert!(
                force.abs() < 1e-6 * load,
                "R {radius}: ΣF − m a_cd = {force} N"
            );
            assert!(
                moment.abs() < 1e-6 * load,
                "R {radius}: Σ(M + x F) = {moment} N m"
            );
            // The same solution as the constant-curvature closed form of `linear`.
            let q = crate::linear::steady_curving(
                &p,
                v,
                1.0 / radius,
                cant * 1e-3,
                &AdhesionLevel::Dry.params(),
            );
            for (i, (a, b)) in input.coordinates.iter().zip(&q).enumerate() {
                assert!(
                    (a - b).abs() < 1e-9 + 1e-6 * b.abs(),
                    "R {radius}: coordinate {i}: {a} against {b}"
                );
            }
        }
    }

    /// What is left of the generalised forces at the quasi-static coordinates (N, N m): the
    /// known load, the suspension and the bump stops. Zero at an equilibrium.
    fn unbalance(model: &QuasiStaticCurving, input: &CurvingInput) -> [f64; N_DOF] {
        let mut f = input.load;
        model
            .suspension
            .add_forces(&input.coordinates, &[0.0; N_DOF], &mut f);
        for (v, b) in f
            .iter_mut()
            .zip(model.bump_stop_load(&input.coordinates, input))
        {
            *v += b;
        }
        f
    }

    #[test]
    fn the_quasi_static_state_is_an_equilibrium_of_the_filter_model_with_its_inputs() {
        // Known loads plus the suspension on the quasi-static coordinates: no acceleration.
        let p = VehicleParams::ward2011();
        let model = QuasiStaticCurving::new(&p);
        let route = steady_curve_route(600.0, 120.0);
        for s in [100.0, 230.0, 250.0, 500.0, 870.0] {
            let input = model.at(&route, s, 25.0, -0.5);
            let f = unbalance(&model, &input);
            let scale = p.total_mass() * 1.0;
            for (i, v) in f.iter().enumerate() {
                assert!(
                    v.abs() < 1e-6 * scale,
                    "s {s}: coordinate {i} unbalanced by {v}"
                );
            }
        }
    }

    #[test]
    fn beyond_the_free_play_the_bump_stops_carry_the_body_and_the_balance_holds() {
        // 1000 m, 45 mm, 33 m/s: a_cd = 0.79 m/s², the body would travel 110 mm on k_y2 alone.
        let p = VehicleParams::ward2011();
        let model = QuasiStaticCurving::new(&p);
        let route = steady_curve_route(1000.0, 45.0);
        let input = model.at(&route, 560.0, 33.0, 0.0);
        let bump = model.bump_stop_load(&input.coordinates, &input);
        assert!(
            bump[Body::V.dof_y()].abs() > 1e3,
            "the stops carry {bump:?}"
        );
        // Each stop is beyond the play, by a little (2 MN/m against 0.1 MN/m).
        let mut q = input.coordinates;
        for (v, t) in q.iter_mut().zip(&input.track) {
            *v += t;
        }
        for e in model.suspension.bump_stop_elements() {
            let d = e.deflection(&q).abs();
            assert!(
                d > crate::curving::BUMP_STOP_PLAY && d < 0.06,
                "deflection {d}"
            );
        }
        let f = unbalance(&model, &input);
        for (i, v) in f.iter().enumerate() {
            assert!(
                v.abs() < 1e-6 * p.total_mass(),
                "coordinate {i} unbalanced by {v}"
            );
        }
        let a_cd = input.cant_deficiency[Body::V.index()];
        let sum_f: f64 = input.force.iter().sum();
        assert!((sum_f - p.total_mass() * a_cd).abs() < 1e-6 * p.total_mass());
    }

    #[test]
    fn the_nonlinear_steady_solution_balances_and_departs_from_the_linear_in_a_tight_curve() {
        let p = VehicleParams::ward2011();
        let route = Route::preset("line").expect("preset");
        let curving = RouteCurving::new(&p, &route);
        assert_eq!(curving.curves.len(), 6);
        // Every curve converged at every speed.
        for c in &curving.curves {
            assert!(c.delta.iter().all(Option::is_some), "curve at {} m", c.s0);
        }
        // The 400 m curve at 22 m/s: forces carry m a_cd, moments balance (the nonlinear
        // model's own checks, MODEL.md §9: 2 %), and the leading wheelsets' lateral force is
        // well below the linear model's (saturation).
        let s = 2350.0;
        let input = curving.at(&route, s, 22.0, 0.0);
        let linear = curving.linear().at(&route, s, 22.0, 0.0);
        let load = p.total_mass() * input.cant_deficiency[Body::V.index()].abs();
        let (force, moment) = imbalance(&p, &input);
        assert!(force.abs() < 0.02 * load, "ΣF − m a_cd = {force} N");
        assert!(
            moment.abs() < 0.02 * load * p.geometry.bogie_semi_spacing,
            "Σ(M + x F) = {moment} N m"
        );
        let lead = Wheelset::FF.index();
        assert!(
            (input.force[lead] - linear.force[lead]).abs() > 500.0,
            "nonlinear {} linear {}",
            input.force[lead],
            linear.force[lead]
        );
        // On tangent track and far from a curve: no correction.
        assert_eq!(
            curving.at(&route, 300.0, 30.0, 0.0),
            curving.linear().at(&route, 300.0, 30.0, 0.0)
        );
    }

    #[test]
    fn on_tangent_track_at_speed_there_is_no_input() {
        let p = VehicleParams::ward2011();
        let model = QuasiStaticCurving::new(&p);
        let route = steady_curve_route(600.0, 120.0);
        let input = model.at(&route, 100.0, 30.0, 0.8);
        assert_eq!(input, CurvingInput::NONE);
    }
}
