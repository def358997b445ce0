//! The installed route under each frame: where the vehicle is by its own sensors, and the
//! known curving inputs of the filter there ([`vehicle_model::quasi_static`]).
//!
//! Position and speed are the frame's own when it carries them (the simulator's reference
//! sets), else the odometry's, corrected by the route's curvature and the position fixes
//! ([`crate::position`]), and the radar's (`onboard`). V̇ is the longitudinal
//! accelerometer's reading less g times the route's gradient when the frame has one, else
//! the speed's difference from the previous frame. Pure: no I/O, no allocation per frame.

use vehicle_model::body::{Body, N_BODIES, N_DOF, Wheelset};
use vehicle_model::onboard::{
    GROUND_SPEED_CHANNEL, LONGITUDINAL_ACCELERATION_CHANNEL, ODOMETRY_CHANNEL, wsp_channel,
};

use crate::position::OdometryCorrection;
use vehicle_model::quasi_static::{CurvingInput, RouteCurving};
use vehicle_model::sensors::{Frame, gyro_channel};
use vehicle_model::{Route, SensorSet, VehicleParams};

/// Where a frame was taken on the installed route.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoutePosition {
    /// Distance of the body centre from the route's start (m).
    pub distance: f64,
    /// Its route position (m).
    pub position: f64,
    /// σ of the position (m): 0 for a frame's true one.
    pub position_sd: f64,
    /// Speed (m/s).
    pub speed: f64,
    /// Acceleration (m/s²).
    pub acceleration: f64,
    /// The route's gradient there (+ uphill, rise over run).
    pub gradient: f64,
}

/// The installed route and the model of its known inputs.
#[derive(Clone, Debug)]
pub struct RouteInputs {
    route: Route,
    model: RouteCurving,
    gravity: f64,
    /// Seq, time and speed of the previous frame, for V̇ without an accelerometer.
    previous: Option<(u64, f64, f64)>,
    /// The odometry's error, learnt from the curvature and the fixes.
    odometry: OdometryCorrection,
}

impl RouteInputs {
    /// The inputs of `route` for the vehicle `params`.
    pub fn new(route: Route, params: &VehicleParams) -> Self {
        RouteInputs {
            model: RouteCurving::new(params, &route),
            route,
            gravity: params.geometry.gravity,
            previous: None,
            odometry: OdometryCorrection::new(),
        }
    }

    /// The route.
    pub fn route(&self) -> &Route {
        &self.route
    }

    /// Where `frame` of `sensors` was taken; `None` when it carries no usable position or
    /// speed, or the position is off the route.
    pub fn locate(&mut self, frame: &Frame, sensors: SensorSet) -> Option<RoutePosition> {
        let onboard = sensors == SensorSet::Onboard;
        let measured = |c: usize| {
            if onboard {
                frame.channel(c).filter(|v| v.is_finite())
            } else {
                None
            }
        };
        let speed = if frame.speed.is_finite() {
            Some(frame.speed)
        } else {
            measured(GROUND_SPEED_CHANNEL)
        };
        let previous = self.previous;
        if let Some(v) = speed {
            self.previous = Some((frame.seq, frame.t, v));
        }
        let speed = speed?;
        let (distance, position_sd) = if frame.position.is_finite() {
            (self.route.distance_at(frame.position), 0.0)
        } else {
            let odometry = self.route.distance_at(measured(ODOMETRY_CHANNEL)?);
            let dt = previous.map_or(0.0, |(_, t, _)| frame.t - t);
            let sliding = measured(wsp_channel(Wheelset::FF)).is_some_and(|f| f > 0.5);
            self.odometry.advance(odometry, speed, dt, sliding);
            self.match_curvature(frame, odometry, speed);
            (
                self.odometry.distance(odometry),
                self.odometry.distance_sd(),
            )
        };
        let position = self.route.position(distance);
        if !(0.0..=self.route.length()).contains(&position) {
            return None;
        }
        let gradient = self.route.gradient(distance);
        let acceleration = match measured(LONGITUDINAL_ACCELERATION_CHANNEL) {
            Some(a) => a - self.gravity * gradient,
            None => match previous {
                Some((seq, t, v)) if seq + 1 == frame.seq && frame.t > t => {
                    (speed - v) / (frame.t - t)
                }
                _ => 0.0,
            },
        };
        Some(RoutePosition {
            distance,
            position,
            position_sd,
            speed,
            acceleration,
            gradient,
        })
    }

    /// Correct the odometry by the gyros' reading of the curvature where the route's changes.
    fn match_curvature(&mut self, frame: &Frame, odometry: f64, speed: f64) {
        if speed < crate::position::MIN_MATCHING_SPEED {
            return;
        }
        let s = self.odometry.distance(odometry);
        let (mut residual, mut slope, mut n) = (0.0, 0.0, 0);
        let mut piece = usize::MAX;
        for b in Body::ALL {
            let Some(gyro) = frame.channel(gyro_channel(b)).filter(|v| v.is_finite()) else {
                continue;
            };
            let p = self
                .route
                .alignment_near(s + self.model.linear().body_x()[b.index()], &mut piece);
            residual += gyro / speed - p.curvature;
            slope += p.curvature_rate;
            n += 1;
        }
        if n == N_BODIES {
            let n = n as f64;
            self.odometry
                .match_curvature(residual / n, slope / n, speed);
        }
    }

    /// The known inputs at `at`, with the bump stops' load at the filter's current
    /// estimate of the track-relative states `states` (SI, eq 55 order; mechanical ones read).
    pub fn input(&self, at: &RoutePosition, states: &[f64]) -> CurvingInput {
        let mut input = self
            .model
            .at(&self.route, at.distance, at.speed, at.acceleration);
        let mut coordinates = [0.0; N_DOF];
        for b in Body::ALL {
            coordinates[b.dof_y()] = states[b.state_y()];
            coordinates[b.dof_psi()] = states[b.state_psi()];
        }
        let bump = self.model.linear().bump_stop_load(&coordinates, &input);
        for (l, f) in input.load.iter_mut().zip(bump) {
            *l += f;
        }
        input
    }
}
