//! Longitudinal estimation per axle (MODEL.md §10–§11, issue #21): the creep force F_x and
//! the mean creepage ξ̄_x of each axle, with their standard deviations, from the `onboard`
//! set's tachometers, torque readings, WSP flags, radar and longitudinal accelerometer (and
//! the same channels of the `full-state-onboard` reference set).
//!
//! Four small pieces, each a Kalman filter or a least-squares fit of a few states:
//!
//! - **the axle**, J_w Ω̇ = c_w T_w − r0 F_x: a three-state filter (Ω, d, ḋ) on the
//!   tachometer, with F_x = F_qs + d. F_qs = c_w T_w / r0 − J_w V̇ / r0² is the force that keeps
//!   the axle rolling with the vehicle (T_w the torque reading, c_w the axle's estimated gain:
//!   the reading is (1 + e_w) × the true torque, e_w up to ±15 %, MODEL.md §11), so a torque
//!   step moves F_qs and not d; d, what the creep dynamics add, is a random walk with a
//!   drift ḋ, faster while WSP acts. Ω̇ needs no differencing: the filter's model carries it.
//!   The creep force follows a torque step only within the axle's creep time constant, so
//!   F_x lags by up to the step meanwhile: σ of F_x carries that lag, decaying.
//! - **the gains and the running resistance**, anchored by the body's balance: the
//!   longitudinal accelerometer reads V̇ + g·gradient, so m a_x = Σ F_x − R(V) whatever the
//!   gradient, and with each axle's equation
//!   m a_x + Σ J_w Ω̇_w / r0 = Σ c_w T_w / r0 − s R_nom(V),
//!   linear in the four gains c_w and the resistance's scale s (Davis R_nom ±30 %). A
//!   recursive least-squares fit over blocks of frames (the equation weighted by a triangle
//!   over two blocks, so that the spin's term is the difference of their mean spins and the
//!   tachometers' noise averages out), from a prior of 1 ± the seeded
//!   spread ([`LongitudinalSettings::gain_prior_sd`]). What tells the axles apart is only
//!   what differs between them: traction on the motored bogie against braking on all four,
//!   and WSP releasing one axle. Where they never differ, the fit knows their sum only, and
//!   the standard deviation of each F_x says so.
//! - **the speed**, in the radar's units: a three-state filter (v, b, k) on the radar,
//!   driven by the accelerometer less g times the installed route's gradient,
//!   v̇ = (1 + k)(a_x − g·gradient) − b, with b what remains of the gravity term (all of it
//!   without a route; a gradient's step then costs a few 1e-2 m/s for a few seconds), a slow
//!   random walk, and k the radar's scale error, a constant: without it every change of
//!   speed would leave k ΔV (0.1 m/s for 20 m/s at 0.5 %) for b to absorb.
//! - **the creepage**, ξ̄_x = Ω q_w / v − 1, from the axle filter's Ω, the speed filter's v
//!   and the axle's calibrated radius q_w ([`crate::calibration`]): NaN until that axle is
//!   calibrated, so that no number goes out that the sensors do not support.
//!
//! Plus the radar's absolute scale against the position fixes (the radar-integrated distance
//! between the first and the latest fix, against the fixes' own spacing), and each axle's
//! health: a tachometer that reads zero at speed has failed, a torque channel can be missing.
//!
//! Pure: frames in, estimates out; no allocation, no clock.

use vehicle_model::longitudinal::{Equipment, running_resistance};
use vehicle_model::onboard::{
    GROUND_SPEED_CHANNEL, LONGITUDINAL_ACCELERATION_CHANNEL, ODOMETRY_CHANNEL, omega_channel,
    torque_channel, wsp_channel,
};
use vehicle_model::polach::{AdhesionLevel, ContactPatch};
use vehicle_model::sensors::Frame;
use vehicle_model::{N_WHEELSETS, VehicleParams, Wheelset};

use shm_types::AxleHealth;

use crate::calibration::RadiusRatio;
use crate::position::{FIX_SD, is_position_fix};

/// σ of an axle's force at the start (N).
const INITIAL_FORCE_SD: f64 = 20e3;
/// σ of an axle's force rate at the start (N/s).
const INITIAL_FORCE_RATE_SD: f64 = 1e3;
/// How far the creep curve's slope falls below its initial value at the forces an axle
/// carries near saturation, for the time the force takes to settle after a torque step.
const SATURATION_SLOPE_RATIO: f64 = 10.0;
/// The time the axle filter's d takes to catch up with a force that has settled after a
/// torque step (s): its error falls by e in about this long.
const FILTER_CATCH_UP_S: f64 = 0.05;
/// Weight of a frame in the low-passed V̇ of the force's quasi-static part (20 frames).
const ACCELERATION_LOW_PASS: f64 = 0.05;
/// σ of the speed filter's gravity term at the start (m/s²).
const INITIAL_GRAVITY_SD: f64 = 0.1;

/// Parameters: 4 torque gains and the resistance's scale.
const N_PARAMS: usize = N_WHEELSETS + 1;
/// Index of the resistance's scale among the parameters.
const RESISTANCE: usize = N_WHEELSETS;

