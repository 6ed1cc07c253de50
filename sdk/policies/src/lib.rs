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
mod dit_config;
mod dit_cpu;
mod error;
mod fused;
pub mod lr;
pub mod mlp;
pub mod nn;
pub mod optim;
pub mod rng;

pub use candle_core::{DType, Device, Tensor};
pub use checkpoint::CheckpointKind;
pub use ddim::{DdimConfig, DdimScheduler};
pub use dit::{DitConfig, DitPolicy, DitTrainConfig, DitTrainer, ObsWindow};
pub use error::{PolicyError, Result};
pub use mlp::{BcDataset, MlpConfig, MlpPolicy, MlpTrainer, Standardisation};
pub use rng::{Rng, RngState};
