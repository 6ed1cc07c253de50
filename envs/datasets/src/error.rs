//! [`DatasetError`]: why a dataset could not be read or written, naming the file.

use std::path::Path;

/// Why a dataset could not be read or written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct DatasetError {
    /// The file or folder.
    pub path: String,
    /// What went wrong.
    pub message: String,
}

pub(crate) fn err(path: &Path, e: impl std::fmt::Display) -> DatasetError {
    DatasetError {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}
