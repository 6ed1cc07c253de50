//! [`EvalError`]: everything that can go wrong in an evaluation.

use std::path::Path;

/// Everything that can go wrong in an evaluation.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The spec is unusable.
    #[error("{file}: {msg}")]
    Spec {
        /// The spec file, with the line and column of a syntax or type error
        /// (`spec.toml:3:14`).
        file: String,
        /// What is wrong (and the key it concerns).
        msg: String,
    },
    /// A file could not be read or written.
    #[error("{path}: {msg}")]
    Io {
        /// The file.
        path: String,
        /// What the operating system said.
        msg: String,
    },
    /// An environment failed.
    #[error(transparent)]
    Env(#[from] dexforge_envs::EnvError),
    /// Demonstrations could not be generated or read.
    #[error(transparent)]
    Demos(#[from] dexforge_demos::Error),
    /// An encoder could not be loaded or run.
    #[error(transparent)]
    Encoder(#[from] dexforge_encoders::Error),
    /// A policy could not be built, trained, saved or loaded.
    #[error(transparent)]
    Policy(#[from] dexforge_policies::PolicyError),
    /// Anything else that makes the run impossible (named in the message).
    #[error("{0}")]
    Invalid(String),
}

impl EvalError {
    /// An I/O error on `path`.
    pub fn io(path: &Path, e: impl std::fmt::Display) -> EvalError {
        EvalError::Io {
            path: path.display().to_string(),
            msg: e.to_string(),
        }
    }
}

impl From<candle_core::Error> for EvalError {
    fn from(e: candle_core::Error) -> Self {
        EvalError::Policy(e.into())
    }
}
