//! The crate's error, [`PolicyError`], and its [`Result`].

use candle_core::Tensor;
use std::path::PathBuf;

/// Everything that can go wrong in this crate.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// A tensor operation failed (a bug or an unsupported device).
    #[error("tensor error: {0}")]
    Tensor(#[from] candle_core::Error),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A configuration file could not be parsed or does not describe this policy.
    #[error("{path}: {msg}")]
    Config {
        /// The configuration file.
        path: PathBuf,
        /// What is wrong with it.
        msg: String,
    },
    /// A checkpoint's weights do not fit the configuration (missing, extra or misshapen tensors).
    #[error("{path}: {msg}")]
    Weights {
        /// The weights file.
        path: PathBuf,
        /// Which tensors are wrong and how.
        msg: String,
    },
    /// An argument (a configuration value, an observation, a batch) is unusable.
    #[error("{0}")]
    BadInput(String),
}

/// Results of this crate.
pub type Result<T> = std::result::Result<T, PolicyError>;

/// Fails with [`PolicyError::BadInput`] unless `t` has exactly the shape `want`; `what` names it.
pub(crate) fn expect_shape(t: &Tensor, want: &[usize], what: &str) -> Result<()> {
    if t.dims() != want {
        return Err(PolicyError::BadInput(format!(
            "{what} has shape {:?}, expected {want:?}",
            t.dims()
        )));
    }
    Ok(())
}