/// Noise levels, priors and thresholds of the longitudinal estimation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LongitudinalSettings {
    /// Frame period (s).
    pub frame_period_s: f64,
    /// Tachometer noise σ (rad/s per frame), MODEL.md §11.
    pub tachometer_sd: f64,
    /// Radar noise σ (m/s per frame), MODEL.md §11.
    pub radar_sd: f64,
    /// Longitudinal accelerometer noise σ (m/s² per frame), MODEL.md §11.
    pub acceleration_sd: f64,
    /// Random walk of each axle's F_x (N per frame).
    pub force_walk_sd: f64,
    /// Random walk of an axle's Ḟ_x (N/s per frame): F_x drifts as the speed and the
    /// adhesion change, and a random walk alone would follow a drift only by lagging.
    pub force_rate_walk_sd: f64,
    /// Random walk of an axle's F_x while its WSP (or traction control) acts (N per frame).
    pub protection_walk_sd: f64,
    /// Random walk of the accelerometer's gravity term g·gradient (m/s² per frame).
    pub gradient_walk_sd: f64,
    /// Prior σ of the radar's scale error k in the speed filter (uniform ±0.5 %: 0.0029).
    pub radar_scale_prior_sd: f64,
    /// Prior σ of each torque gain c_w (uniform ±15 % has σ 0.087).
    pub gain_prior_sd: f64,
    /// Prior σ of the running resistance's scale (uniform ±30 %: 0.17).
    pub resistance_prior_sd: f64,
    /// Frames per block of the gain fit.
    pub block_frames: u32,
    /// Lowest radar speed (m/s) at which a block is fitted and a creepage reported.
    pub min_speed: f64,
    /// A tachometer below this fraction of the radar's spin, at speed, reads implausibly.
    pub failed_tachometer_fraction: f64,
    /// Consecutive implausible frames after which a tachometer counts as failed (and
    /// plausible ones after which it counts as working again).
    pub failed_tachometer_frames: u32,
}

impl Default for LongitudinalSettings {
    /// MODEL.md §11's sensor noise at 1 kHz, 20 N per frame of force walk (settings
    /// history: docs/estimator.md), blocks of 100 frames, 5 m/s, a tachometer failed after
    /// 200 ms below 10 % of the radar's spin.
    fn default() -> Self {
        LongitudinalSettings {
            frame_period_s: 1e-3,
            tachometer_sd: 0.02,
            radar_sd: 0.05,
            acceleration_sd: 0.02,
            force_walk_sd: 20.0,
            force_rate_walk_sd: 10.0,
            protection_walk_sd: 300.0,
            gradient_walk_sd: 1e-6,
            radar_scale_prior_sd: 0.005 / 3f64.sqrt(),
            gain_prior_sd: 0.15 / 3f64.sqrt(),
            resistance_prior_sd: 0.3 / 3f64.sqrt(),
            block_frames: 100,
            min_speed: 5.0,
            failed_tachometer_fraction: 0.1,
            failed_tachometer_frames: 200,
        }
    }
}

/// A Kalman filter of `N` states with a scalar measurement of the first.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Small<const N: usize> {
    x: [f64; N],
    p: [[f64; N]; N],
}

// Index loops read as the matrix algebra they are.
#[allow(clippy::needless_range_loop)]
impl<const N: usize> Small<N> {
    fn new(x: [f64; N], sd: [f64; N]) -> Self {
        let mut p = [[0.0; N]; N];
        for i in 0..N {
            p[i][i] = sd[i] * sd[i];
        }
        Small { x, p }
    }

    /// x ← F x + u, P ← F P Fᵀ + diag(q).
    fn predict(&mut self, f: &[[f64; N]; N], u: &[f64; N], q: &[f64; N]) {
        let mut x = [0.0; N];
        let mut fp = [[0.0; N]; N];
        for i in 0..N {
            x[i] = u[i] + (0..N).map(|j| f[i][j] * self.x[j]).sum::<f64>();
            for j in 0..N {
                fp[i][j] = (0..N).map(|k| f[i][k] * self.p[k][j]).sum();
            }
        }
        for i in 0..N {
            for j in 0..N {
                self.p[i][j] = (0..N).map(|k| fp[i][k] * f[j][k]).sum();
            }
            self.p[i][i] += q[i];
        }
        self.x = x;
    }

    /// Measure x0 = z with variance r.
    fn correct(&mut self, z: f64, r: f64) {
        let s = self.p[0][0] + r;
        let k: [f64; N] = std::array::from_fn(|i| self.p[i][0] / s);
        let innovation = z - self.x[0];
        let row0 = self.p[0];
        for i in 0..N {
            self.x[i] += k[i] * innovation;
            for j in 0..N {
                self.p[i][j] -= k[i] * row0[j];
            }
        }
    }

    fn sd(&self, i: usize) -> f64 {
        self.p[i][i].max(0.0).sqrt()
    }
}

/// One axle's longitudinal estimate at a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxleEstimate {
    /// F_x, both wheels, the rail's force on the wheelset (N, + forward); NaN when not
    /// supported by the sensors.
    pub force: f64,
    /// σ of F_x (N): the filter's and the torque gain's.
    pub force_sd: f64,
    /// ξ̄_x (+ traction); NaN until calibrated, below the minimum speed or failed.
    pub creepage: f64,
    /// σ of ξ̄_x.
    pub creepage_sd: f64,
    /// What is wrong.
    pub health: AxleHealth,
}

impl AxleEstimate {
    const NONE: AxleEstimate = AxleEstimate {
        force: f64::NAN,
        force_sd: f64::NAN,
        creepage: f64::NAN,
        creepage_sd: f64::NAN,
        health: AxleHealth::empty(),
    };
}

/// One axle's tachometer watch.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct TachometerWatch {
    failed: bool,
    /// Consecutive frames against the current verdict.
    against: u32,
}

/// Sums over one block of frames for the gain fit.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Block {
    frames: u32,
    usable: bool,
    /// Σ a_x and Σ a_x (j + ½)/N over the block's frames j.
    acceleration: Ramp,
    resistance: Ramp,
    torque: [Ramp; N_WHEELSETS],
    /// Σ Ω.
    omega: [f64; N_WHEELSETS],
}

/// The plain and the rising-ramp-weighted sums of one quantity over a block.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Ramp {
    sum: f64,
    rising: f64,
}

impl Ramp {
    fn add(&mut self, value: f64, weight: f64) {
        self.sum += value;
        self.rising += value * weight;
    }

    /// ∫ f g dt (frames of `dt`) over this block and the `next`, g the triangle rising over
    /// this one and falling over the next.
    fn triangle(&self, next: &Ramp, dt: f64) -> f64 {
        dt * (self.rising + next.sum - next.rising)
    }
}

/// The torque gains and the resistance's scale: a recursive least-squares fit.
#[derive(Clone, Copy, Debug, PartialEq)]
struct BalanceFit {
    theta: [f64; N_PARAMS],
    p: [[f64; N_PARAMS]; N_PARAMS],
    blocks: u64,
}

