//! dexforge's scoring protocol: for each task x encoder x camera view x policy seed of an
//! [`EvalSpec`], train a policy on demonstrations from frozen encoder features plus
//! proprioception, evaluate it every `eval_every` gradient steps with `rollouts` batched
//! rollouts, take the best success rate over evaluations and average over views and seeds.
//!
//! ```no_run
//! use dexforge_eval::{EvalSpec, run};
//! let spec = EvalSpec::from_file("quick.toml".as_ref())?;
//! let report = run(&spec, "out/quick".as_ref(), &mut |_event| {})?;
//! println!("{}", report.table());
//! # Ok::<(), dexforge_eval::EvalError>(())
//! ```
//!
//! The pieces, one file each: [`spec`] (the grid and the protocol's numbers, defaults as
//! published), [`demos`] (the demonstrations and their features, cached), [`features`] (what
//! the policy sees), [`policy`] (the MLP or the DiT behind one face), [`rollout`] (one batched
//! evaluation), [`runner`] (the resumable loop) and
//! [`report`] (the table, the CSV/JSON and the learning curves).
#![warn(missing_docs)]

#[cfg(feature = "cuda")]
pub mod cuda;
pub mod demos;
pub mod features;
pub mod policy;
pub mod report;
pub mod rollout;
pub mod runner;
pub mod spec;

pub use features::Supplied;
pub use report::Report;
pub use runner::{Evaluation, Event, merge, prepare, run, run_with};
pub use spec::{EncoderEntry, EvalSpec, RunKey};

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
