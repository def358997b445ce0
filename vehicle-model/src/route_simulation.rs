//! A run along a route (MODEL.md §9–§10): the lateral and yaw states on the route's curves
//! and cant ([`crate::curving`]), each axle's spin with its traction or brake torque and its
//! true rolling radius, the vehicle's speed from the force balance, and the driver that
//! follows the route's speed plan with wheel slide protection per axle at the frame rate. The
//! torques are decided once per frame and held over its RK4 steps, so a run with the step
//! halved takes the same valve decisions.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::adhesion::AdhesionSchedule;
use crate::body::{Body, N_MECH, N_WHEELSETS, Wheelset};
use crate::contact::WheelsetContact;
use crate::curving::{CurvingDynamics, RouteEnvironment, Travel};
use crate::dynamics::{MechState, rk4, rk4_from_slope};
use crate::error::ModelError;
use crate::longitudinal::{
    AxleCommand, CREEP_SPEED_FLOOR, Equipment, Protection, applied_torque, running_resistance,
};
use crate::onboard::{
    LongitudinalState, ODOMETER_AXLE, ODOMETRY_CHANNEL, OnboardSensors, SensorErrors,
};
use crate::params::VehicleParams;
use crate::route::Route;
use crate::sensors::{MAX_CHANNELS, NoiseSigmas, SensorSet};
use crate::simulation::{LongitudinalTruth, Sample, Truth};
use crate::speed_plan::{PlanLimits, SpeedPlan};
use crate::track::{TrackAlignment, TrackLevel, TrackTable};

/// States of a route run: the 28 track-relative mechanical states, then each axle's spin Ω
/// (rad/s), the body centre's distance travelled s (m) and the speed V (m/s).
pub const N_ROUTE_STATES: usize = N_MECH + N_WHEELSETS + 2;
const OMEGA: usize = N_MECH;
const S: usize = N_MECH + N_WHEELSETS;
const V: usize = S + 1;

/// The state vector of a route run.
pub type RouteState = [f64; N_ROUTE_STATES];

/// Largest seeded wear offset of an axle's rolling radius from r0 (MODEL.md §11: ±1 %).
pub const RADIUS_OFFSET: f64 = 0.01;

/// Above this speed (m/s) a route run's RK4 step is doubled. The stiff mode is each axle's
/// spin, 2 f11 r_w² / (J_w V): estimated at about 2 500 s⁻¹ on a trailer axle on dry rail at 10 m/s, so
/// h λ = 1.2 at 0.5 ms, inside RK4's stability limit of 2.8; below, it grows as 1/V to the
/// creep-speed floor and the step stays at `max_step`. Checked by the step-halving test on
/// `line` (0.5 against 0.25 ms above this speed: every lumped force and moment within 2.8e-4
/// of its rms, the bound 1e-3) and the energy balance.
pub const DOUBLE_STEP_ABOVE: f64 = 10.0;

/// What a route run is set up with.
#[derive(Clone, Debug)]
pub struct RouteRun {
    /// The route (its adhesion schedule is the run's).
    pub route: Route,
    /// Master seed: noise, track irregularities, wheel radii.
    pub seed: u64,
    /// Frame rate (Hz).
    pub rate: f64,
    /// Largest RK4 step (s) below [`DOUBLE_STEP_ABOVE`]; above that speed the run takes
    /// twice it when a frame holds an even number of steps.
    pub max_step: f64,
    /// Irregularity level.
    pub track: TrackLevel,
    /// Sensor set and noise.
    pub sensors: SensorSet,
    /// Noise standard deviations.
    pub noise: NoiseSigmas,
    /// Cut the run after this long (s); `None`: until the train stops at the route's end.
    pub duration: Option<f64>,
    /// How the driver (or ATO) drives.
    pub driver: DriverStyle,
    /// The vehicle's own seed: its wheels' rolling radii and its sensors' systematic errors
    /// (torque gains, radar scale), which a vehicle keeps from run to run while the noise and
    /// the track change; `None`: [`RouteRun::seed`].
    pub vehicle: Option<u64>,
}

/// How the driver (or ATO) follows the speed plan.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum DriverStyle {
    /// Proportional on the speed error, power or brake at every frame above 5 m/s (the
    /// motored axles never roll free); the shipped figures use it.
    #[default]
    Tracking,
    /// An energy-saving ATO: where the plan is level it switches the power off and coasts
    /// until 1 m/s below the plan, then motors back; the traction force ramped at 80 kN/s (a
    /// traction controller's jerk limit). The motored axles roll free while it coasts.
    Coasting,
}

impl DriverStyle {
    /// `tracking` or `coasting`.
    pub const fn name(self) -> &'static str {
        match self {
            DriverStyle::Tracking => "tracking",
            DriverStyle::Coasting => "coasting",
        }
    }

    /// Parse [`DriverStyle::name`].
    pub fn from_name(name: &str) -> Result<Self, ModelError> {
        match name {
            "tracking" => Ok(DriverStyle::Tracking),
            "coasting" => Ok(DriverStyle::Coasting),
            other => Err(ModelError::UnknownPreset {
                kind: "driver",
                name: other.into(),
                known: "tracking, coasting".into(),
            }),
        }
    }
}

impl RouteRun {
    /// `route` as the shipped scenarios run: seed 1, 1 kHz frames, RK4 at 0.25 ms, the
    /// low-level track, full-state sensors, the default noise, until the end.
    pub fn standard(route: Route) -> Self {
        RouteRun {
            route,
            seed: 1,
            rate: 1000.0,
            max_step: 2.5e-4,
            track: TrackLevel::Low,
            sensors: SensorSet::FullState,
            noise: NoiseSigmas::default(),
            duration: None,
            driver: DriverStyle::Tracking,
            vehicle: None,
        }
    }
}

/// The equations of a route run.
#[derive(Clone, Debug)]
pub struct RouteDynamics {
    curving: CurvingDynamics,
    equipment: Equipment,
    radius: [f64; N_WHEELSETS],
    mass: f64,
    gravity: f64,
}

/// The forces of one evaluation.
#[derive(Clone, Copy, Debug)]
pub struct RouteForces {
    /// Wheel–rail forces per wheelset.
    pub contacts: [WheelsetContact; N_WHEELSETS],
    /// V̇ (m/s²).
    pub vdot: f64,
    /// The torque applied to each axle (N m, + traction).
    pub torque: [f64; N_WHEELSETS],
}

impl RouteDynamics {
    /// The vehicle of `params` with the standard equipment and these true rolling radii (m).
    pub fn new(params: &VehicleParams, radius: [f64; N_WHEELSETS]) -> Self {
        RouteDynamics {
            curving: CurvingDynamics::new(params, 0.0, 0.0),
            equipment: Equipment::standard(),
            radius,
            mass: params.total_mass(),
            gravity: params.geometry.gravity,
        }
    }

    /// Longitudinal position of body `b` ahead of the body centre (m).
    pub fn body_x(&self, b: Body) -> f64 {
        self.curving.body_x(b)
    }

    /// The true rolling radii (m).
    pub fn radius(&self) -> [f64; N_WHEELSETS] {
        self.radius
    }

