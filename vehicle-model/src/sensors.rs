//! The sensor sets of MODEL.md §7 and §11 and their noise.

use serde::{Deserialize, Serialize};

use crate::body::{Body, N_BODIES, N_MECH, Wheelset};
use crate::dynamics::MechState;
use crate::error::ModelError;
use crate::onboard::{self, N_LONGITUDINAL_CHANNELS, N_ONBOARD_CHANNELS};

/// Most channels a frame carries: room for the full-state set with the longitudinal channels
/// (28 + 15) and the on-board set (29); the wire's `shm_types::MAX_CHANNELS`.
pub const MAX_CHANNELS: usize = 48;

/// One sensor frame: what the estimator consumes, whether it came from a file, shared memory
/// or the simulator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// Frame sequence number (consecutive at the sensor rate; a gap means lost frames).
    pub seq: u64,
    /// Sample time (s).
    pub t: f64,
    /// Forward speed (m/s); NaN when unknown.
    pub speed: f64,
    /// Track position of the body centre (m); NaN when unknown.
    pub position: f64,
    /// Channel values in the sensor set's channel order (SI). NaN where invalid, 0 past the
    /// sensor set's channel count.
    pub values: [f64; MAX_CHANNELS],
    /// Bit i set when channel i is valid (finite).
    pub valid: u64,
}

impl Frame {
    /// A frame whose valid channels are the finite entries of `values`.
    pub fn new(seq: u64, t: f64, speed: f64, position: f64, values: &[f64]) -> Self {
        let mut v = [0.0; MAX_CHANNELS];
        let mut valid = 0u64;
        for (i, &x) in values.iter().enumerate().take(MAX_CHANNELS) {
            if x.is_finite() {
                v[i] = x;
                valid |= 1 << i;
            } else {
                v[i] = f64::NAN;
            }
        }
        Frame {
            seq,
            t,
            speed,
            position,
            values: v,
            valid,
        }
    }

    /// Whether channel `i` is valid.
    #[inline]
    pub fn is_valid(&self, i: usize) -> bool {
        self.valid & (1 << i) != 0
    }

    /// Channel `i`'s value when valid.
    #[inline]
    pub fn channel(&self, i: usize) -> Option<f64> {
        self.is_valid(i).then(|| self.values[i])
    }
}

/// Channel of body `b`'s lateral accelerometer in the inertial and onboard sets.
pub const fn accelerometer_channel(b: Body) -> usize {
    2 * b.index()
}

/// Channel of body `b`'s yaw-rate gyro in the inertial and onboard sets.
pub const fn gyro_channel(b: Body) -> usize {
    2 * b.index() + 1
}

/// Which sensors the vehicle carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SensorSet {
    /// All 28 mechanical states: `y ydot psi psidot` of each body (the paper's proof of concept).
    FullState,
    /// A lateral accelerometer and a yaw-rate gyro on each body: `ay yawrate` (14 channels).
    Inertial,
    /// What a service train carries (MODEL.md §11, route runs only): the inertial set's 14
    /// channels, then per axle `omega`, `torque`, `wsp`, then `v_ground`, `ax_V`,
    /// `odo_position` (29 channels; see [`crate::onboard`]). Its frames carry no true speed
    /// or position.
    Onboard,
    /// The full-state set's 28 channels, then the onboard set's 15 longitudinal channels
    /// (MODEL.md §11: "the same longitudinal channels can be added to the full-state set for
    /// reference runs"; route runs only): 43 channels. Its frames carry the true speed and
    /// position, as full-state ones do.
    FullStateOnboard,
}

impl SensorSet {
    /// Every set.
    pub const ALL: [SensorSet; 4] = [
        SensorSet::FullState,
        SensorSet::Inertial,
        SensorSet::Onboard,
        SensorSet::FullStateOnboard,
    ];

