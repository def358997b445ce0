//! The network adhesion map. [`store`] keeps every alert event of the fleet in SQLite, once
//! each, and knows what to acknowledge to each vehicle; [`fusion`] turns the events into the
//! level of each route segment at a given time; [`api`] answers the HTTP API's requests
//! from them. The binary wires them to MQTT and HTTP.

pub mod api;
pub mod fusion;
pub mod store;