    /// The equipment.
    pub fn equipment(&self) -> &Equipment {
        &self.equipment
    }

    /// Mean longitudinal creepage of each axle, ξ̄_x = (Ω r_w − V)/V_c, V_c the speed with
    /// its floor ([`CREEP_SPEED_FLOOR`]).
    pub fn mean_creepage(&self, x: &RouteState) -> [f64; N_WHEELSETS] {
        let v = x[V];
        let vc = v.max(CREEP_SPEED_FLOOR);
        std::array::from_fn(|i| (x[OMEGA + i] * self.radius[i] - v) / vc)
    }

    /// ẋ and the forces.
    pub fn derivative(
        &self,
        x: &RouteState,
        command: &AxleCommand,
        env: &RouteEnvironment,
        dx: &mut RouteState,
    ) -> RouteForces {
        let v = x[V];
        let travel = Travel {
            s: x[S],
            v,
            vdot: 0.0,
            creep_speed: v.max(CREEP_SPEED_FLOOR),
        };
        let xi = self.mean_creepage(x);
        let mech: &MechState = x[..N_MECH].try_into().expect("28 states");
        let mut dmech = [0.0; N_MECH];
        let gradient = env.route.gradient(x[S]);
        let (mass, g) = (self.mass, self.gravity);
        let mut vdot = 0.0;
        let contacts =
            self.curving
                .derivative_with(&travel, mech, env, Some(&xi), &mut dmech, |c| {
                    let fx: f64 = c.iter().map(|c| c.longitudinal_force).sum();
                    vdot = (fx - running_resistance(v) - mass * g * gradient) / mass;
                    vdot
                });
        dx[..N_MECH].copy_from_slice(&dmech);
        let torque = self.spin_rates(x, command, &contacts.map(|c| c.longitudinal_force), dx);
        dx[S] = v;
        dx[V] = vdot;
        RouteForces {
            contacts,
            vdot,
            torque,
        }
    }

    /// Each axle's Ω̇ into `dx` under `command`, with the axles' longitudinal forces `fx`
    /// (N) at state `x`; returns the applied torques (N m).
    fn spin_rates(
        &self,
        x: &RouteState,
        command: &AxleCommand,
        fx: &[f64; N_WHEELSETS],
        dx: &mut RouteState,
    ) -> [f64; N_WHEELSETS] {
        let torque: [f64; N_WHEELSETS] = std::array::from_fn(|i| {
            applied_torque(command.traction[i], command.brake[i], x[OMEGA + i])
        });
        for i in 0..N_WHEELSETS {
            dx[OMEGA + i] = (torque[i] - self.radius[i] * fx[i]) / self.equipment.spin_inertia[i];
        }
        torque
    }

    /// One RK4 step of length `h` with the torques held, from the derivative `dx` and forces
    /// of [`RouteDynamics::derivative`] at `x` under another command: only the spin rates
    /// depend on the command, so they are recomputed and the rest reused (the step is the
    /// same to the bit as [`RouteDynamics::rk4_step`], one evaluation cheaper).
    pub fn rk4_step_reusing(
        &self,
        x: &mut RouteState,
        h: f64,
        command: &AxleCommand,
        env: &RouteEnvironment,
        mut dx: RouteState,
        forces: &RouteForces,
    ) {
        let fx = forces.contacts.map(|c| c.longitudinal_force);
        self.spin_rates(x, command, &fx, &mut dx);
        rk4_from_slope(
            |_, x, dx| {
                self.derivative(x, command, env, dx);
            },
            0.0,
            x,
            h,
            &dx,
        );
    }

    /// One RK4 step of length `h` with the torques held.
    pub fn rk4_step(
        &self,
        x: &mut RouteState,
        h: f64,
        command: &AxleCommand,
        env: &RouteEnvironment,
    ) {
        rk4(
            |_, x, dx| {
                self.derivative(x, command, env, dx);
            },
            0.0,
            x,
            h,
        );
    }

    /// Kinetic energy: translation of the whole vehicle, spin of the axles, and the lateral
    /// and yaw motion relative to the track (J).
    pub fn kinetic_energy(&self, x: &RouteState, params: &VehicleParams) -> f64 {
        let mut e = 0.5 * self.mass * x[V] * x[V];
        for i in 0..N_WHEELSETS {
            e += 0.5 * self.equipment.spin_inertia[i] * x[OMEGA + i] * x[OMEGA + i];
        }
        for b in Body::ALL {
            let (m, inertia) = params.mass_and_inertia(b);
            e += 0.5 * m * x[b.state_ydot()].powi(2) + 0.5 * inertia * x[b.state_psidot()].powi(2);
        }
        e
    }
}

/// The driver (or ATO): follows the speed plan, stops at every stop for its dwell and at the
/// end, with wheel slide protection and traction control per axle.
#[derive(Clone, Debug)]
pub struct Driver {
    plan: SpeedPlan,
    /// Stops still to make (distance travelled, dwell), the route's end last.
    stops: Vec<(f64, f64)>,
    next: usize,
    dwell_until: Option<f64>,
    protection: [Protection; N_WHEELSETS],
    last_omega: Option<[f64; N_WHEELSETS]>,
    /// Each axle's rim acceleration, low-passed over [`Driver::DECEL_FILTER_S`] (m/s²).
    rim_accel: [f64; N_WHEELSETS],
    nominal_radius: f64,
    mass: f64,
    gravity: f64,
    /// The plan's braking rate (m/s²).
    plan_brake: f64,
    style: DriverStyle,
    /// Cruising with the power off, until the speed falls [`Driver::COAST_BAND`] below the
    /// plan's.
    coasting: bool,
    /// The traction force being applied, before traction control (N): it follows the
    /// demand at most [`Driver::TRACTION_RAMP`].
    traction_force: f64,
    finished: bool,
}

impl Driver {
    /// Proportional gain on the speed error (1/s).
    const GAIN: f64 = 0.8;
    /// Time constant of the WSP's deceleration signal (s): a brake application's first
    /// milliseconds, before the creep force builds, are not a slide.
    const DECEL_FILTER_S: f64 = 0.02;
    /// A stop is made within this distance of its point (m) at below this speed (m/s).
    const STOP_WINDOW: (f64, f64) = (5.0, 0.3);
    /// Within this distance of a stop's point, or past it, the driver brakes to rest (m).
    const OVERRUN_FROM: f64 = 0.5;
    /// [`DriverStyle::Coasting`]: where the plan is level (its rate below this, m/s²) and the
    /// speed within [`Driver::COAST_FROM`] of it, the ATO switches the power off and coasts
    /// until the speed has fallen [`Driver::COAST_BAND`] below the plan's (m/s), as energy-saving
    /// ATOs do; then it motors back. Braking to hold the plan (downhill) is not affected.
    const COAST_LEVEL: f64 = 1e-3;
    const COAST_FROM: f64 = 0.1;
    const COAST_BAND: f64 = 1.0;
    /// [`DriverStyle::Coasting`]: the traction force's largest rate of change (N/s), the full
    /// 40 kN over half a second, a traction controller's jerk limit. Switching the power on
    /// or off in one frame would make the forces depend on which frame the switch fell in.
    /// The brakes are not ramped: the stopping logic needs them at once, and they switch on
    /// only from a braking demand.
    const TRACTION_RAMP: f64 = 80e3;

