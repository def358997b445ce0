//! The fleet's MQTT contract, between each vehicle's `fleet-uplink` and the `adhesion-map`.
//!
//! Topics are `creepforce/<fleet>/<vehicle>/<channel>` ([`Topics`], [`Channel`]); payloads
//! are JSON objects whose `schema` field names their type and version ([`AlertMessage`],
//! [`StatusMessage`], [`AckMessage`]). A reader decodes with [`decode_alert`] and friends,
//! which tell a payload that is not JSON from one of an unknown schema from one with a bad
//! field ([`DecodeError`]), so the map can count each and drop it.
//!
//! Delivery is acknowledged end to end: the uplink numbers its events per vehicle
//! (`event`, contiguous from 1) and keeps each on disk until the map has stored it and says
//! so on the vehicle's `ack` topic (retained, so a restarted uplink learns it at once).

pub mod messages;
pub mod time;
pub mod tls;
pub mod topics;

pub use messages::{
    ACK_SCHEMA, ALERT_SCHEMA, ALERT_SCHEMA_V1, AckMessage, AlertContext, AlertMessage, DecodeError,
    LinkState, STATUS_SCHEMA, SUMMARY_SCHEMA, StatusMessage, SummaryContext, SummaryMessage,
    WheelsetJudgement, WheelsetJudgements, decode_ack, decode_alert, decode_status, decode_summary,
};
pub use tls::{ClientPem, TlsFileError};
pub use topics::{Channel, Topics, fleet_filter, parse_broker, parse_topic};
