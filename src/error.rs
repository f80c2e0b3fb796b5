//! Library error types. Every message names the field and the allowed range.

use thiserror::Error;

/// A configuration that cannot be used.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ConfigError {
    #[error("unknown configuration key '{key}'")]
    UnknownKey { key: String },
    #[error("'{key}' must be {} {expected}, got {got}", article(expected))]
    WrongType {
        key: String,
        expected: &'static str,
        got: String,
    },
    #[error("'{key}' = {value} is out of range: allowed {range}")]
    OutOfRange {
        key: String,
        value: String,
        range: String,
    },
    #[error("'{key}' is infeasible: {reason}")]
    Infeasible { key: String, reason: String },
    #[error("'{key}' is read-only: {reason}")]
    ReadOnly { key: String, reason: String },
    #[error("cannot parse {what}: {message}")]
    Parse { what: String, message: String },
    #[error("cannot read {path}: {message}")]
    Io { path: String, message: String },
    /// A command-line entry (`--set-at TIME:KEY=VALUE`) refused, and why.
    #[error("{what}: {reason}")]
    Entry { what: String, reason: String },
}

/// "a" or "an" before a type name ("an integer", "a double").
fn article(word: &str) -> &'static str {
    if word.starts_with(['a', 'e', 'i', 'o', 'u']) {
        "an"
    } else {
        "a"
    }
}

/// A world that cannot be built as set up (the physics core's own checks: it knows nothing
/// of the configuration). Its two kinds are the configuration's of the same names, and its
/// message is theirs: the text is written once, on [`ConfigError`].
#[derive(Debug, Clone, PartialEq)]
pub enum WorldError {
    OutOfRange {
        key: String,
        value: String,
        range: String,
    },
    Infeasible {
        key: String,
        reason: String,
    },
}

impl std::fmt::Display for WorldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        ConfigError::from(self.clone()).fmt(f)
    }
}

impl std::error::Error for WorldError {}

impl From<WorldError> for ConfigError {
    fn from(error: WorldError) -> Self {
        match error {
            WorldError::OutOfRange { key, value, range } => {
                ConfigError::OutOfRange { key, value, range }
            }
            WorldError::Infeasible { key, reason } => ConfigError::Infeasible { key, reason },
        }
    }
}

/// The solver stopped because the state went bad.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum StepError {
    #[error("step {step}: particle {particle} has a non-finite {quantity}; likely cause: {cause}{checkpoint}")]
    NonFinite {
        step: u64,
        particle: usize,
        quantity: &'static str,
        cause: String,
        /// Where the state was saved ("; its state is saved in …"), or empty.
        checkpoint: String,
    },
    #[error("step {step}: overlap of {overlap_fraction:.3} of the smaller radius between {between} exceeds the limit {limit}; likely cause: {cause}{checkpoint}")]
    ExcessiveOverlap {
        step: u64,
        between: String,
        overlap_fraction: f64,
        limit: f64,
        cause: String,
        /// Where the state was saved ("; its state is saved in …"), or empty.
        checkpoint: String,
    },
    #[error(
        "step {step}: particle {particle} is in contact with more than {capacity} walls at once"
    )]
    TooManyWallContacts {
        step: u64,
        particle: usize,
        capacity: usize,
    },
}

/// Saving or loading a checkpoint.
#[derive(Debug, Error)]
pub enum CheckpointError {
    #[error("checkpoint {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("checkpoint {path} is not a silo-dem checkpoint of this version: {message}")]
    Format { path: String, message: String },
}