    /// A driver of `style` for `route` on `params`' vehicle.
    pub fn new(route: &Route, params: &VehicleParams, style: DriverStyle) -> Self {
        let mass = Equipment::standard().effective_mass(params);
        let mut stops: Vec<(f64, f64)> = route.stops().iter().map(|s| (s.s, s.dwell_s)).collect();
        stops.push((route.length(), 0.0));
        let limits = PlanLimits::service(mass);
        Driver {
            plan: SpeedPlan::new(route, limits),
            plan_brake: limits.brake,
            style,
            coasting: false,
            traction_force: 0.0,
            stops,
            next: 0,
            dwell_until: None,
            protection: [Protection::default(); N_WHEELSETS],
            last_omega: None,
            rim_accel: [0.0; N_WHEELSETS],
            nominal_radius: params.geometry.rolling_radius,
            mass,
            gravity: params.geometry.gravity,
            finished: false,
        }
    }

    /// The train has stopped at the route's end.
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// The speed plan.
    pub fn plan(&self) -> &SpeedPlan {
        &self.plan
    }

    /// The torques for the next frame of `period` (s), from what the train knows.
    pub fn command(
        &mut self,
        reading: &TrainReading,
        equipment: &Equipment,
        period: f64,
    ) -> AxleCommand {
        let TrainReading {
            t,
            s,
            v,
            omega,
            gradient,
        } = *reading;
        let omega = &omega;
        let r0 = self.nominal_radius;
        let m = self.mass;
        let hold = AxleCommand {
            traction: [0.0; N_WHEELSETS],
            // Enough to hold the train on a 40 ‰ gradient.
            brake: [m * self.gravity * 0.05 / 4.0 * r0; N_WHEELSETS],
            protection_active: [false; N_WHEELSETS],
        };
        if self.finished {
            self.traction_force = 0.0;
            return hold;
        }
        if let Some(until) = self.dwell_until {
            if t < until {
                self.traction_force = 0.0;
                return hold;
            }
            self.dwell_until = None;
            self.next += 1;
        }
        let mut to_go = f64::INFINITY;
        if let Some(&(stop, dwell)) = self.stops.get(self.next) {
            to_go = stop - s;
            if to_go < Self::STOP_WINDOW.0 && v < Self::STOP_WINDOW.1 {
                // Made, also after an overrun: the stop is where the train came to rest.
                if self.next + 1 == self.stops.len() {
                    self.finished = true;
                } else {
                    self.dwell_until = Some(t + dwell);
                }
                return hold;
            }
        }
        // At or past the stop's point and still moving (the last metres of a stop, or an
        // overrun on low adhesion): brake to rest; the plan beyond the stop is for the
        // next leg, after the dwell.
        let overrun = to_go <= Self::OVERRUN_FROM;
        // Past the last stop made, the plan's speed ahead; its slope feeds forward.
        let target = self.plan.speed(s + v * period);
        let ahead = self.plan.speed(s + 1.0);
        let slope = (ahead - self.plan.speed(s)) * v.max(0.5);
        let mut accel = Self::GAIN * (target - v) + slope;
        // On the braking curve to a stop, brake for the distance left: v² / (2 d) lands
        // there (adhesion allowing), where tracking the plan would lag and overrun.
        let stopping = v * v / (2.0 * to_go.max(0.5));
        let mut stopping_brake = false;
        if overrun {
            accel = -stopping.max(self.plan_brake);
            stopping_brake = true;
        } else if to_go > 0.0 && stopping > 0.9 * self.plan_brake {
            accel = -stopping;
            stopping_brake = true;
        }
        let level = slope.abs() < Self::COAST_LEVEL;
        let may_coast = self.style == DriverStyle::Coasting;
        if !may_coast || !level || stopping_brake || v < target - Self::COAST_BAND {
            self.coasting = false;
        } else if v >= target - Self::COAST_FROM {
            self.coasting = true;
        }
        let force = m * accel + running_resistance(v) + m * self.gravity * gradient;
        let mut traction = [0.0; N_WHEELSETS];
        let mut brake = [0.0; N_WHEELSETS];
        let braking = force < 0.0;
        let demand = if braking || self.coasting {
            0.0
        } else {
            force
                .min(equipment.max_traction)
                .min(equipment.max_power / v.max(1.0))
        };
        if braking {
            // Power off at once when the brakes are called for.
            self.traction_force = 0.0;
            let f = (-force).min(m * equipment.service_brake);
            brake = [f / 4.0 * r0; N_WHEELSETS];
        } else {
            self.traction_force = match self.style {
                DriverStyle::Coasting => {
                    let step = Self::TRACTION_RAMP * period;
                    self.traction_force + (demand - self.traction_force).clamp(-step, step)
                }
                // The demand itself, bit for bit as before the coasting driver existed.
                DriverStyle::Tracking => demand,
            };
            let motored = equipment.motored.iter().filter(|m| **m).count() as f64;
            for (i, t) in traction.iter_mut().enumerate() {
                if equipment.motored[i] {
                    *t = self.traction_force / motored * r0;
                }
            }
        }
        // Slip from what the train measures: the spin at the nominal radius against V.
        let last = self.last_omega.unwrap_or(*omega);
        let mut protection_active = [false; N_WHEELSETS];
        for i in 0..N_WHEELSETS {
            let slip = (omega[i] * r0 - v).abs() / v.max(CREEP_SPEED_FLOOR);
            let raw = (omega[i] - last[i]) * r0 / period;
            let k = (period / Self::DECEL_FILTER_S).min(1.0);
            self.rim_accel[i] += k * (raw - self.rim_accel[i]);
            let factor = self.protection[i].step(slip, self.rim_accel[i], braking, period);
            traction[i] *= factor;
            brake[i] *= factor;
            protection_active[i] = self.protection[i].active();
        }
        self.last_omega = Some(*omega);
        AxleCommand {
            traction,
            brake,
            protection_active,
        }
    }
}

/// What the driver reads at a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrainReading {
    /// Time (s).
    pub t: f64,
    /// Distance travelled (m).
    pub s: f64,
    /// Speed (m/s).
    pub v: f64,
    /// Axle spins (rad/s).
    pub omega: [f64; N_WHEELSETS],
    /// Gradient (+ uphill).
    pub gradient: f64,
}

/// A running route simulation: one [`Sample`] per frame.
pub struct RouteSimulation {
    dynamics: RouteDynamics,
    driver: Driver,
    route: Route,
    irregularity: TrackTable,
    adhesion: AdhesionSchedule,
    sensors: SensorSet,
    sigmas: Vec<f64>,
    noise: ChaCha8Rng,
    /// The longitudinal sensors of the onboard set.
    onboard: Option<OnboardSensors>,
    /// The derivative and forces at `state` that the last sample computed, for the next
    /// frame's first RK4 slope.
    slope: Option<(RouteState, RouteForces)>,
    state: RouteState,
    command: AxleCommand,

    seq: u64,
    frame_period: f64,
    steps_per_frame: usize,
    max_frames: u64,
    /// Frames to run on after the train stops at the end (1 s).
    tail: u64,
}

