//! Fixed-step RK4 simulation sampled at the sensor rate, with seeded sensor noise and the truth.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::adhesion::AdhesionSchedule;
use crate::body::{Body, Wheelset};
use crate::body::{N_MECH, N_WHEELSETS};
use crate::contact::WheelsetContact;
use crate::dynamics::{Environment, MechState, VehicleDynamics};
use crate::error::ModelError;
use crate::params::VehicleParams;
use crate::polach::PolachParams;
use crate::scenario::Scenario;
use crate::sensors::{Frame, MAX_CHANNELS, SensorSet};
use crate::track::{TrackAlignment, TrackTable};

/// What really happened at one sample instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Truth {
    /// F: lumped lateral force per wheelset, creep + gravitational + flange (N), eq 55 order.
    pub force: [f64; N_WHEELSETS],
    /// M: lumped yaw moment per wheelset, creep + gravitational (N m).
    pub moment: [f64; N_WHEELSETS],
    /// The 28 mechanical states (eq 55 order).
    pub state: MechState,
    /// ξ_x per wheelset.
    pub creepage_x: [f64; N_WHEELSETS],
    /// ξ_y = ẏ/V − ψ per wheelset.
    pub creepage_y: [f64; N_WHEELSETS],
    /// Polach parameters in force at each wheelset.
    pub adhesion: [PolachParams; N_WHEELSETS],
    /// Full wheel–rail force breakdown per wheelset.
    pub contacts: [WheelsetContact; N_WHEELSETS],
    /// The longitudinal and route truth of a route run; `None` at a prescribed speed.
    pub longitudinal: Option<LongitudinalTruth>,
}

/// What a route run adds to the truth (MODEL.md §9–§10, §13).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LongitudinalTruth {
    /// F_x per wheelset, both wheels, the rail's force, + forward (N).
    pub longitudinal_force: [f64; N_WHEELSETS],
    /// ξ̄_x per wheelset (+ traction).
    pub mean_creepage_x: [f64; N_WHEELSETS],
    /// Axle spin Ω (rad/s).
    pub omega: [f64; N_WHEELSETS],
    /// Torque applied to each axle (N m, + traction; the brake's as friction).
    pub torque: [f64; N_WHEELSETS],
    /// Torque commanded after WSP (N m, + traction, − brake).
    pub command: [f64; N_WHEELSETS],
    /// WSP or traction control active.
    pub protection_active: [bool; N_WHEELSETS],
    /// True rolling radius of each axle (m).
    pub radius: [f64; N_WHEELSETS],
    /// Tγ of each wheelset's left and right wheel (J/m).
    pub wear_number: [[f64; 2]; N_WHEELSETS],
    /// κ at the body centre (1/m).
    pub curvature: f64,
    /// Cant at the body centre (m).
    pub cant: f64,
    /// a_cd at the body centre (m/s²).
    pub cant_deficiency: f64,
    /// Gradient at the body centre (+ uphill).
    pub gradient: f64,
    /// V̇ (m/s²).
    pub acceleration: f64,
    /// Distance travelled by the body centre (m).
    pub distance: f64,
}

/// One sensor frame with its truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Frame sequence number, from 0.
    pub seq: u64,
    /// Sample time (s).
    pub t: f64,
    /// Forward speed (m/s).
    pub speed: f64,
    /// Track position of the body centre (m).
    pub position: f64,
    /// Sensor set of `channels`.
    pub sensors: SensorSet,
    /// Channel values (SI); the first `sensors.n_channels()` are used.
    pub channels: [f64; MAX_CHANNELS],
    /// Truth.
    pub truth: Truth,
}

impl Sample {
    /// The used channel values.
    pub fn channel_values(&self) -> &[f64] {
        &self.channels[..self.sensors.n_channels()]
    }

    /// The sensor frame of this sample, as a recorded file or the gateway carries it: with
    /// the true speed and position only for the sets that carry them.
    pub fn frame(&self) -> Frame {
        let (speed, position) = if self.sensors.carries_true_kinematics() {
            (self.speed, self.position)
        } else {
            (f64::NAN, f64::NAN)
        };
        Frame::new(self.seq, self.t, speed, position, self.channel_values())
    }
}

/// A running simulation of one scenario.
pub struct Simulation {
    dynamics: VehicleDynamics,
    track: TrackTable,
    adhesion: AdhesionSchedule,
    sensors: SensorSet,
    sigmas: Vec<f64>,
    noise: ChaCha8Rng,
    state: MechState,
    seq: u64,
    n_frames: u64,
    frame_period: f64,
    steps_per_frame: usize,
}

