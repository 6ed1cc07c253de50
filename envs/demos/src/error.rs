//! The crate's one error type.

use dexforge_datasets::DatasetError;
use dexforge_envs::EnvError;

/// Why generating, storing, replaying or importing demonstrations failed. Each variant's
/// message names what and where (the task, the file, the episode, the key).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The environment refused something (an unknown task or camera, a bad state or action).
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The dataset could not be read or written.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// A pickle was malformed or held something the restricted reader refuses.
    #[error(transparent)]
    Pickle(#[from] dexforge_datasets::pickle::PickleError),
    /// Input that does not fit: a dataset of another task, a missing episode, a bad key.
    #[error("{0}")]
    Invalid(String),
}
