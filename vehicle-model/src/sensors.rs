//! The two sensor sets of MODEL.md §7 and their noise.

use serde::{Deserialize, Serialize};

use crate::body::{Body, N_BODIES, N_MECH};
use crate::dynamics::MechState;
use crate::error::ModelError;

/// Most channels any sensor set has.
pub const MAX_CHANNELS: usize = N_MECH;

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
    pub valid: u32,
}

impl Frame {
    /// A frame whose valid channels are the finite entries of `values`.
    pub fn new(seq: u64, t: f64, speed: f64, position: f64, values: &[f64]) -> Self {
        let mut v = [0.0; MAX_CHANNELS];
        let mut valid = 0u32;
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
}

/// Which sensors the vehicle carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SensorSet {
    /// All 28 mechanical states: `y ydot psi psidot` of each body (the paper's proof of concept).
    FullState,
    /// A lateral accelerometer and a yaw-rate gyro on each body: `ay yawrate` (14 channels).
    Inertial,
}

impl SensorSet {
    /// Both sets.
    pub const ALL: [SensorSet; 2] = [SensorSet::FullState, SensorSet::Inertial];

    /// Name on the command line and in files.
    pub const fn name(self) -> &'static str {
        match self {
            SensorSet::FullState => "full-state",
            SensorSet::Inertial => "inertial",
        }
    }

    /// Parse `full-state` or `inertial`.
    pub fn from_name(name: &str) -> Result<Self, ModelError> {
        match name {
            "full-state" => Ok(SensorSet::FullState),
            "inertial" => Ok(SensorSet::Inertial),
            other => Err(ModelError::UnknownPreset {
                kind: "sensor set",
                name: other.into(),
                known: "full-state, inertial".into(),
            }),
        }
    }

    /// Small integer id for wire formats: 1 full-state, 2 inertial.
    pub const fn id(self) -> u8 {
        match self {
            SensorSet::FullState => 1,
            SensorSet::Inertial => 2,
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
        }
    }

    /// Quantities measured on each body, in channel order.
    pub const fn quantities(self) -> &'static [&'static str] {
        match self {
            SensorSet::FullState => &["y", "ydot", "psi", "psidot"],
            SensorSet::Inertial => &["ay", "yawrate"],
        }
    }

    /// Channel names `<quantity>_<body>`, bodies in eq 55 order.
    pub fn channel_names(self) -> Vec<String> {
        let mut names = Vec::with_capacity(self.n_channels());
        for b in Body::ALL {
            for q in self.quantities() {
                names.push(format!("{q}_{}", b.name()));
            }
        }
        names
    }

    /// Noise-free channel values from the state `x` and its derivative `dx`.
    pub fn measure(self, x: &MechState, dx: &MechState, out: &mut [f64]) {
        match self {
            SensorSet::FullState => out[..N_MECH].copy_from_slice(x),
            SensorSet::Inertial => {
                for b in Body::ALL {
                    out[2 * b.index()] = dx[b.state_ydot()];
                    out[2 * b.index() + 1] = x[b.state_psidot()];
                }
            }
        }
    }

    /// Standard deviation of each channel's white noise, in channel order.
    pub fn channel_sigmas(self, noise: &NoiseSigmas) -> Vec<f64> {
        let per_body: Vec<f64> = match self {
            SensorSet::FullState => vec![
                noise.displacement,
                noise.velocity,
                noise.yaw,
                noise.yaw_rate,
            ],
            SensorSet::Inertial => vec![noise.acceleration, noise.gyro],
        };
        (0..N_BODIES)
            .flat_map(|_| per_body.iter().copied())
            .collect()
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