impl BalanceFit {
    fn new(settings: &LongitudinalSettings) -> Self {
        let mut p = [[0.0; N_PARAMS]; N_PARAMS];
        for (i, row) in p.iter_mut().enumerate() {
            let sd = if i == RESISTANCE {
                settings.resistance_prior_sd
            } else {
                settings.gain_prior_sd
            };
            row[i] = sd * sd;
        }
        BalanceFit {
            theta: [1.0; N_PARAMS],
            p,
            blocks: 0,
        }
    }

    /// y = φ·θ + noise of variance r.
    fn update(&mut self, phi: &[f64; N_PARAMS], y: f64, r: f64) {
        let mut p_phi = [0.0; N_PARAMS];
        for (i, row) in self.p.iter().enumerate() {
            p_phi[i] = row.iter().zip(phi).map(|(a, b)| a * b).sum();
        }
        let s = r + phi.iter().zip(&p_phi).map(|(a, b)| a * b).sum::<f64>();
        let innovation = y - phi.iter().zip(&self.theta).map(|(a, b)| a * b).sum::<f64>();
        for i in 0..N_PARAMS {
            self.theta[i] += p_phi[i] / s * innovation;
            for j in 0..N_PARAMS {
                self.p[i][j] -= p_phi[i] * p_phi[j] / s;
            }
        }
        self.blocks += 1;
    }

    fn sd(&self, i: usize) -> f64 {
        self.p[i][i].max(0.0).sqrt()
    }
}

/// The radar's scale against the position fixes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct RadarScale {
    /// Radar-integrated distance since the start (m, radar units).
    distance: f64,
    /// (odometry position, radar distance) at the first fix.
    first: Option<(f64, f64)>,
    /// The same at the latest fix.
    latest: Option<(f64, f64)>,
    last_odometry: Option<f64>,
    fixes: u64,
}

impl RadarScale {
    fn advance(&mut self, odometry: Option<f64>, v: f64, dt: f64) {
        self.distance += v * dt;
        let Some(odo) = odometry else { return };
        let last = self.last_odometry.replace(odo);
        if last.is_some_and(|last| is_position_fix(odo - last, v * dt)) {
            let at = (odo, self.distance);
            self.first.get_or_insert(at);
            self.latest = Some(at);
            self.fixes += 1;
        }
    }

    /// (1 + k̂, σ) once two fixes are at least 100 m apart.
    fn scale(&self) -> Option<(f64, f64)> {
        let ((p0, d0), (p1, d1)) = (self.first?, self.latest?);
        let span = p1 - p0;
        (span.abs() >= 100.0).then(|| ((d1 - d0) / span, 2f64.sqrt() * FIX_SD / span.abs()))
    }
}

/// The scale of the ground-speed radar against the position fixes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpeedScale {
    /// 1 + k: the radar's reading over the true speed.
    pub scale: f64,
    /// Its σ.
    pub sd: f64,
    /// Fixes seen.
    pub fixes: u64,
}

/// One axle's torque gain or the running resistance's scale, as fitted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fitted {
    /// The value (1 = the nominal).
    pub value: f64,
    /// Its σ.
    pub sd: f64,
}

/// The longitudinal estimation of one vehicle.
#[derive(Clone, Debug)]
pub struct LongitudinalEstimator {
    settings: LongitudinalSettings,
    mass: f64,
    gravity: f64,
    radius: f64,
    spin_inertia: [f64; N_WHEELSETS],
    axles: [Option<Small<3>>; N_WHEELSETS],
    /// Each axle's torque part c_w T_w / r0 of F_qs at the previous frame (N).
    torque_force: [Option<f64>; N_WHEELSETS],
    /// Each axle's variance of F_x's lag behind its torque steps, decaying (N²).
    step_lag: [f64; N_WHEELSETS],
    /// At the last frame, each axle's F_x variance from its own filter (N²) and its
    /// torque reading over the radius, T_w / r0 (N per unit gain); NaN without a force.
    force_parts: [(f64, f64); N_WHEELSETS],
    /// Both wheels' longitudinal creep coefficient 2 f11 at the initial slope (N).
    axle_slope: f64,
    speed: Option<Small<3>>,
    /// V̇ low-passed (m/s²).
    rate_lp: f64,
    watch: [TachometerWatch; N_WHEELSETS],
    fit: BalanceFit,
    block: Block,
    previous_block: Option<Block>,
    radar: RadarScale,
    failed_tachometer_frames: u64,
    missing_torque_frames: u64,
}

impl LongitudinalEstimator {
    /// For the vehicle `params` with the standard equipment (MODEL.md §10).
    pub fn new(params: &VehicleParams, settings: LongitudinalSettings) -> Self {
        LongitudinalEstimator {
            settings,
            mass: params.total_mass(),
            gravity: params.geometry.gravity,
            radius: params.geometry.rolling_radius,
            spin_inertia: Equipment::standard().spin_inertia,
            axles: [None; N_WHEELSETS],
            torque_force: [None; N_WHEELSETS],
            step_lag: [0.0; N_WHEELSETS],
            force_parts: [(f64::NAN, f64::NAN); N_WHEELSETS],
            axle_slope: 2.0
                * ContactPatch::new(params)
                    .initial_slope(&AdhesionLevel::Dry.params())
                    .0,
            speed: None,
            rate_lp: 0.0,
            watch: [TachometerWatch::default(); N_WHEELSETS],
            fit: BalanceFit::new(&settings),
            block: Block::default(),
            previous_block: None,
            radar: RadarScale::default(),
            failed_tachometer_frames: 0,
            missing_torque_frames: 0,
        }
    }

