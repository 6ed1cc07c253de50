//! [`EnvError`], everything that can go wrong making or running an environment, and
//! [`TaskFileError`], a task file that cannot be used. At the bottom of the crate: every
//! module returns them, and they name no module above them.

use std::path::PathBuf;

/// Everything that can go wrong making or running an environment.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// A task name that is not registered.
    #[error(
        "unknown task '{name}'{}; known tasks: {}",
        suggestion.map(|n| format!(" (did you mean '{n}'?)")).unwrap_or_default(),
        known.join(", ")
    )]
    UnknownTask {
        /// The name asked for.
        name: String,
        /// A registered name that differs from it only in case.
        suggestion: Option<&'static str>,
        /// Every registered name, when the lookup failed.
        known: Vec<&'static str>,
    },
    /// A task name another task already holds.
    #[error("{}", name_taken(name, file, holder))]
    NameTaken {
        /// The name.
        name: String,
        /// The task file asking for it, if a file asked.
        file: Option<PathBuf>,
        /// Who holds it: a task file, or `None` for a built-in or registered task.
        holder: Option<PathBuf>,
    },
    /// A task that cannot be registered: numbers that cannot describe an episode.
    #[error("task '{task}': {what}")]
    BadSpec {
        /// The task.
        task: String,
        /// What is wrong with its numbers.
        what: String,
    },
    /// A task file's task cannot replace the registered one (a built-in task, or none).
    #[error("task '{task}': {what}")]
    NotReplaceable {
        /// The task.
        task: String,
        /// Why.
        what: &'static str,
    },
    /// A camera the task's scene does not have.
    #[error("task '{task}' has no camera '{camera}'; its cameras: {known}")]
    UnknownCamera {
        /// The camera asked for.
        camera: String,
        /// The task.
        task: String,
        /// Its cameras.
        known: String,
    },
    /// The scene could not be built or compiled.
    #[error(transparent)]
    Mjcf(#[from] dexforge_mjcf::Error),
    /// A procedural asset of the scene could not be built.
    #[error(transparent)]
    Asset(#[from] dexforge_assets::tools::AssetError),
    /// The compiled model does not fit the task.
    #[error("{0}")]
    Model(String),
    /// The compiled scene lacks an element the task names.
    #[error("the scene has no {kind} named '{name}'")]
    MissingElement {
        /// Its kind (`body`, `site`, `joint`, ...).
        kind: &'static str,
        /// Its name.
        name: String,
    },
    /// An action of the wrong size or with NaN values.
    #[error("{0}")]
    BadAction(String),
    /// An episode state that does not fit the task.
    #[error("{0}")]
    BadState(String),
    /// An environment index past the end of a batch.
    #[error("env {index} out of range (batch of {len})")]
    NoSuchEnv {
        /// The index asked for.
        index: usize,
        /// How many environments the batch has.
        len: usize,
    },
    /// Rendering failed.
    #[error("rendering: {0}")]
    Render(String),
    /// A PNG could not be encoded.
    #[error("PNG encoding: {0}")]
    Png(#[from] png::EncodingError),
    /// A size or count more than the machine (its memory, its GL limits) can hold.
    #[error("{0}")]
    TooLarge(String),
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// A file that was read but does not hold what it should (a demo file that is not one).
    #[error("{}: {what}", path.display())]
    BadFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        what: String,
    },
    /// An option the task does not offer (gymnasium seeding of a task without a
    /// gymnasium-robotics reference).
    #[error("{0}")]
    Unsupported(String),
    /// A task file that cannot be used (file, line, key).
    #[error(transparent)]
    TaskFile(Box<TaskFileError>),
}

fn name_taken(name: &str, file: &Option<PathBuf>, holder: &Option<PathBuf>) -> String {
    match (file, holder) {
        (None, _) => format!("a task named '{name}' is already registered"),
        (Some(f), Some(h)) => format!(
            "{}: task name '{name}' is already taken by the task file {}: rename one",
            f.display(),
            h.display()
        ),
        (Some(f), None) => format!(
            "{}: task name '{name}' is a built-in task's (or one registered by code): rename it",
            f.display()
        ),
    }
}

impl EnvError {
    /// A file that could not be read or written.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        EnvError::Io {
            path: path.into(),
            source,
        }
    }
}

/// A task file that cannot be used, with the place in the file that is wrong.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{}: {}", self.place(), self.detail())]
pub struct TaskFileError {
    /// The file (as given).
    pub file: String,
    /// Line (1-based), when the error is about one place.
    pub line: Option<usize>,
    /// Column (1-based).
    pub col: Option<usize>,
    /// The key concerned (`object 'pan': params.radius`).
    pub key: String,
    /// What is wrong.
    pub what: String,
}

impl TaskFileError {
    /// Where: the file, and its line and column when known (`cup.toml:31:5`).
    pub fn place(&self) -> String {
        match (self.line, self.col) {
            (Some(l), Some(c)) => format!("{}:{l}:{c}", self.file),
            (Some(l), None) => format!("{}:{l}", self.file),
            _ => self.file.clone(),
        }
    }

    /// What: the key, when there is one, and what is wrong (`key 'seeds': invalid type`).
    pub fn detail(&self) -> String {
        if self.key.is_empty() {
            self.what.clone()
        } else {
            format!("{}: {}", self.key, self.what)
        }
    }
}

impl From<TaskFileError> for EnvError {
    fn from(e: TaskFileError) -> EnvError {
        EnvError::TaskFile(Box::new(e))
    }
}