impl RouteSimulation {
    /// Prepare a run.
    pub fn new(params: &VehicleParams, run: &RouteRun) -> Result<Self, ModelError> {
        params.validate()?;
        if !(run.rate.is_finite() && run.rate > 0.0) {
            return Err(ModelError::invalid("rate", "must be > 0 Hz"));
        }
        if !(run.max_step.is_finite() && run.max_step > 0.0) {
            return Err(ModelError::invalid("max_step", "must be > 0 s"));
        }
        if let Some(d) = run.duration
            && !(d.is_finite() && d > 0.0)
        {
            return Err(ModelError::invalid("duration", "must be > 0 s"));
        }
        let vehicle_seed = run.vehicle.unwrap_or(run.seed);
        let mut rng = ChaCha8Rng::seed_from_u64(vehicle_seed);
        rng.set_stream(2);
        let r0 = params.geometry.rolling_radius;
        let radius =
            std::array::from_fn(|_| r0 * (1.0 + rng.random_range(-RADIUS_OFFSET..=RADIUS_OFFSET)));
        let dynamics = RouteDynamics::new(params, radius);
        let driver = Driver::new(&run.route, params, run.driver);
        let reach = 20.0;
        let irregularity =
            TrackAlignment::new(run.track, run.seed).tabulate(-reach, run.route.length() + reach);
        let frame_period = 1.0 / run.rate;
        let steps_per_frame = (frame_period / run.max_step).ceil().max(1.0) as usize;
        let mut noise = ChaCha8Rng::seed_from_u64(run.seed);
        noise.set_stream(1);
        let onboard = run.sensors.needs_route().then(|| {
            let mut errors = ChaCha8Rng::seed_from_u64(vehicle_seed);
            errors.set_stream(3);
            OnboardSensors::new(
                SensorErrors::draw(&mut errors),
                r0,
                params.geometry.gravity,
                run.noise.balise,
                run.seed,
            )
        });
        // Planned run time and a margin, unless cut.
        let planned = driver.plan().run_time();
        let limit = run.duration.unwrap_or(2.0 * planned + 120.0);
        Ok(RouteSimulation {
            dynamics,
            driver,
            route: run.route.clone(),
            irregularity,
            adhesion: run.route.adhesion().clone(),
            sensors: run.sensors,
            sigmas: run.sensors.channel_sigmas(&run.noise),
            noise,
            onboard,
            slope: None,
            state: [0.0; N_ROUTE_STATES],
            command: AxleCommand::default(),
            seq: 0,
            frame_period,
            steps_per_frame,
            max_frames: (limit * run.rate).round() as u64 + 1,
            tail: (run.rate.round() as u64).max(1),
        })
    }

    /// The equations.
    pub fn dynamics(&self) -> &RouteDynamics {
        &self.dynamics
    }

    /// The RK4 step below [`DOUBLE_STEP_ABOVE`] (s).
    pub fn step(&self) -> f64 {
        self.frame_period / self.steps_per_frame as f64
    }

    /// The RK4 steps of the next frame at speed `v` (m/s): their number and length (s).
    fn steps_at(&self, v: f64) -> (usize, f64) {
        let (n, h) = (self.steps_per_frame, self.step());
        if v > DOUBLE_STEP_ABOVE && n.is_multiple_of(2) {
            (n / 2, 2.0 * h)
        } else {
            (n, h)
        }
    }

    /// The longitudinal sensors' seeded errors (onboard, full-state-onboard; `None` for the
    /// other sets).
    pub fn sensor_errors(&self) -> Option<&SensorErrors> {
        self.onboard.as_ref().map(OnboardSensors::errors)
    }

    /// The state now.
    pub fn state(&self) -> &RouteState {
        &self.state
    }

    fn environment(&self) -> RouteEnvironment<'_> {
        RouteEnvironment {
            route: &self.route,
            irregularity: &self.irregularity,
            adhesion: &self.adhesion,
        }
    }

    fn sample_now(&mut self) -> Sample {
        let t = self.seq as f64 * self.frame_period;
        let env = self.environment();
        let mut dx = [0.0; N_ROUTE_STATES];
        let forces = self
            .dynamics
            .derivative(&self.state, &self.command, &env, &mut dx);
        self.slope = Some((dx, forces));
        let x = &self.state;
        let mech: MechState = x[..N_MECH].try_into().expect("28 states");
        let dmech: MechState = dx[..N_MECH].try_into().expect("28 states");
        let (s, v) = (x[S], x[V]);
        let centre = self.route.at(s);
        // What the sensors read: relative states, or the specific force in the track plane
        // and the yaw rate in space.
        let (mut xm, mut dxm) = (mech, dmech);
        if self.sensors.is_inertial() {
            let mut piece = usize::MAX;
            for b in Body::ALL {
                let p = self
                    .route
                    .alignment_near(s + self.dynamics.body_x(b), &mut piece);
                dxm[b.state_ydot()] += p.cant_deficiency_acceleration(v);
                xm[b.state_psidot()] += v * p.curvature;
            }
        }
        let mut channels = [0.0; MAX_CHANNELS];
        self.sensors.measure(&xm, &dxm, &mut channels);
        let omega: [f64; N_WHEELSETS] = std::array::from_fn(|i| x[OMEGA + i]);
        if let Some(onboard) = &self.onboard {
            let longitudinal = LongitudinalState {
                omega,
                command: self.command.signed(),
                protection_active: self.command.protection_active,
                speed: v,
                acceleration: forces.vdot,
                gradient: centre.gradient,
            };
            let k = self.sensors.longitudinal_offset().unwrap_or(0);
            onboard.read(&longitudinal, &mut channels, k);
            channels[ODOMETRY_CHANNEL + k] = self.route.position(channels[ODOMETRY_CHANNEL + k]);
        }
        for (c, &sigma) in channels.iter_mut().zip(&self.sigmas) {
            let z: f64 = StandardNormal.sample(&mut self.noise);
            *c += sigma * z;
        }
        let contacts = forces.contacts;
        let position = self.route.position(s);
        Sample {
            seq: self.seq,
            t,
            speed: v,
            position,
            sensors: self.sensors,
            channels,
            truth: Truth {
                force: contacts.map(|c| c.lumped_force()),
                moment: contacts.map(|c| c.lumped_moment()),
                state: mech,
                creepage_x: contacts.map(|c| c.creepage_x),
                creepage_y: contacts.map(|c| c.creepage_y),
                adhesion: Wheelset::ALL.map(|w| {
                    let sw = s + self.dynamics.body_x(w.body());
                    self.adhesion.at(self.route.position(sw))
                }),
                contacts,
                longitudinal: Some(LongitudinalTruth {
                    longitudinal_force: contacts.map(|c| c.longitudinal_force),
                    mean_creepage_x: contacts.map(|c| c.mean_creepage_x),
                    omega,
                    torque: forces.torque,
                    command: self.command.signed(),
                    protection_active: self.command.protection_active,
                    radius: self.dynamics.radius(),
                    wear_number: contacts.map(|c| c.wear_number),
                    curvature: centre.curvature,
                    cant: centre.cant,
                    cant_deficiency: centre.cant_deficiency_acceleration(v),
                    gradient: centre.gradient,
                    acceleration: forces.vdot,
                    distance: s,
                }),
            },
        }
    }

    fn advance(&mut self) {
        let t = self.seq as f64 * self.frame_period;
        let x = self.state;
        let omega: [f64; N_WHEELSETS] = std::array::from_fn(|i| x[OMEGA + i]);
        let gradient = self.route.gradient(x[S]);
        let reading = TrainReading {
            t,
            s: x[S],
            v: x[V],
            omega,
            gradient,
        };
        self.command = self
            .driver
            .command(&reading, self.dynamics.equipment(), self.frame_period);
        let (n, h) = self.steps_at(x[V]);
        let env = RouteEnvironment {
            route: &self.route,
            irregularity: &self.irregularity,
            adhesion: &self.adhesion,
        };
        for k in 0..n {
            match self.slope.take() {
                Some((dx, forces)) if k == 0 => self.dynamics.rk4_step_reusing(
                    &mut self.state,
                    h,
                    &self.command,
                    &env,
                    dx,
                    &forces,
                ),
                _ => self
                    .dynamics
                    .rk4_step(&mut self.state, h, &self.command, &env),
            }
        }
        if let Some(onboard) = &mut self.onboard {
            let axle = OMEGA + ODOMETER_AXLE.index();
            onboard.advance(x[axle], self.state[axle], self.frame_period, self.state[S]);
        }
        self.seq += 1;
    }
}

