//! The physics of the product: a full-vehicle lateral/yaw railway model (body, two bogies, four
//! wheelsets) after Ward et al. (2011), corrected and completed by `MODEL.md`.
//!
//! Pure library: no I/O, no clocks; everything that is random is seeded. Units are SI.
//!
//! - [`params`]: vehicle parameters and the `ward2011` preset (§2);
//! - [`suspension`]: springs and dampers → mass, stiffness, damping matrices (§3);
//! - [`polach`], [`adhesion`], [`contact`]: Polach creep law, adhesion levels and schedules,
//!   gravitational stiffness and flange contact (§4);
//! - [`track`]: ERRI B176 lateral alignment (§5);
//! - [`curving`]: the vehicle on a route's curves and cant, track-relative (§9);
//! - [`longitudinal`], [`route_simulation`]: traction, braking, wheel spins, the driver and
//!   WSP, and a run along a route (§10);
//! - [`route`], [`speed_plan`]: routes with curves, cant, gradients, limits, stops and an
//!   adhesion schedule, and the speed profile planned over them (§9);
//! - [`dynamics`], [`simulation`], [`sensors`], [`scenario`]: RK4 simulation, sensor sets and
//!   noise (§6–7); [`onboard`]: the wheel speeds, torques, radar, odometry of the `onboard`
//!   set (§11);
//! - [`linear`]: linearised model, modes and critical speed; [`quasi_static`]: the route
//!   geometry's loads and the steady curving solution, the filter's known inputs on a route;
//! - `wire` (feature `wire`): a frame to and from the shared-memory contract.

pub mod adhesion;
pub mod body;
pub mod contact;
pub mod curving;
pub mod dynamics;
pub mod error;
pub mod filter_model;
pub mod linear;
pub mod longitudinal;
pub mod onboard;
pub mod params;
pub mod polach;
pub mod quasi_static;
pub mod route;
pub mod route_simulation;
pub mod scenario;
pub mod sensors;
pub mod simulation;
pub mod speed_plan;
pub mod suspension;
pub mod track;
#[cfg(feature = "wire")]
pub mod wire;

pub use adhesion::{Adhesion, AdhesionChange, AdhesionSchedule};
pub use body::{Body, N_BODIES, N_DOF, N_MECH, N_WHEELSETS, Wheelset};
pub use error::ModelError;
pub use params::VehicleParams;
pub use polach::{AdhesionLevel, ContactPatch, CreepCurve, CreepLaw, PolachParams};
pub use route::{Route, RouteFile};
pub use scenario::Scenario;
pub use sensors::{NoiseSigmas, SensorSet};
pub use simulation::{Sample, Simulation, Truth};
pub use track::TrackLevel;
