//! dexforge policies on candle: behaviour cloning with the R3M harness's MLP ([`mlp`]) and a DiT
//! diffusion policy sampled with DDIM ([`dit`], [`ddim`]).
//!
//! Both policies take an observation made of frozen encoder features followed by proprioception
//! and return actions (the MLP one action per observation, the DiT a chunk of actions from a
//! window of observations). Training takes minibatches of (observation, action) tensors; both
//! are deterministic for a seed on CPU (initialisation, minibatch sampling, diffusion noise and
//! dropout all come from one seeded generator), and both save and load checkpoints made of a
//! safetensors file of weights plus a JSON file of their configuration ([`checkpoint`]).
//!
//! Runs on CPU by default; the `cuda` feature forwards to candle's CUDA backend.
#![warn(missing_docs)]

pub mod checkpoint;
pub mod ddim;
pub mod dit;
pub mod lr;
pub mod mlp;
pub mod nn;
pub mod optim;
pub mod rng;

pub use candle_core::{DType, Device, Tensor};
pub use checkpoint::CheckpointKind;
pub use ddim::{DdimConfig, DdimScheduler};
pub use dit::{DitConfig, DitPolicy, DitTrainConfig, DitTrainer, ObsWindow};
pub use mlp::{BcDataset, MlpConfig, MlpPolicy, MlpTrainer};
pub use rng::{Rng, RngState};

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