    /// Name on the command line and in files.
    pub const fn name(self) -> &'static str {
        match self {
            SensorSet::FullState => "full-state",
            SensorSet::Inertial => "inertial",
            SensorSet::Onboard => "onboard",
            SensorSet::FullStateOnboard => "full-state-onboard",
        }
    }

    /// Parse `full-state`, `inertial`, `onboard` or `full-state-onboard`.
    pub fn from_name(name: &str) -> Result<Self, ModelError> {
        match name {
            "full-state" => Ok(SensorSet::FullState),
            "inertial" => Ok(SensorSet::Inertial),
            "onboard" => Ok(SensorSet::Onboard),
            "full-state-onboard" => Ok(SensorSet::FullStateOnboard),
            other => Err(ModelError::UnknownPreset {
                kind: "sensor set",
                name: other.into(),
                known: "full-state, inertial, onboard, full-state-onboard".into(),
            }),
        }
    }

    /// Small integer id for wire formats: 1 full-state, 2 inertial, 3 onboard, 4
    /// full-state-onboard.
    pub const fn id(self) -> u8 {
        match self {
            SensorSet::FullState => 1,
            SensorSet::Inertial => 2,
            SensorSet::Onboard => 3,
            SensorSet::FullStateOnboard => 4,
        }
    }

    /// Inverse of [`SensorSet::id`].
    pub fn from_id(id: u8) -> Option<Self> {
        SensorSet::ALL.into_iter().find(|s| s.id() == id)
    }

    /// Number of channels.
    pub const fn n_channels(self) -> usize {
        match self {
            SensorSet::FullState => N_MECH,
            SensorSet::Inertial => 2 * N_BODIES,
            SensorSet::Onboard => N_ONBOARD_CHANNELS,
            SensorSet::FullStateOnboard => N_MECH + N_LONGITUDINAL_CHANNELS,
        }
    }

    /// Where its longitudinal channels (the onboard set's tachometers, torques, WSP flags,
    /// radar, longitudinal accelerometer and odometry) sit, as an offset to add to the
    /// [`onboard`] module's channel numbers; `None` for a set without them.
    pub const fn longitudinal_offset(self) -> Option<usize> {
        match self {
            SensorSet::Onboard => Some(0),
            SensorSet::FullStateOnboard => Some(N_MECH - 2 * N_BODIES),
            SensorSet::FullState | SensorSet::Inertial => None,
        }
    }

    /// Number of leading channels that measure the lateral and yaw motion of the bodies (the
    /// 36-state filter's measurements): all of full-state and inertial, the first 14 of
    /// onboard.
    pub const fn lateral_channels(self) -> usize {
        match self {
            SensorSet::FullState | SensorSet::FullStateOnboard => N_MECH,
            SensorSet::Inertial | SensorSet::Onboard => 2 * N_BODIES,
        }
    }

    /// Whether the accelerometers and gyros read in space (specific force in the track plane,
    /// yaw rate with the curve's V κ), as real ones do, rather than track-relative states.
    pub const fn is_inertial(self) -> bool {
        matches!(self, SensorSet::Inertial | SensorSet::Onboard)
    }

    /// Whether its frames carry the true speed and position (the simulator's reference
    /// sets); an onboard frame has only what the vehicle measures.
    pub const fn carries_true_kinematics(self) -> bool {
        !matches!(self, SensorSet::Onboard)
    }

    /// Whether its channels come from a route run's spin and speed (onboard,
    /// full-state-onboard): these need a route.
    pub const fn needs_route(self) -> bool {
        self.longitudinal_offset().is_some()
    }

    /// Quantities measured on each body, in channel order.
    const fn body_quantities(self) -> &'static [&'static str] {
        match self {
            SensorSet::FullState | SensorSet::FullStateOnboard => &["y", "ydot", "psi", "psidot"],
            SensorSet::Inertial | SensorSet::Onboard => &["ay", "yawrate"],
        }
    }

    /// Channel names: `<quantity>_<body>`, bodies in eq 55 order; for onboard and
    /// full-state-onboard then `omega_<ws>`, `torque_<ws>`, `wsp_<ws>`, `v_ground`, `ax_V`,
    /// `odo_position`.
    pub fn channel_names(self) -> Vec<String> {
        let mut names = Vec::with_capacity(self.n_channels());
        for b in Body::ALL {
            for q in self.body_quantities() {
                names.push(format!("{q}_{}", b.name()));
            }
        }
        if self.longitudinal_offset().is_some() {
            for q in ["omega", "torque", "wsp"] {
                for w in Wheelset::ALL {
                    names.push(format!("{q}_{}", w.name()));
                }
            }
            names.extend(["v_ground", "ax_V", "odo_position"].map(String::from));
        }
        debug_assert_eq!(names.len(), self.n_channels());
        names
    }

    /// Noise-free values of the lateral channels (the first [`SensorSet::lateral_channels`])
    /// from the state `x` and its derivative `dx`: the states, or ÿ and ψ̇ of each body.
    pub fn measure(self, x: &MechState, dx: &MechState, out: &mut [f64]) {
        match self {
            SensorSet::FullState | SensorSet::FullStateOnboard => out[..N_MECH].copy_from_slice(x),
            SensorSet::Inertial | SensorSet::Onboard => {
                for b in Body::ALL {
                    out[accelerometer_channel(b)] = dx[b.state_ydot()];
                    out[gyro_channel(b)] = x[b.state_psidot()];
                }
            }
        }
    }

    /// Standard deviation of each channel's white noise, in channel order. The torque
    /// commands and WSP flags are exact (their error is the seeded gain), the odometry's
    /// error is its drift and the position fixes'.
    pub fn channel_sigmas(self, noise: &NoiseSigmas) -> Vec<f64> {
        let per_body: Vec<f64> = match self {
            SensorSet::FullState | SensorSet::FullStateOnboard => vec![
                noise.displacement,
                noise.velocity,
                noise.yaw,
                noise.yaw_rate,
            ],
            SensorSet::Inertial | SensorSet::Onboard => vec![noise.acceleration, noise.gyro],
        };
        let mut sigmas: Vec<f64> = (0..N_BODIES)
            .flat_map(|_| per_body.iter().copied())
            .collect();
        if let Some(k) = self.longitudinal_offset() {
            sigmas.resize(self.n_channels(), 0.0);
            for w in Wheelset::ALL {
                sigmas[onboard::omega_channel(w) + k] = noise.tachometer;
            }
            sigmas[onboard::GROUND_SPEED_CHANNEL + k] = noise.ground_speed;
            sigmas[onboard::LONGITUDINAL_ACCELERATION_CHANNEL + k] =
                noise.longitudinal_acceleration;
        }
        sigmas
    }
}