impl Simulation {
    /// Prepare `duration` seconds of `scenario` with the vehicle `params`.
    pub fn new(
        params: &VehicleParams,
        scenario: &Scenario,
        duration: f64,
    ) -> Result<Self, ModelError> {
        params.validate()?;
        scenario.validate()?;
        if scenario.sensors.set.needs_route() {
            return Err(ModelError::invalid(
                "sensors.set",
                "the onboard sets need a route (their wheel speeds, torques and odometry come \
                 from the spin and speed of a route run): run them with --route",
            ));
        }
        if !(duration.is_finite() && duration > 0.0) {
            return Err(ModelError::invalid("duration", "must be > 0 s"));
        }
        let speed = scenario.speed.unwrap_or(params.nominal_speed);
        let dynamics = VehicleDynamics::new(params, speed);
        let reach = dynamics.wheelset_reach() + 1.0;
        let alignment = TrackAlignment::new(scenario.track.level, scenario.track_seed());
        let track = alignment.tabulate(-reach, speed * duration + reach);
        let frame_period = 1.0 / scenario.rate;
        let steps_per_frame = (frame_period / scenario.max_step).ceil().max(1.0) as usize;
        let mut noise = ChaCha8Rng::seed_from_u64(scenario.seed);
        noise.set_stream(1);
        let mut state = [0.0; N_MECH];
        for b in Body::ALL {
            state[b.state_y()] = scenario.initial.lateral_offset;
        }
        for w in Wheelset::ALL {
            state[w.body().state_psi()] = scenario.initial.wheelset_yaw;
        }
        Ok(Simulation {
            dynamics,
            track,
            adhesion: scenario.adhesion.clone().with_creep_law(scenario.creep_law),
            sensors: scenario.sensors.set,
            sigmas: scenario.sensors.set.channel_sigmas(&scenario.sensors.noise),
            noise,
            state,
            seq: 0,
            n_frames: (duration * scenario.rate).round() as u64 + 1,
            frame_period,
            steps_per_frame,
        })
    }

    /// RK4 step (s).
    pub fn step(&self) -> f64 {
        self.frame_period / self.steps_per_frame as f64
    }

    /// Number of frames the run produces (including t = 0).
    pub fn n_frames(&self) -> u64 {
        self.n_frames
    }

    /// The equations of motion.
    pub fn dynamics(&self) -> &VehicleDynamics {
        &self.dynamics
    }

    fn sample_now(&mut self) -> Sample {
        let t = self.seq as f64 * self.frame_period;
        let env = Environment {
            track: &self.track,
            adhesion: &self.adhesion,
        };
        let mut dx = [0.0; N_MECH];
        let contacts = self.dynamics.derivative(t, &self.state, &env, &mut dx);
        let mut channels = [0.0; MAX_CHANNELS];
        self.sensors.measure(&self.state, &dx, &mut channels);
        for (v, &sigma) in channels.iter_mut().zip(&self.sigmas) {
            let z: f64 = StandardNormal.sample(&mut self.noise);
            *v += sigma * z;
        }
        let speed = self.dynamics.speed();
        Sample {
            seq: self.seq,
            t,
            speed,
            position: speed * t,
            sensors: self.sensors,
            channels,
            truth: Truth {
                force: contacts.map(|c| c.lumped_force()),
                moment: contacts.map(|c| c.lumped_moment()),
                state: self.state,
                creepage_x: contacts.map(|c| c.creepage_x),
                creepage_y: contacts.map(|c| c.creepage_y),
                adhesion: Wheelset::ALL
                    .map(|w| self.adhesion.at(self.dynamics.wheelset_position(w, t))),
                contacts,
                longitudinal: None,
            },
        }
    }

    fn advance(&mut self) {
        let env = Environment {
            track: &self.track,
            adhesion: &self.adhesion,
        };
        let h = self.step();
        let t0 = self.seq as f64 * self.frame_period;
        for i in 0..self.steps_per_frame {
            self.dynamics
                .rk4_step(t0 + i as f64 * h, &mut self.state, h, &env);
        }
        self.seq += 1;
    }
}

impl Iterator for Simulation {
    type Item = Sample;

    fn next(&mut self) -> Option<Sample> {
        if self.seq >= self.n_frames {
            return None;
        }
        let s = self.sample_now();
        self.advance();
        Some(s)
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let n = (self.n_frames - self.seq) as usize;
        (n, Some(n))
    }
}