impl Iterator for RouteSimulation {
    type Item = Sample;

    fn next(&mut self) -> Option<Sample> {
        if self.seq >= self.max_frames {
            return None;
        }
        if self.driver.finished() {
            if self.tail == 0 {
                return None;
            }
            self.tail -= 1;
        }
        let s = self.sample_now();
        self.advance();
        Some(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::polach::{AdhesionLevel, ContactPatch};

    fn straight(length: f64, level: AdhesionLevel) -> Route {
        let text = format!(
            "id = \"straight\"\ndirection = \"up\"\nline_speed_ms = 25.0\n\
             [[segment]]\nkind = \"tangent\"\nlength_m = {length}\n\
             [adhesion]\ninitial = \"{}\"\n",
            level.name()
        );
        Route::from_toml(&text).unwrap()
    }

    /// A braking run from `v0` with a constant brake torque per axle, on smooth straight
    /// track: the distance to rest, and the state at `probe_v` on the way.
    fn brake(torque: f64, v0: f64, probe_v: f64) -> (f64, RouteState, RouteForces) {
        let p = VehicleParams::ward2011();
        let route = straight(3000.0, AdhesionLevel::Dry);
        let r0 = p.geometry.rolling_radius;
        let d = RouteDynamics::new(&p, [r0; N_WHEELSETS]);
        let smooth = TrackAlignment::new(TrackLevel::None, 1).tabulate(-20.0, 3020.0);
        let adhesion = route.adhesion().clone();
        let env = RouteEnvironment {
            route: &route,
            irregularity: &smooth,
            adhesion: &adhesion,
        };
        let mut x = [0.0; N_ROUTE_STATES];
        x[S] = 100.0;
        x[V] = v0;
        for i in 0..N_WHEELSETS {
            x[OMEGA + i] = v0 / r0;
        }
        let command = AxleCommand {
            traction: [0.0; N_WHEELSETS],
            brake: [torque; N_WHEELSETS],
            protection_active: [false; N_WHEELSETS],
        };
        let h = 2.5e-4;
        let mut probe = None;
        while x[V] > 0.02 {
            let before = x[V];
            d.rk4_step(&mut x, h, &command, &env);
            if before >= probe_v && x[V] < probe_v {
                let mut dx = [0.0; N_ROUTE_STATES];
                let f = d.derivative(&x, &command, &env, &mut dx);
                probe = Some((x, f));
            }
        }
        let (state, forces) = probe.expect("passed the probe speed");
        (x[S] - 100.0, state, forces)
    }

    #[test]
    fn the_braking_distance_is_the_closed_form_with_davis_resistance() {
        let p = VehicleParams::ward2011();
        let r0 = p.geometry.rolling_radius;
        let (v0, torque) = (20.0, 3000.0);
        let (distance, _, _) = brake(torque, v0, 10.0);
        // m_eff v dv/ds = −(F_b + 800 + 20 v + 2.5 v²), F_b = 4 T / r0: integrate in closed
        // form, ∫ v dv / (a v² + b v + c) over (0, v0).
        let eq = Equipment::standard();
        let m_eff = p.total_mass() + eq.spin_inertia.iter().sum::<f64>() / (r0 * r0);
        let (a, b, c) = (2.5, 20.0, 800.0 + 4.0 * torque / r0);
        let disc = (4.0 * a * c - b * b).sqrt();
        let antiderivative = |v: f64| {
            (a * v * v + b * v + c).ln() / (2.0 * a)
                - b / (2.0 * a) * 2.0 / disc * ((2.0 * a * v + b) / disc).atan()
        };
        let closed = m_eff * (antiderivative(v0) - antiderivative(0.0));
        assert!(
            (distance - closed).abs() < 0.005 * closed,
            "simulated {distance:.2} m against the closed form {closed:.2} m"
        );
    }

    #[test]
    fn the_steady_braking_slip_is_the_polach_creepage_of_the_axle_force() {
        let p = VehicleParams::ward2011();
        let r0 = p.geometry.rolling_radius;
        let torque = 6000.0;
        let (_, x, f) = brake(torque, 20.0, 12.0);
        let patch = ContactPatch::new(&p);
        let adhesion = AdhesionLevel::Dry.params();
        let eq = Equipment::standard();
        for w in Wheelset::ALL {
            let i = w.index();
            // Spin balance: r F_x = T_applied − J Ω̇, with Ω̇ = V̇ / r at a steady slip.
            let fx = (f.torque[i] - eq.spin_inertia[i] * f.vdot / r0) / r0;
            // Both wheels at the same creepage on smooth straight track: solve
            // 2 (F/s)(ξ) ξ = F_x for ξ by bisection.
            let axle = |xi: f64| 2.0 * patch.force_per_creepage(xi, 0.0, x[V], &adhesion) * xi;
            let (mut lo, mut hi) = (-0.05, 0.0);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if axle(mid) > fx {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            let direct = 0.5 * (lo + hi);
            let simulated = f.contacts[i].mean_creepage_x;
            assert!(
                (simulated - direct).abs() < 0.02 * direct.abs(),
                "{}: ξ̄ {simulated:e} against §4 {direct:e}",
                w.name()
            );
            assert!(direct < 0.0, "braking slip is negative creepage");
        }
    }

    #[test]
    fn the_demo_route_stops_at_its_end_on_dry_rail_and_overruns_on_the_leaf_patch() {
        // The braking slip and the WSP are looked at from 1300 m on, the leaf patch.
        let demo = |schedule: Option<AdhesionSchedule>| {
            let mut route = Route::preset("demo").unwrap();
            if let Some(s) = schedule {
                route = route.with_adhesion(s).unwrap();
            }
            let log = log_run(route, 1300.0, f64::INFINITY);
            assert!(log.end.2 < 0.3, "stopped: {}", log.end.2);
            (log.top, log.end.1, log.end.0, log.protected, log.brake_slip)
        };
        let (top, stop, t, wsp, _) = demo(Some(AdhesionSchedule::constant(AdhesionLevel::Dry)));
        assert!((24.0..=25.5).contains(&top), "top speed {top}");
        assert!((stop - 1600.0).abs() < 6.0, "stopped at {stop} m");
        assert!((85.0..=110.0).contains(&t), "run time {t} s");
        assert!(!wsp, "no WSP on dry rail");
        // The last 300 m on low adhesion (μ0 = 0.06) cannot give the planned 0.72 m/s²:
        // the WSP cycles, the slip stays bounded, and the train runs past the platform.
        let (_, stop, _, wsp, slip) = demo(None);
        assert!(wsp, "WSP on the leaf patch");
        assert!(slip < 0.2, "WSP bounds the slip: {slip}");
        assert!(stop > 1620.0, "the overrun: stopped at {stop} m");
    }

    #[test]
    fn the_torques_work_equals_kinetic_potential_creep_and_resistance_energy_over_a_start_and_a_stop()
     {
        // Smooth straight track (no lateral motion), 1 % up then 0.5 % down, dry: a start,
        // running, a service stop at the end and the brake hold.
        let text = "id = \"energy\"\ndirection = \"up\"\nline_speed_ms = 25.0\n\
                    [[segment]]\nkind = \"tangent\"\nlength_m = 2500.0\n\
                    [[gradient]]\nfrom_m = 400.0\nto_m = 1200.0\nrise = 0.01\n\
                    [[gradient]]\nfrom_m = 1400.0\nto_m = 2300.0\nrise = -0.005\n\
                    [adhesion]\ninitial = \"dry\"\n";
        let run = RouteRun {
            route: Route::from_toml(text).unwrap(),
            seed: 3,
            rate: 1000.0,
            max_step: 2.5e-4,
            track: TrackLevel::None,
            sensors: SensorSet::FullState,
            noise: NoiseSigmas::default(),
            duration: None,
            driver: DriverStyle::Tracking,
            vehicle: None,
        };
        let p = VehicleParams::ward2011();
        let (m, g) = (p.total_mass(), p.geometry.gravity);
        let inertia = Equipment::standard().spin_inertia;
        let samples: Vec<Sample> = RouteSimulation::new(&p, &run).unwrap().collect();
        let long = |s: &Sample| s.truth.longitudinal.unwrap();
        let kinetic = |s: &Sample| {
            let l = long(s);
            0.5 * m * s.speed * s.speed
                + (0..N_WHEELSETS)
                    .map(|i| 0.5 * inertia[i] * l.omega[i] * l.omega[i])
                    .sum::<f64>()
        };
        // Power in from the torques; out to resistance, gravity and creep (W).
        let powers = |s: &Sample| {
            let l = long(s);
            let input: f64 = (0..N_WHEELSETS).map(|i| l.torque[i] * l.omega[i]).sum();
            let creep: f64 = (0..N_WHEELSETS)
                .map(|i| l.longitudinal_force[i] * (l.omega[i] * l.radius[i] - s.speed))
                .sum();
            [
                input,
                running_resistance(s.speed) * s.speed,
                m * g * l.gradient * s.speed,
                creep,
            ]
        };
        let dt = 1.0 / run.rate;
        let mut work = [0.0; 4];
        let mut gross = 0.0;
        let mut checked = 0;
        for pair in samples.windows(2) {
            let (a, b) = (powers(&pair[0]), powers(&pair[1]));
            for k in 0..4 {
                work[k] += 0.5 * dt * (a[k] + b[k]);
            }
            gross += 0.5 * dt * (a[0].abs() + b[0].abs());
            assert!(
                pair[1].truth.state.iter().all(|x| x.abs() < 1e-9),
                "no lateral motion"
            );
            let now = &pair[1];
            if now.seq % 5000 == 0 || now.seq + 1 == samples.len() as u64 {
                // Every 5 s and at the end, after the hold.
                let delta_kinetic = kinetic(now) - kinetic(&samples[0]);
                let [input, resistance, potential, creep] = work;
                let residual = input - (delta_kinetic + potential + resistance + creep);
                assert!(
                    residual.abs() < 1e-4 * gross,
                    "t = {:.0} s: residual {residual:.1} J of {gross:.3e} J gross (in \
                     {input:.0}, ΔKE {delta_kinetic:.0}, potential {potential:.0}, \
                     resistance {resistance:.0}, creep {creep:.0})",
                    now.t
                );
                checked += 1;
            }
        }
        let last = samples.last().unwrap();
        assert!(last.speed < 0.01 && (last.position - 2500.0).abs() < 6.0);
        assert!(checked > 20, "{checked} checks");
        // Each term is a real part of the balance: traction in, braking out, the climb.
        let [input, resistance, potential, creep] = work;
        assert!(
            input > 1e6 && input < 0.5 * gross,
            "braking work counts negative"
        );
        assert!(potential.abs() > 5e5 && resistance > 1e6 && creep > 1e4);
    }

    #[test]
    fn the_onboard_set_reads_what_a_train_senses_with_its_seeded_errors() {
        use crate::onboard::{
            GROUND_SPEED_CHANNEL as RADAR, LONGITUDINAL_ACCELERATION_CHANNEL as AX,
            ODOMETRY_CHANNEL as ODO, omega_channel, torque_channel, wsp_channel,
        };
        let p = VehicleParams::ward2011();
        let run = RouteRun {
            sensors: SensorSet::Onboard,
            noise: NoiseSigmas::default().scaled(0.0),
            ..RouteRun::standard(Route::preset("demo").unwrap())
        };
        let mut sim = RouteSimulation::new(&p, &run).unwrap();
        let errors = *sim.sensor_errors().unwrap();
        assert!(
            errors.torque_gain.iter().any(|g| g.abs() > 0.02),
            "{errors:?}"
        );
        let g = p.geometry.gravity;
        let r0 = p.geometry.rolling_radius;
        let (mut curve_ay, mut curve_acd, mut n_curve) = (0.0, 0.0, 0);
        let (mut before_fix, mut after_fix) = (None, None);
        let mut protected = 0;
        for smp in sim.by_ref() {
            let frame = smp.frame();
            assert!(frame.speed.is_nan() && frame.position.is_nan());
            let l = smp.truth.longitudinal.unwrap();
            let v = smp.speed;
            let c = &smp.channels;
            let near = |a: f64, b: f64| (a - b).abs() <= 1e-12 * (1.0 + b.abs());
            for w in Wheelset::ALL {
                let i = w.index();
                assert!(near(c[omega_channel(w)], l.omega[i]));
                assert!(near(
                    c[torque_channel(w)],
                    (1.0 + errors.torque_gain[i]) * l.command[i]
                ));
                assert_eq!(c[wsp_channel(w)] == 1.0, l.protection_active[i]);
                protected += usize::from(l.protection_active[i]);
            }
            assert!(near(c[RADAR], (1.0 + errors.radar_scale) * v));
            assert!(near(c[AX], l.acceleration + g * l.gradient));
            // The gyro reads the yaw rate in space: relative ψ̇ plus V κ.
            let psidot = smp.truth.state[Body::V.state_psidot()];
            assert!(near(c[2 * Body::V.index() + 1], psidot + v * l.curvature));
            if (l.curvature - 1.0 / 800.0).abs() < 1e-9 && v > 20.0 {
                curve_ay += c[2 * Body::V.index()];
                curve_acd += l.cant_deficiency;
                n_curve += 1;
            }
            let odometry_error = c[ODO] - smp.position;
            if l.distance < 1000.0 {
                before_fix = Some((l.distance, odometry_error));
            } else if after_fix.is_none() {
                after_fix = Some(odometry_error);
            }
        }
        // In the steady curve the body's accelerometer reads the cant deficiency.
        assert!(n_curve > 5000, "{n_curve} frames in the full curve");
        let (ay, acd) = (curve_ay / n_curve as f64, curve_acd / n_curve as f64);
        assert!(
            acd > 0.2 && (ay - acd).abs() < 0.01 * acd,
            "ay {ay} a_cd {acd}"
        );
        // The odometer drifts by the odometer axle's radius error (and its small creepage),
        // and the balise at 1 km puts it back (exactly, with the noise off).
        let (d, e) = before_fix.unwrap();
        let radius = sim.dynamics().radius()[ODOMETER_AXLE.index()];
        let drift = (r0 / radius - 1.0) * d;
        assert!(
            d > 999.0 && (e - drift).abs() < 0.5,
            "{e} m against {drift} m at {d} m"
        );
        assert!(drift.abs() > 1.0, "a radius error to see: {drift} m");
        assert!(after_fix.unwrap().abs() < 0.05, "{after_fix:?}");
        assert!(protected > 0, "the leaf patch brings WSP in");
    }

    #[test]
    fn the_vehicle_seed_keeps_the_wheels_and_sensor_errors_while_the_seed_changes_the_run() {
        let p = VehicleParams::ward2011();
        let sim = |seed, vehicle| {
            let run = RouteRun {
                seed,
                vehicle,
                sensors: SensorSet::Onboard,
                duration: Some(1.0),
                ..RouteRun::standard(Route::preset("demo").unwrap())
            };
            RouteSimulation::new(&p, &run).unwrap()
        };
        let day =
            |s: &RouteSimulation| (s.dynamics().radius(), s.sensor_errors().cloned().unwrap());
        let frames = |s: RouteSimulation| -> Vec<Vec<f64>> {
            s.take(50).map(|x| x.frame().values.to_vec()).collect()
        };
        let (own, other_day, other_vehicle) = (sim(2, None), sim(9, Some(2)), sim(2, Some(9)));
        // Seed 9 of vehicle 2 is vehicle 2's wheels and sensors on another day.
        assert_eq!(day(&own), day(&other_day));
        assert_ne!(day(&own).0, day(&other_vehicle).0);
        assert_ne!(day(&own).1, day(&other_vehicle).1);
        assert_eq!(day(&own), day(&sim(2, Some(2))), "its own seed by default");
        assert_ne!(frames(own), frames(other_day), "other noise and track");
    }

    #[test]
    fn the_full_state_onboard_set_is_the_states_then_the_onboard_sets_longitudinal_channels() {
        let p = VehicleParams::ward2011();
        let runs = [SensorSet::Onboard, SensorSet::FullStateOnboard].map(|sensors| {
            let run = RouteRun {
                sensors,
                noise: NoiseSigmas::default().scaled(0.0),
                duration: Some(20.0),
                ..RouteRun::standard(Route::preset("demo").unwrap())
            };
            RouteSimulation::new(&p, &run).unwrap()
        });
        let [onboard, reference] = runs;
        assert_eq!(onboard.sensor_errors(), reference.sensor_errors());
        let k = SensorSet::FullStateOnboard.longitudinal_offset().unwrap();
        assert_eq!(k, N_MECH - 2 * crate::N_BODIES);
        let first = crate::onboard::omega_channel(Wheelset::FF);
        let mut n = 0;
        for (a, b) in onboard.zip(reference) {
            let frame = b.frame();
            assert_eq!((frame.speed, frame.position), (b.speed, b.position));
            assert_eq!(&b.channels[..N_MECH], &b.truth.state[..]);
            // The same vehicle, the same seeded errors: the same longitudinal readings.
            for c in first..crate::onboard::N_ONBOARD_CHANNELS {
                assert_eq!(b.channels[c + k], a.channels[c], "channel {c}");
            }
            n += 1;
        }
        assert!(n > 19_000);
        assert!(SensorSet::FullStateOnboard.needs_route() && !SensorSet::FullState.needs_route());
    }

    /// What a route run did, gathered frame by frame (a `line` run is 600 000 frames).
    #[derive(Debug, Default)]
    struct RunLog {
        /// Each time the train came to rest: (time, position, time it moved off or `None`).
        rests: Vec<(f64, f64, Option<f64>)>,
        /// The largest braking slip −ξ̄_x and traction slip ξ̄_x above 5 m/s, in the
        /// positions `[from, to)`.
        brake_slip: f64,
        traction_slip: f64,
        /// WSP or traction control acted above 5 m/s in `[from, to)`.
        protected: bool,
        /// The largest |ξ̄_x| below 5 m/s.
        slow_slip: f64,
        /// The largest |Ω| under the brakes at |V| < 1 mm/s (rad/s).
        rest_spin: f64,
        /// The lowest speed (m/s): below zero the train rolled back.
        least_speed: f64,
        /// The highest speed within 60 s of moving off from each rest.
        departures: Vec<f64>,
        top: f64,
        end: (f64, f64, f64),
    }

    fn log_run(route: Route, from: f64, to: f64) -> RunLog {
        let run = RouteRun::standard(route);
        let mut log = RunLog::default();
        for s in RouteSimulation::new(&VehicleParams::ward2011(), &run).unwrap() {
            assert!(
                s.truth
                    .force
                    .iter()
                    .chain(&s.truth.state)
                    .all(|f| f.is_finite()),
                "finite at {} s",
                s.t
            );
            let l = s.truth.longitudinal.unwrap();
            log.top = log.top.max(s.speed);
            let at_rest = s.speed < 0.05;
            match log.rests.last_mut() {
                Some(r) if r.2.is_none() && !at_rest => r.2 = Some(s.t),
                Some(r) if r.2.is_none() => {}
                _ if at_rest && s.t > 1.0 => log.rests.push((s.t, s.position, None)),
                _ => {}
            }
            log.least_speed = log.least_speed.min(s.speed);
            if s.speed.abs() < 1e-3 && s.t > 1.0 && l.command.iter().all(|c| *c < 0.0) {
                // Held by the brakes (a departure's first metres are traction).
                for w in l.omega {
                    log.rest_spin = log.rest_spin.max(w.abs());
                }
            }
            if let Some(&(_, _, Some(off))) = log.rests.last()
                && s.t < off + 60.0
            {
                if log.departures.len() < log.rests.len() {
                    log.departures.push(0.0);
                }
                let d = log.departures.last_mut().unwrap();
                *d = d.max(s.speed);
            }
            for xi in l.mean_creepage_x {
                if s.speed > 5.0 && (from..to).contains(&s.position) {
                    log.brake_slip = log.brake_slip.max(-xi);
                    log.traction_slip = log.traction_slip.max(xi);
                    log.protected |= l.protection_active.iter().any(|a| *a);
                } else if s.speed <= 5.0 {
                    log.slow_slip = log.slow_slip.max(xi.abs());
                }
            }
            log.end = (s.t, s.position, s.speed);
        }
        log
    }

    #[test]
    fn wsp_and_traction_control_bound_the_slip_on_very_low_adhesion_everywhere() {
        // The demo route on μ0 = 0.03 from start to end: 40 kN of traction against about
        // 0.03 × 314 kN of adhesion, and the planned 0.72 m/s² of braking against 0.3 m/s².
        let route = Route::preset("demo")
            .unwrap()
            .with_adhesion(AdhesionSchedule::constant(AdhesionLevel::VeryLow))
            .unwrap();
        let log = log_run(route, 0.0, f64::INFINITY);
        assert!(log.protected, "the protection acted");
        assert!(log.brake_slip < 0.2, "braking slip {}", log.brake_slip);
        assert!(
            log.traction_slip < 0.2,
            "traction slip {}",
            log.traction_slip
        );
        assert!(log.slow_slip < 0.2, "slip below 5 m/s {}", log.slow_slip);
        assert!(
            log.brake_slip > 0.05,
            "the slide reached: {}",
            log.brake_slip
        );
        let (t, position, speed) = log.end;
        assert!(
            speed < 0.3 && position > 1600.0,
            "overran to rest: {position} m at {t} s"
        );
    }

    #[test]
    #[ignore = "long suite: a 10-minute run of the line route"]
    fn the_line_route_stops_at_its_stations_restarts_and_bounds_the_slip_on_its_low_patch() {
        // Braking for the 3600 m stop on the low patch (3250–3650 m): WSP, an overrun.
        let log = log_run(Route::preset("line").unwrap(), 3250.0, 3650.0);
        let stops: Vec<f64> = log.rests.iter().map(|r| r.1).collect();
        assert_eq!(stops.len(), 3, "rests at {stops:?}");
        assert!(
            (3600.0..3700.0).contains(&stops[0]),
            "the low-patch stop at {} m",
            stops[0]
        );
        assert!((stops[1] - 7000.0).abs() < 5.0, "{stops:?}");
        assert!((stops[2] - 11880.0).abs() < 5.0, "{stops:?}");
        for r in &log.rests[..2] {
            let dwell = r.2.unwrap() - r.0;
            assert!(
                (29.0..=31.0).contains(&dwell),
                "dwell {dwell} s at {} m",
                r.1
            );
        }
        assert!(log.rests[2].2.is_none(), "the train stays at the end");
        assert!(
            log.rest_spin < 5e-3,
            "the axles held at rest: {}",
            log.rest_spin
        );
        // The brake's friction fades over BRAKE_FRICTION_SPIN (0.05 rad/s) instead of
        // sticking, so a hold on a gradient creeps: measured 1.4 mm/s backwards at worst.
        assert!(
            log.least_speed > -2e-3,
            "rolled back at {} m/s",
            log.least_speed
        );
        assert_eq!(log.departures.len(), 2);
        assert!(
            log.departures.iter().all(|v| *v > 15.0),
            "{:?}",
            log.departures
        );
        assert!(
            log.protected && log.brake_slip < 0.2,
            "slip {}",
            log.brake_slip
        );
        // Moving off from the overrun stop, still on the low patch, the wheels spin up to the
        // traction control's 0.1.
        assert!(log.slow_slip < 0.2, "slip below 5 m/s {}", log.slow_slip);
        assert!((32.5..=33.1).contains(&log.top), "top speed {}", log.top);
    }

    #[test]
    fn the_coasting_ato_lets_the_motored_axles_roll_free_and_ramps_its_traction() {
        let run = RouteRun {
            driver: DriverStyle::Coasting,
            ..RouteRun::standard(Route::preset("demo").unwrap())
        };
        let (mut moving, mut free, mut largest_step) = (0usize, 0usize, 0.0f64);
        let mut last: Option<f64> = None;
        let mut end = 0.0;
        for s in RouteSimulation::new(&VehicleParams::ward2011(), &run).unwrap() {
            let l = s.truth.longitudinal.unwrap();
            end = s.position;
            if s.speed < 5.0 {
                last = None;
                continue;
            }
            moving += 1;
            let motor = l.command[Wheelset::RF.index()];
            free += usize::from(motor == 0.0 && !l.protection_active[Wheelset::RF.index()]);
            if let (Some(previous), true) = (last, motor > 0.0) {
                largest_step = largest_step.max(motor - previous);
            }
            last = (motor >= 0.0).then_some(motor);
        }
        let share = free as f64 / moving as f64;
        assert!(
            share > 0.1,
            "the motored axles rolled free in {share:.3} of the frames"
        );
        // 80 kN/s over the two motored axles at the rim: 40 N per axle and frame, 18.4 N m.
        let limit = 80e3 * 1e-3 / 2.0 * VehicleParams::ward2011().geometry.rolling_radius;
        assert!(
            largest_step <= limit * (1.0 + 1e-9),
            "{largest_step} N m in a frame"
        );
        // It stops, past the end as the tracking driver does (the leaf patch).
        assert!(end > 1600.0 && end < 1750.0, "stopped at {end} m");
    }

    /// The lumped forces of a whole `line` run at RK4 step `h`, one row per frame.
    fn line_forces(h: f64) -> Vec<[f64; 8]> {
        let run = RouteRun {
            seed: 2,
            max_step: h,
            ..RouteRun::standard(Route::preset("line").unwrap())
        };
        RouteSimulation::new(&VehicleParams::ward2011(), &run)
            .unwrap()
            .map(|s| {
                let (f, m) = (s.truth.force, s.truth.moment);
                [f[0], f[1], f[2], f[3], m[0], m[1], m[2], m[3]]
            })
            .collect()
    }

    #[test]
    #[ignore = "long suite: two 10-minute runs of the line route"]
    // Both runs double their step above DOUBLE_STEP_ABOVE: 0.5 against 0.25 ms there, 0.25
    // against 0.125 ms below.
    fn halving_the_step_on_the_line_route_changes_the_forces_by_less_than_a_thousandth() {
        let coarse = line_forces(2.5e-4);
        let fine = line_forces(1.25e-4);
        let n = coarse.len().min(fine.len());
        assert!(
            coarse.len().abs_diff(fine.len()) <= 10,
            "the runs end {} frames apart",
            coarse.len().abs_diff(fine.len())
        );
        for k in 0..8 {
            let rms = |f: &dyn Fn(usize) -> f64| {
                ((0..n).map(|i| f(i).powi(2)).sum::<f64>() / n as f64).sqrt()
            };
            let scale = rms(&|i| fine[i][k]);
            let diff = rms(&|i| coarse[i][k] - fine[i][k]);
            eprintln!("column {k}: rms change / rms = {:.2e}", diff / scale);
            assert!(
                diff < 1e-3 * scale,
                "column {k}: rms change {diff:.3e} against rms {scale:.3e}"
            );
        }
    }
}