/// Standard deviations of the sensor noise (MODEL.md §7).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseSigmas {
    /// Lateral displacement sensors (m).
    pub displacement: f64,
    /// Lateral velocity sensors (m/s).
    pub velocity: f64,
    /// Yaw angle sensors (rad).
    pub yaw: f64,
    /// Yaw rate sensors of the full-state set (rad/s).
    pub yaw_rate: f64,
    /// Lateral accelerometers (m/s²).
    pub acceleration: f64,
    /// Yaw-rate gyros of the inertial set (rad/s).
    pub gyro: f64,
    /// Wheel-speed tachometers of the onboard set, per frame (rad/s).
    pub tachometer: f64,
    /// The ground-speed radar (m/s).
    pub ground_speed: f64,
    /// The body's longitudinal accelerometer (m/s²).
    pub longitudinal_acceleration: f64,
    /// The position fixes (balises) that reset the odometry (m).
    pub balise: f64,
}

impl Default for NoiseSigmas {
    fn default() -> Self {
        NoiseSigmas {
            displacement: 20e-6,
            velocity: 0.5e-3,
            yaw: 20e-6,
            yaw_rate: 0.5e-3,
            acceleration: 0.05,
            gyro: 1e-3,
            tachometer: 0.02,
            ground_speed: 0.05,
            longitudinal_acceleration: 0.02,
            balise: 1.0,
        }
    }
}

impl NoiseSigmas {
    /// All sigmas multiplied by `k` (k = 0 gives noise-free sensors).
    pub fn scaled(&self, k: f64) -> Self {
        NoiseSigmas {
            displacement: self.displacement * k,
            velocity: self.velocity * k,
            yaw: self.yaw * k,
            yaw_rate: self.yaw_rate * k,
            acceleration: self.acceleration * k,
            gyro: self.gyro * k,
            tachometer: self.tachometer * k,
            ground_speed: self.ground_speed * k,
            longitudinal_acceleration: self.longitudinal_acceleration * k,
            balise: self.balise * k,
        }
    }

    /// Check all sigmas are finite and ≥ 0; errors name `sensors.noise.<field>`.
    pub fn validate(&self) -> Result<(), ModelError> {
        for (k, v) in [
            ("displacement", self.displacement),
            ("velocity", self.velocity),
            ("yaw", self.yaw),
            ("yaw_rate", self.yaw_rate),
            ("acceleration", self.acceleration),
            ("gyro", self.gyro),
            ("tachometer", self.tachometer),
            ("ground_speed", self.ground_speed),
            ("longitudinal_acceleration", self.longitudinal_acceleration),
            ("balise", self.balise),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ModelError::invalid(
                    format!("sensors.noise.{k}"),
                    "must be ≥ 0 and finite",
                ));
            }
        }
        Ok(())
    }
}