    /// Estimate one frame of the `onboard` set, with each axle's radius calibration so far
    /// and the installed route's gradient under the vehicle (rise over run; `None` without a
    /// route: the speed filter then learns it from the radar, more slowly).
    pub fn update(
        &mut self,
        frame: &Frame,
        calibration: &[Option<RadiusRatio>; N_WHEELSETS],
        gradient: Option<f64>,
    ) -> [AxleEstimate; N_WHEELSETS] {
        let s = self.settings;
        let dt = s.frame_period_s;
        let gradient = gradient.filter(|g| g.is_finite());
        let radar = frame.channel(GROUND_SPEED_CHANNEL);
        let accel = frame.channel(LONGITUDINAL_ACCELERATION_CHANNEL);
        // The accelerometer less the route's gravity term, when known.
        let along = accel.map(|a| a - gradient.map_or(0.0, |g| self.gravity * g));
        self.update_speed(radar, along);
        let v = self.speed.map(|f| f.x[0]);
        if let Some(v) = v {
            self.radar.advance(frame.channel(ODOMETRY_CHANNEL), v, dt);
        }
        let moving = v.is_some_and(|v| v >= s.min_speed);
        // The vehicle's acceleration V̇ (m/s²): the accelerometer less the gravity terms, raw
        // for the spin's prediction and low-passed for the force's quasi-static part.
        let rate = match (along, self.speed) {
            (Some(a), Some(f)) => a - f.x[1],
            _ => 0.0,
        };
        self.rate_lp += ACCELERATION_LOW_PASS * (rate - self.rate_lp);
        let rate_lp = self.rate_lp;
        let mut out = [AxleEstimate::NONE; N_WHEELSETS];
        let omegas = Wheelset::ALL.map(|w| frame.channel(omega_channel(w)));
        let torques = Wheelset::ALL.map(|w| frame.channel(torque_channel(w)));
        self.force_parts = [(f64::NAN, f64::NAN); N_WHEELSETS];
        for w in Wheelset::ALL {
            let i = w.index();
            let (omega, torque) = (omegas[i], torques[i]);
            let e = &mut out[i];
            if self.watch_tachometer(i, omega, v) {
                e.health |= AxleHealth::TACHOMETER_FAILED;
                self.failed_tachometer_frames += 1;
                self.axles[i] = None;
                self.torque_force[i] = None;
                self.step_lag[i] = 0.0;
                continue;
            }
            if torque.is_none() {
                e.health |= AxleHealth::TORQUE_MISSING;
                self.missing_torque_frames += 1;
            }
            let (j, r) = (self.spin_inertia[i], self.radius);
            let gain = self.fit.theta[i];
            let axle = match (&mut self.axles[i], omega) {
                (Some(a), _) => a,
                (slot @ None, Some(omega)) => slot.insert(Small::new(
                    [omega, 0.0, 0.0],
                    [s.tachometer_sd, INITIAL_FORCE_SD, INITIAL_FORCE_RATE_SD],
                )),
                (None, None) => continue,
            };
            // The axle follows the vehicle: J Ω̇ = c T − r0 F_x with F_x = F_qs + d, where
            // F_qs = c T / r0 − J V̇ / r0² is the force that would keep the axle rolling with
            // the vehicle at a constant creepage, and d, the deviation, is what the filter
            // estimates: Ω̇ = V̇ / r0 − r0 d / J. A torque step moves F_qs, not d, so the filter
            // need not discover it from the spin. Without a torque reading d carries c T / r0
            // too, and F_x is not reported.
            let torque_force = torque.map(|t| gain * t / r);
            let quasi_static = torque_force.unwrap_or(0.0) - j * rate_lp / (r * r);
            // While WSP acts the force changes as fast as the valve: let it walk faster.
            let protected = frame.channel(wsp_channel(w)).is_some_and(|f| f != 0.0);
            let walk = if protected {
                s.protection_walk_sd
            } else {
                s.force_walk_sd
            };
            // F_qs settles the force only once the spin has followed a torque step: the creep
            // force is continuous (the creepage is) and reaches the new F_qs within the axle's
            // creep time constant J V / (r0² ∂F/∂ξ), milliseconds on a trailer axle at the
            // initial slope, a tenth of a second on a motored one near saturation. The filter
            // takes F_qs at once and lets d catch up from the spin (the smoother estimate:
            // feeding the step into d's variance tracked the transient but cost the run's
            // F_x R², docs/estimator.md), so its F_x is off by up to the step meanwhile: that
            // lag goes into the reported σ, decaying at the slower of the creep time constant
            // near saturation and the filter's own catching up.
            let step = match (torque_force, self.torque_force[i]) {
                (Some(now), Some(before)) => now - before,
                _ => 0.0,
            };
            self.torque_force[i] = torque_force;
            let creep_tau = SATURATION_SLOPE_RATIO * j * v.unwrap_or(0.0).max(s.min_speed)
                / (r * r * self.axle_slope);
            let tau = creep_tau.max(FILTER_CATCH_UP_S);
            self.step_lag[i] = self.step_lag[i] * (-2.0 * dt / tau).exp() + step * step;
            axle.predict(
                &[[1.0, -dt * r / j, 0.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]],
                &[dt * rate / r, 0.0, 0.0],
                &[
                    (dt * s.acceleration_sd / r).powi(2),
                    walk * walk,
                    s.force_rate_walk_sd.powi(2),
                ],
            );
            if let Some(omega) = omega {
                axle.correct(omega, s.tachometer_sd.powi(2));
            }
            if let Some(t) = torque {
                let gain_part = t * self.fit.sd(i) / r;
                e.force = quasi_static + axle.x[1];
                e.force_sd = (axle.p[1][1] + gain_part * gain_part + self.step_lag[i])
                    .max(0.0)
                    .sqrt();
                self.force_parts[i] = (axle.p[1][1].max(0.0), t / r);
            }
            match (calibration[i], self.speed) {
                (Some(q), Some(speed)) if moving && q.is_calibrated() => {
                    let (omega, v) = (axle.x[0], speed.x[0]);
                    e.creepage = omega * q.radius / v - 1.0;
                    let rel = (axle.sd(0) / omega).powi(2)
                        + (q.sd / q.radius).powi(2)
                        + (speed.sd(0) / v).powi(2);
                    e.creepage_sd = (1.0 + e.creepage) * rel.sqrt();
                }
                (q, speed) => {
                    if !q.is_some_and(|q| q.is_calibrated()) {
                        e.health |= AxleHealth::NOT_CALIBRATED;
                        // The creepage at the nominal radius: the true one offset by
                        // r0 / q_w − 1, the same all run, which the monitor may learn
                        // against the creep law (σ without the radius's part).
                        if let Some(speed) = speed.filter(|_| moving) {
                            let (omega, v) = (axle.x[0], speed.x[0]);
                            e.creepage = omega * r / v - 1.0;
                            let rel = (axle.sd(0) / omega).powi(2) + (speed.sd(0) / v).powi(2);
                            e.creepage_sd = (1.0 + e.creepage) * rel.sqrt();
                        }
                    }
                }
            }
        }
        self.gather(v, accel, &omegas, &torques, &out);
        out
    }

