//! Errors of the model library. Messages name the offending key.

use thiserror::Error;

/// An invalid parameter, scenario or schedule.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    /// A TOML document that does not parse or does not match the schema.
    #[error("{0}")]
    Toml(String),
    /// A value outside its valid range.
    #[error("key `{key}`: {problem}")]
    Invalid {
        /// Dotted key path, e.g. `inertia.m_b`.
        key: String,
        /// What is wrong.
        problem: String,
    },
    /// A preset name that does not exist.
    #[error("unknown {kind} preset `{name}` (known: {known})")]
    UnknownPreset {
        /// What kind of preset (vehicle, adhesion, scenario…).
        kind: &'static str,
        /// The name asked for.
        name: String,
        /// The names that exist.
        known: String,
    },
}

impl ModelError {
    pub(crate) fn invalid(key: impl Into<String>, problem: impl Into<String>) -> Self {
        ModelError::Invalid {
            key: key.into(),
            problem: problem.into(),
        }
    }

    pub(crate) fn toml(e: toml::de::Error) -> Self {
        // toml's message already names the key and the line; keep it on one line.
        let msg = e.to_string();
        ModelError::Toml(msg.split_whitespace().collect::<Vec<_>>().join(" "))
    }
}
