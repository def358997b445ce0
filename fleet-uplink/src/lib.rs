//! The vehicle's uplink to the fleet. [`queue`] keeps every event on disk until the map
//! acknowledges it; [`outbox`] turns the monitor's alerts into numbered fleet messages,
//! de-duplicates the monitor's history; [`link`] is the MQTT client and its connection thread;
//! [`session`] decides what to send and send again. The binary wires a session to the
//! monitor's iceoryx2 alerts; `bench fleet` runs many.

pub mod link;
pub mod outbox;
pub mod queue;
pub mod session;
