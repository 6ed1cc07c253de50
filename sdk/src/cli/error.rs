//! [`CliError`]: why a command failed, and where.

use std::fmt::Display;

/// Why a command failed: what went wrong and, when the cause does not say it already, where
/// (a file, a task, an argument).
#[derive(Debug, thiserror::Error)]
#[error("{}{what}", place.as_ref().map(|p| format!("{p}: ")).unwrap_or_default())]
pub struct CliError {
    /// The file, task or argument concerned, when the message does not name it.
    pub place: Option<String>,
    /// What went wrong.
    pub what: String,
}

impl CliError {
    /// An error about `place`.
    pub fn at(place: impl Display, what: impl Display) -> CliError {
        CliError {
            place: Some(place.to_string()),
            what: what.to_string(),
        }
    }
}

impl From<String> for CliError {
    fn from(what: String) -> CliError {
        CliError { place: None, what }
    }
}

impl From<&str> for CliError {
    fn from(what: &str) -> CliError {
        what.to_string().into()
    }
}

/// A library error that names its own place (file, task, env) as it is.
pub fn s(e: impl Display) -> CliError {
    e.to_string().into()
}
