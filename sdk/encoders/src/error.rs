//! The crate's error, [`Error`].

use std::path::PathBuf;

/// Everything that can go wrong loading or running an encoder.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The file cannot be read as a checkpoint, or does not hold what the encoder needs.
    #[error("checkpoint {path}: {msg}")]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
    /// A tensor the model needs is not in the file.
    #[error("checkpoint {path}: missing tensor `{key}`")]
    Missing {
        /// The file.
        path: PathBuf,
        /// Full key in the file.
        key: String,
    },
    /// Tensors under the model's prefix that the model does not use.
    #[error("checkpoint {path}: unexpected tensors (key shape): {}", keys.join(", "))]
    Extra {
        /// The file.
        path: PathBuf,
        /// `key [shape]` of each.
        keys: Vec<String>,
    },
    /// A tensor whose shape differs from the model's.
    #[error(
        "checkpoint {path}: tensor `{key}` has shape {found:?}, the model expects {expected:?}"
    )]
    Shape {
        /// The file.
        path: PathBuf,
        /// Full key in the file.
        key: String,
        /// Shape the model needs.
        expected: Vec<usize>,
        /// Shape in the file.
        found: Vec<usize>,
    },
    /// A tensor whose shape does not fit the architecture at all.
    #[error("checkpoint {path}: tensor `{key}` has shape {found:?}, the model expects {expected}")]
    Layout {
        /// The file.
        path: PathBuf,
        /// Full key in the file.
        key: String,
        /// Shape the model needs, in words.
        expected: String,
        /// Shape in the file.
        found: Vec<usize>,
    },
    /// Bad frames or options.
    #[error("{0}")]
    Input(String),
    /// An error inside candle.
    #[error("tensor backend: {0}")]
    Backend(String),
    /// A dataset could not be read, or its feature cache written.
    #[error(transparent)]
    Dataset(#[from] dexforge_datasets::DatasetError),
}

pub(crate) fn cerr(e: candle_core::Error) -> Error {
    Error::Backend(e.to_string())
}