    /// The speed filter: predict with the accelerometer (less the route's gravity term when
    /// known), correct with the radar.
    fn update_speed(&mut self, radar: Option<f64>, accel: Option<f64>) {
        let s = self.settings;
        let dt = s.frame_period_s;
        let speed = match (&mut self.speed, radar) {
            (Some(f), _) => f,
            (slot @ None, Some(v)) => slot.insert(Small::new(
                [v, 0.0, 0.0],
                [s.radar_sd, INITIAL_GRAVITY_SD, s.radar_scale_prior_sd],
            )),
            (None, None) => return,
        };
        match accel {
            // v̇ = (1 + k)(a − g·gradient) − b: the radar's units are (1 + k) true ones.
            Some(a) => {
                let k = speed.x[2];
                speed.predict(
                    &[[1.0, -dt, dt * a], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                    &[dt * a * (1.0 + k) - dt * a * k, 0.0, 0.0],
                    &[
                        (s.acceleration_sd * dt).powi(2),
                        s.gradient_walk_sd.powi(2),
                        0.0,
                    ],
                );
            }
            // No accelerometer: the speed is a random walk of 0.5 m/s² per frame.
            None => speed.predict(
                &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                &[0.0; 3],
                &[(0.5 * dt).powi(2), 0.0, 0.0],
            ),
        }
        if let Some(v) = radar {
            speed.correct(v, s.radar_sd.powi(2));
        }
    }

    /// Whether axle `i`'s tachometer has failed, given this frame's reading and speed.
    fn watch_tachometer(&mut self, i: usize, omega: Option<f64>, v: Option<f64>) -> bool {
        let s = self.settings;
        let verdict = match (omega, v) {
            (Some(omega), Some(v)) if v >= s.min_speed => {
                Some(omega.abs() < s.failed_tachometer_fraction * v / self.radius)
            }
            // A missing reading is not a failed sensor's zero; no verdict at standstill.
            _ => None,
        };
        let watch = &mut self.watch[i];
        match verdict {
            Some(implausible) if implausible != watch.failed => {
                watch.against += 1;
                if watch.against >= s.failed_tachometer_frames.max(1) {
                    watch.failed = implausible;
                    watch.against = 0;
                }
            }
            _ => watch.against = 0,
        }
        watch.failed
    }

    /// Gather the frame into the gain fit's block; fit the block when it is full.
    fn gather(
        &mut self,
        v: Option<f64>,
        accel: Option<f64>,
        omegas: &[Option<f64>; N_WHEELSETS],
        torques: &[Option<f64>; N_WHEELSETS],
        out: &[AxleEstimate; N_WHEELSETS],
    ) {
        let s = self.settings;
        let b = &mut self.block;
        if b.frames == 0 {
            *b = Block {
                usable: true,
                ..Block::default()
            };
        }
        // Frame j of the block weighs (j + ½)/N on the rising ramp.
        let weight = (f64::from(b.frames) + 0.5) / f64::from(s.block_frames.max(1));
        b.frames += 1;
        match (v, accel) {
            (Some(v), Some(a)) if v >= s.min_speed => {
                b.acceleration.add(a, weight);
                b.resistance.add(running_resistance(v), weight);
            }
            _ => b.usable = false,
        }
        for i in 0..N_WHEELSETS {
            let failed = out[i].health.contains(AxleHealth::TACHOMETER_FAILED);
            match (torques[i], omegas[i]) {
                (Some(t), Some(omega)) if !failed => {
                    b.torque[i].add(t, weight);
                    b.omega[i] += omega;
                }
                _ => b.usable = false,
            }
        }
        if b.frames < s.block_frames.max(1) {
            return;
        }
        let done = *b;
        b.frames = 0;
        let previous = self.previous_block.replace(done);
        let Some(prev) = previous.filter(|p| p.usable && done.usable) else {
            return;
        };
        // The balance m a_x + Σ J Ω̇ / r0 = Σ c T / r0 − s R holds at every instant, so it
        // holds weighted by any g: with the triangle g over the two blocks (peak 1), the
        // spin's term integrates by parts into the difference of the blocks' mean spins,
        // ∫ Ω̇ g dt = Ω̄_this − Ω̄_previous, and the tachometers' noise averages out. The same
        // g on every term: a torque that WSP dumps within a block is weighed as its spin is.
        let (dt, n) = (s.frame_period_s, f64::from(done.frames));
        let r0 = self.radius;
        let mut y = self.mass * prev.acceleration.triangle(&done.acceleration, dt);
        let mut phi = [0.0; N_PARAMS];
        // Σ g² dt² ≈ (2N/3) dt² for the accelerometer's white noise.
        let mut noise = (self.mass * s.acceleration_sd * dt).powi(2) * 2.0 * n / 3.0;
        for (i, gain) in phi.iter_mut().take(N_WHEELSETS).enumerate() {
            let j = self.spin_inertia[i];
            y += j * (done.omega[i] - prev.omega[i]) / n / r0;
            *gain = prev.torque[i].triangle(&done.torque[i], dt) / r0;
            noise += (j / r0).powi(2) * 2.0 * s.tachometer_sd.powi(2) / n;
        }
        phi[RESISTANCE] = -prev.resistance.triangle(&done.resistance, dt);
        self.fit.update(&phi, y, noise);
    }

    /// The covariance of axles `a`'s and `b`'s fitted torque gains (the variance for
    /// `a == b`): where two axles always see the same torque only their sum is learnt, and
    /// the two are strongly anticorrelated.
    pub fn torque_gain_covariance(&self, a: Wheelset, b: Wheelset) -> f64 {
        self.fit.p[a.index()][b.index()]
    }

    /// σ of each bogie's summed F_x at the last frame (N), front then rear
    /// ([`Wheelset::BY_BOGIE`]), NaN where either axle has no force. The axles' filters' errors
    /// are independent; their torque-step lags are counted as fully correlated (one traction
    /// or brake command steps both); their torque gains' errors with the fit's covariance:
    /// where the two always see the same torque only the gains' sum is learnt, and the sum's σ
    /// is far below either axle's ([`AxleEstimate::force_sd`]).
    pub fn bogie_force_sd(&self) -> [f64; 2] {
        Wheelset::BY_BOGIE.map(|[a, b]| {
            let (i, j) = (a.index(), b.index());
            let ((own_a, lever_a), (own_b, lever_b)) = (self.force_parts[i], self.force_parts[j]);
            let gains = lever_a * lever_a * self.fit.p[i][i]
                + lever_b * lever_b * self.fit.p[j][j]
                + 2.0 * lever_a * lever_b * self.fit.p[i][j];
            let lag = self.step_lag[i].sqrt() + self.step_lag[j].sqrt();
            (own_a + own_b + gains.max(0.0) + lag * lag).sqrt()
        })
    }

    /// Axle `w`'s torque gain as fitted: the true torque over the reading.
    pub fn torque_gain(&self, w: Wheelset) -> Fitted {
        Fitted {
            value: self.fit.theta[w.index()],
            sd: self.fit.sd(w.index()),
        }
    }

    /// The running resistance's scale against Davis's nominal, as fitted.
    pub fn resistance_scale(&self) -> Fitted {
        Fitted {
            value: self.fit.theta[RESISTANCE],
            sd: self.fit.sd(RESISTANCE),
        }
    }

    /// The speed filter's ground speed in the radar's units and its σ (m/s).
    pub fn speed(&self) -> Option<(f64, f64)> {
        self.speed.map(|f| (f.x[0], f.sd(0)))
    }

    /// Axle `w`'s filtered spin and its σ (rad/s).
    pub fn spin(&self, w: Wheelset) -> Option<(f64, f64)> {
        self.axles[w.index()].map(|f| (f.x[0], f.sd(0)))
    }

    /// Blocks the gain fit has learnt from.
    pub fn fitted_blocks(&self) -> u64 {
        self.fit.blocks
    }

    /// The radar's scale from the position fixes, once two are 100 m apart.
    pub fn speed_scale(&self) -> Option<SpeedScale> {
        self.radar.scale().map(|(scale, sd)| SpeedScale {
            scale,
            sd,
            fixes: self.radar.fixes,
        })
    }

    /// Frames × axles with a failed tachometer.
    pub fn failed_tachometer_frames(&self) -> u64 {
        self.failed_tachometer_frames
    }

    /// Frames × axles without a torque reading.
    pub fn missing_torque_frames(&self) -> u64 {
        self.missing_torque_frames
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vehicle_model::onboard::N_ONBOARD_CHANNELS;

    /// A noise-free braking run at 1 kHz, consistent with the model: each axle rolls with the
    /// vehicle (Ω = V / r0), carries `force(t, w)` (N), and its torque reading is the torque
    /// that needs, J Ω̇ + r0 F_x, over `gain[w]`; V̇ = (Σ F_x − R(V)) / m.
    struct Braking {
        params: VehicleParams,
        gain: [f64; N_WHEELSETS],
        radar_scale: f64,
    }

    impl Braking {
        /// The `ward2011` vehicle with exact torque readings and radar.
        fn exact() -> Self {
            Braking {
                params: VehicleParams::ward2011(),
                gain: [1.0; N_WHEELSETS],
                radar_scale: 0.0,
            }
        }

        fn frames(
            &self,
            seconds: f64,
            force: impl Fn(f64, usize) -> f64,
        ) -> Vec<(Frame, [f64; N_WHEELSETS])> {
            let m = self.params.total_mass();
            let r0 = self.params.geometry.rolling_radius;
            let j = Equipment::standard().spin_inertia;
            let (dt, mut v, mut s): (f64, f64, f64) = (1e-3, 30.0, 0.0);
            let mut out = Vec::new();
            for k in 0..(seconds / dt) as u64 {
                let t = k as f64 * dt;
                let fx: [f64; N_WHEELSETS] = std::array::from_fn(|w| force(t, w));
                let vdot = (fx.iter().sum::<f64>() - running_resistance(v)) / m;
                let mut values = [0.0; N_ONBOARD_CHANNELS];
                for w in Wheelset::ALL {
                    let i = w.index();
                    values[omega_channel(w)] = v / r0;
                    values[torque_channel(w)] = (j[i] * vdot / r0 + r0 * fx[i]) / self.gain[i];
                }
                values[GROUND_SPEED_CHANNEL] = (1.0 + self.radar_scale) * v;
                values[LONGITUDINAL_ACCELERATION_CHANNEL] = vdot;
                // A position fix every 200 m, exact.
                values[ODOMETRY_CHANNEL] = s - s.rem_euclid(200.0);
                out.push((Frame::new(k, t, f64::NAN, f64::NAN, &values), fx));
                v += vdot * dt;
                s += v * dt;
            }
            out
        }
    }

    /// A noise-free run in which each axle's creep force follows its spin: F_x = S ξ̄_x with
    /// ξ̄_x = Ω r0 / V − 1 and J Ω̇ = T − r0 F_x, so that after a torque step the force
    /// settles within J V / (r0² S). The trailer axles brake at a held torque; the motored
    /// ones step from traction `before` to braking `after` (N m) at `step_s`. Exact torque
    /// readings and radar. Each frame with the true forces.
    fn torque_step(
        slope: f64,
        (before, after): (f64, f64),
        step_s: f64,
        seconds: f64,
    ) -> Vec<(Frame, [f64; N_WHEELSETS])> {
        let params = VehicleParams::ward2011();
        let m = params.total_mass();
        let r0 = params.geometry.rolling_radius;
        let j = Equipment::standard().spin_inertia;
        let (dt, mut v, mut s): (f64, f64, f64) = (1e-3, 30.0, 0.0);
        let mut omega = [v / r0; N_WHEELSETS];
        let mut out = Vec::new();
        for k in 0..(seconds / dt) as u64 {
            let t = k as f64 * dt;
            let torque: [f64; N_WHEELSETS] = std::array::from_fn(|i| match i {
                0 | 1 => -1400.0,
                _ if t < step_s => before,
                _ => after,
            });
            let fx = omega.map(|o| slope * (o * r0 / v - 1.0));
            let vdot = (fx.iter().sum::<f64>() - running_resistance(v)) / m;
            let mut values = [0.0; N_ONBOARD_CHANNELS];
            for w in Wheelset::ALL {
                let i = w.index();
                values[omega_channel(w)] = omega[i];
                values[torque_channel(w)] = torque[i];
            }
            values[GROUND_SPEED_CHANNEL] = v;
            values[LONGITUDINAL_ACCELERATION_CHANNEL] = vdot;
            values[ODOMETRY_CHANNEL] = s - s.rem_euclid(200.0);
            out.push((Frame::new(k, t, f64::NAN, f64::NAN, &values), fx));
            // The spin in 20 substeps: a trailer axle's creep mode is a few ms.
            for _ in 0..20 {
                for i in 0..N_WHEELSETS {
                    let f = slope * (omega[i] * r0 / v - 1.0);
                    omega[i] += (torque[i] - r0 * f) / j[i] * dt / 20.0;
                }
            }
            v += vdot * dt;
            s += v * dt;
        }
        out
    }

    /// After a motored axle's torque steps from traction to braking, its creep force takes
    /// J V / (r0² S) to follow (0.14 s at a tenth of the initial slope, near saturation):
    /// every frame's F_x within 3 σ of the truth through the transient, and σ and error
    /// small again once settled. (Without the lag's term in σ the worst frame is 15.6 σ off.)
    #[test]
    fn through_a_torque_step_the_force_sd_covers_the_creep_lag() {
        let params = VehicleParams::ward2011();
        let initial = 2.0
            * ContactPatch::new(&params)
                .initial_slope(&AdhesionLevel::Dry.params())
                .0;
        let frames = torque_step(initial / 10.0, (900.0, -2700.0), 20.0, 21.5);
        let mut l = estimator();
        let mut worst = 0.0_f64;
        let mut settled = [AxleEstimate::NONE; N_WHEELSETS];
        let mut stepped = settled;
        for (f, truth) in &frames {
            let e = l.update(f, &[None; N_WHEELSETS], Some(0.0));
            let t = f.t;
            if (20.0..20.001).contains(&t) {
                stepped = e;
            }
            if t >= 20.0 {
                for i in [2, 3] {
                    worst = worst.max((e[i].force - truth[i]).abs() / e[i].force_sd);
                }
            }
            settled = e;
        }
        eprintln!("worst frame after the step: {worst:.2} σ");
        assert!(worst < 3.0, "worst error {worst} σ");
        for i in [2, 3] {
            // Settled: the σ of the new torque's gain, no longer the step's.
            assert!(
                settled[i].force_sd < 0.1 * stepped[i].force_sd
                    && (settled[i].force - frames.last().unwrap().1[i]).abs() < 100.0,
                "{:?} against {:?}",
                settled[i],
                stepped[i]
            );
        }
    }

    fn estimator() -> LongitudinalEstimator {
        LongitudinalEstimator::new(&VehicleParams::ward2011(), LongitudinalSettings::default())
    }

    #[test]
    fn the_body_balance_learns_each_torque_gain_when_the_axles_torques_differ() {
        let b = Braking {
            gain: [0.9, 1.12, 0.95, 1.05],
            ..Braking::exact()
        };
        // Each axle's brake force varies in its own rhythm, as WSP and the blending make it.
        let frames = b.frames(40.0, |t, w| {
            -6e3 * (1.0 + 0.3 * (t * (0.7 + 0.45 * w as f64)).sin())
        });
        let mut l = estimator();
        let mut last = [AxleEstimate::NONE; N_WHEELSETS];
        let mut half_way = last;
        for (k, (f, _)) in frames.iter().enumerate() {
            last = l.update(f, &[None; N_WHEELSETS], Some(0.0));
            if k == frames.len() / 2 {
                half_way = last;
            }
        }
        for w in Wheelset::ALL {
            let g = l.torque_gain(w);
            assert!(
                (g.value - b.gain[w.index()]).abs() < 2e-3 && g.sd < 0.01,
                "{}: {g:?}",
                w.name()
            );
        }
        let r = l.resistance_scale();
        assert!((r.value - 1.0).abs() < 0.02, "{r:?}");
        let truth = frames.last().unwrap().1;
        for w in Wheelset::ALL {
            let (e, t) = (last[w.index()], truth[w.index()]);
            assert!(
                (e.force - t).abs() < 30.0,
                "{}: {e:?} against {t}",
                w.name()
            );
            // No calibration given: the axle says so. Half-way, at speed, the creepage at
            // the nominal radius (the true one here, whose radius is r0); at the end, below
            // the lowest speed, none.
            assert_eq!(e.health, AxleHealth::NOT_CALIBRATED);
            assert!(e.creepage.is_nan(), "{e:?}");
            let h = half_way[w.index()];
            assert_eq!(h.health, AxleHealth::NOT_CALIBRATED);
            assert!(h.creepage.is_finite() && h.creepage_sd > 0.0, "{h:?}");
        }
    }

    #[test]
    fn with_equal_torques_only_their_sum_is_learnt_and_each_force_sd_covers_its_error() {
        let b = Braking {
            gain: [0.9, 1.12, 0.95, 1.05],
            ..Braking::exact()
        };
        // The same torque reading on a bogie's two axles: their forces differ by the gains
        // alone. For the first 10 s the rear (motored) bogie alone, as in electric braking;
        // then all four, as with the friction brake.
        let read = 2.5e3;
        let r0 = b.params.geometry.rolling_radius;
        let frames = b.frames(30.0, |t, w| {
            if t < 10.0 && w < 2 {
                0.0
            } else {
                -read * b.gain[w] / r0
            }
        });
        let mut l = estimator();
        let mut last = [AxleEstimate::NONE; N_WHEELSETS];
        for (f, _) in &frames {
            last = l.update(f, &[None; N_WHEELSETS], Some(0.0));
        }
        let truth = frames.last().unwrap().1;
        let (sum_e, sum_t): (f64, f64) = (last.iter().map(|e| e.force).sum(), truth.iter().sum());
        assert!(
            (sum_e - sum_t).abs() < 0.005 * sum_t.abs(),
            "{sum_e} against {sum_t}"
        );
        for w in Wheelset::ALL {
            let (e, t) = (last[w.index()], truth[w.index()]);
            let g = l.torque_gain(w);
            // Not told apart: each gain stays near its prior spread, and the force's σ with it.
            assert!(g.sd > 0.03, "{}: {g:?}", w.name());
            assert!(
                (e.force - t).abs() < 3.0 * e.force_sd && e.force_sd > 200.0,
                "{}: {e:?} against {t}",
                w.name()
            );
        }
        // A bogie's summed force: its axles' split cancels and the bogies' split was learnt
        // while the rear one braked alone, so its σ is below half of either axle's and still
        // covers its error; summed as if independent it would be √2 times theirs.
        for ([a, b], sd) in Wheelset::BY_BOGIE.into_iter().zip(l.bogie_force_sd()) {
            let (ea, eb) = (last[a.index()], last[b.index()]);
            let error = ea.force + eb.force - truth[a.index()] - truth[b.index()];
            assert!(
                sd < 0.5 * ea.force_sd.min(eb.force_sd) && error.abs() < 3.0 * sd,
                "{}+{}: σ {sd} against {} and {}, error {error}",
                a.name(),
                b.name(),
                ea.force_sd,
                eb.force_sd
            );
        }
        // Without a force on one axle, no sum.
        let f = frames.last().unwrap().0;
        let mut values = f.values;
        values[torque_channel(Wheelset::RR)] = f64::NAN;
        let missing = Frame::new(f.seq + 1, f.t + 1e-3, f.speed, f.position, &values);
        l.update(&missing, &[None; N_WHEELSETS], Some(0.0));
        let [front, rear] = l.bogie_force_sd();
        assert!(rear.is_nan() && front.is_finite());
    }

    #[test]
    fn a_tachometer_reading_zero_at_speed_fails_its_axle_alone_and_recovers() {
        let b = Braking::exact();
        let mut frames = b.frames(3.0, |_, _| -3e3);
        let ff = omega_channel(Wheelset::FF);
        for (f, _) in &mut frames[1000..2000] {
            f.values[ff] = 0.0;
        }
        let mut l = estimator();
        let out: Vec<_> = frames
            .iter()
            .map(|(f, _)| l.update(f, &[None; N_WHEELSETS], None))
            .collect();
        let failed = |k: usize| out[k][0].health.contains(AxleHealth::TACHOMETER_FAILED);
        // Failed after 200 frames of zero, working again 200 frames after it reads again.
        assert!(!failed(1198) && failed(1199) && failed(1999));
        assert!(failed(2198) && !failed(2199));
        assert!(out[1500][0].force.is_nan() && out[1500][0].creepage.is_nan());
        // The other axles carry on: a force, and only the want of a calibration flagged.
        assert!(
            out[1500][1..]
                .iter()
                .all(|e| e.force.is_finite() && e.health == AxleHealth::NOT_CALIBRATED)
        );
        assert_eq!(l.failed_tachometer_frames(), 1000);
    }

    #[test]
    fn a_missing_torque_reading_is_flagged_and_gives_no_force() {
        let b = Braking::exact();
        let mut frames = b.frames(1.0, |_, _| -3e3);
        let rr = torque_channel(Wheelset::RR);
        for (f, _) in &mut frames[500..600] {
            f.valid &= !(1 << rr);
            f.values[rr] = f64::NAN;
        }
        let mut l = estimator();
        let out: Vec<_> = frames
            .iter()
            .map(|(f, _)| l.update(f, &[None; N_WHEELSETS], None))
            .collect();
        assert!(out[550][3].health.contains(AxleHealth::TORQUE_MISSING));
        assert!(out[550][3].force.is_nan() && out[550][2].force.is_finite());
        assert!(!out[650][3].health.contains(AxleHealth::TORQUE_MISSING));
        assert!(out[650][3].force.is_finite());
        assert_eq!(l.missing_torque_frames(), 100);
    }

    #[test]
    fn the_radar_scale_comes_from_the_fixes_and_the_creepage_from_the_calibrated_radius() {
        let b = Braking {
            radar_scale: 0.004,
            ..Braking::exact()
        };
        let frames = b.frames(25.0, |_, _| -3e3);
        let r0 = b.params.geometry.rolling_radius;
        // Each axle rolls at the vehicle's speed: its radius in the radar's units is
        // (1 + k) r0, known to 1e-6.
        let q = RadiusRatio {
            radius: (1.0 + b.radar_scale) * r0,
            sd: 1e-6 * r0,
            frames: 10_000,
            steady: true,
            spin_compliance: 0.0,
            carried: false,
        };
        let mut l = estimator();
        let mut last = [AxleEstimate::NONE; N_WHEELSETS];
        for (f, _) in &frames {
            last = l.update(f, &[Some(q); N_WHEELSETS], Some(0.0));
        }
        let s = l.speed_scale().expect("fixes 200 m apart");
        assert!(s.fixes >= 3, "{s:?}");
        // Exact fixes, up to the 3 cm a frame runs past a balise.
        assert!((s.scale - 1.004).abs() < 2e-4, "{s:?}");
        for e in last {
            assert!(e.creepage.abs() < 2e-5 && e.creepage_sd < 3e-4, "{e:?}");
            assert!(e.health.is_empty());
        }
    }
}
