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

/// A shared library none of whose names loaded: the names tried, newest first, and the
/// loader's last reason. The reason is kept as text because the CUDA probe caches its answer
/// for the process and hands every caller a copy, and the loader's error cannot be cloned.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("tried {}; last: {last}", tried.join(", "))]
pub struct LibraryNotLoaded {
    /// The file names tried.
    pub tried: Vec<String>,
    /// What the loader said of the last one.
    pub last: String,
}

/// Why this machine cannot run a CUDA spec (`cuda` feature): no driver, no GPU, not the GPU
/// asked for, or a library candle needs is missing. `Clone`: the probe's answer is kept for the
/// process.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum CudaError {
    /// The CUDA driver library could not be loaded.
    #[error("no CUDA driver on this machine (libcuda could not be loaded: {0})")]
    NoDriver(#[source] LibraryNotLoaded),
    /// The driver lacks a function of its API.
    #[error("the CUDA driver has no {0}")]
    MissingSymbol(&'static str),
    /// `cuDriverGetVersion` failed.
    #[error("the CUDA driver did not report its version ({why})")]
    NoVersion {
        /// The driver's name for its error (`CUDA_ERROR_...`, or `error N`).
        why: String,
    },
    /// `cuInit` failed: no GPU is visible, or the driver could not start.
    #[error(
        "{} (cuInit: {why}; driver for CUDA {}.{})",
        if why == "CUDA_ERROR_NO_DEVICE" { "no GPU is visible" } else { "the driver could not start" },
        version / 1000,
        (version % 1000) / 10
    )]
    Init {
        /// The driver's name for its error.
        why: String,
        /// The driver's CUDA version (`major * 1000 + minor * 10`).
        version: i32,
    },
    /// `cuDeviceGetCount` failed.
    #[error("cuDeviceGetCount failed ({why})")]
    Count {
        /// The driver's name for its error.
        why: String,
    },
    /// The driver sees no GPU.
    #[error("the CUDA driver (CUDA {}.{}) sees no GPU", version / 1000, (version % 1000) / 10)]
    NoGpu {
        /// The driver's CUDA version.
        version: i32,
    },
    /// A GPU number past those the driver sees.
    #[error(
        "the CUDA driver (CUDA {}.{}) sees {devices} GPU(s): cuda:0 to cuda:{}",
        version / 1000,
        (version % 1000) / 10,
        devices - 1
    )]
    NoSuchGpu {
        /// The number asked for.
        ordinal: usize,
        /// GPUs the driver sees (at least one).
        devices: usize,
        /// The driver's CUDA version.
        version: i32,
    },
    /// A library candle's CUDA backend opens could not be loaded.
    #[error(
        "the GPU is there but {what} could not be loaded ({source}); put the CUDA libraries' folder on LD_LIBRARY_PATH"
    )]
    Library {
        /// The library (`cuBLAS`, `NVRTC`).
        what: &'static str,
        /// The names tried and why the last failed.
        #[source]
        source: LibraryNotLoaded,
    },
}
