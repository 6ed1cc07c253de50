//! [`DatasetError`]: why a dataset could not be read or written, naming the file (and the
//! key, episode and frame where one is concerned), and the errors its parts give: a schema's
//! [`SchemaError`], a frame's [`FrameError`], a value's [`NotStorable`], a LeRobot export's
//! [`ExportError`], a video's [`VideoError`], a numpy dtype's [`DtypeError`] and a name's
//! [`UnknownChoice`].

use std::path::{Path, PathBuf};

/// Why a dataset could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// A JSON file (metadata, attributes) that does not parse or has the wrong form.
    #[error("{}: {source}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        #[source]
        source: serde_json::Error,
    },
    /// The zarr library refused an array or the store.
    #[error("{}: {source}", path.display())]
    Zarr {
        /// The array or store.
        path: PathBuf,
        /// What zarrs said (its array, storage and creation errors).
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// An episode's values could not be stored in a zarr array.
    #[error("{}: episode {episode}: {source}", path.display())]
    Episode {
        /// The array.
        path: PathBuf,
        /// The episode.
        episode: usize,
        /// What zarrs said.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A Parquet file could not be written.
    #[error("{}: {source}", path.display())]
    Parquet {
        /// The file.
        path: PathBuf,
        /// What the Parquet writer said.
        #[source]
        source: parquet::errors::ParquetError,
    },
    /// A video could not be written.
    #[error("{}: {source}", path.display())]
    Video {
        /// The video file.
        path: PathBuf,
        /// Why.
        #[source]
        source: VideoError,
    },
    /// Another process holds the store's lock.
    #[error(
        "{}: the dataset is in use by {holder} (waited {waited_s:.1} s); try again when it has finished",
        path.display()
    )]
    Busy {
        /// The store.
        path: PathBuf,
        /// Who holds it, as its lock file says.
        holder: String,
        /// Seconds waited for it.
        waited_s: f64,
    },
    /// Features that do not form a schema, or an episode that does not fit the dataset's.
    #[error("{}: {source}", path.as_deref().map_or("schema".into(), |p| p.display().to_string()))]
    Schema {
        /// The store or file, when the schema belongs to one.
        path: Option<PathBuf>,
        /// What is wrong.
        #[source]
        source: SchemaError,
    },
    /// A frame being recorded that does not fit the schema.
    #[error("schema: frame {frame}: {source}")]
    BadFrame {
        /// The frame's index in the episode being recorded.
        frame: usize,
        /// What is wrong with it.
        #[source]
        source: FrameError,
    },
    /// A value an episode gives that the array's dtype cannot hold.
    #[error("{}: step {step}, value {index}: {source}", path.display())]
    BadValue {
        /// The array.
        path: PathBuf,
        /// The step (frame) of the dataset it would be written at.
        step: usize,
        /// Its index within the step.
        index: usize,
        /// Why it cannot be stored.
        #[source]
        source: NotStorable,
    },
    /// A dataset that cannot be exported to LeRobot's layout as asked.
    #[error("{}: {source}", path.display())]
    Export {
        /// The export's folder.
        path: PathBuf,
        /// Why.
        #[source]
        source: ExportError,
    },
    /// A file or folder that was read but does not hold what a dataset's should (a store's
    /// layout, its episode ends, its arrays' shapes and chunks, its attributes).
    #[error("{}: {what}", path.display())]
    Invalid {
        /// The file or folder.
        path: PathBuf,
        /// What is wrong with it.
        what: String,
    },
}

impl DatasetError {
    /// The error placed at `path`: a schema error that named no file now names it; any other
    /// error is returned as it is.
    pub fn at(self, path: &Path) -> DatasetError {
        match self {
            DatasetError::Schema { path: None, source } => DatasetError::Schema {
                path: Some(path.to_path_buf()),
                source,
            },
            e => e,
        }
    }
}

/// What goes wrong at a path, turned into the [`DatasetError`] variant of its kind by [`err`].
pub(crate) trait Cause {
    /// The error of this cause at `path`.
    fn at(self, path: &Path) -> DatasetError;
}

/// Each error type kept as the source of its variant, at the path it happened at.
macro_rules! causes {
    ($($variant:ident($t:ty)),* $(,)?) => {$(
        impl Cause for $t {
            fn at(self, path: &Path) -> DatasetError {
                DatasetError::$variant {
                    path: path.to_path_buf(),
                    source: self.into(),
                }
            }
        }
    )*};
}

causes!(
    Io(std::io::Error),
    Json(serde_json::Error),
    Parquet(parquet::errors::ParquetError),
    Video(VideoError),
    Export(ExportError),
    // zarrs' errors, boxed: the store meets its array, storage and creation errors alike.
    Zarr(zarrs::array::ArrayError),
    Zarr(zarrs::array::ArrayCreateError),
    Zarr(zarrs::storage::StorageError),
    Zarr(zarrs::filesystem::FilesystemStoreCreateError),
);

impl Cause for String {
    fn at(self, path: &Path) -> DatasetError {
        DatasetError::Invalid {
            path: path.to_path_buf(),
            what: self,
        }
    }
}

impl Cause for &str {
    fn at(self, path: &Path) -> DatasetError {
        self.to_string().at(path)
    }
}

/// The error of `cause` at `path`, of the variant its kind makes (I/O, JSON, zarr, Parquet,
/// video, export; a message is [`DatasetError::Invalid`]).
pub(crate) fn err(path: &Path, cause: impl Cause) -> DatasetError {
    cause.at(path)
}

/// Why features do not form a schema, or an episode's columns do not fit it.
#[derive(Debug, thiserror::Error)]
pub enum SchemaError {
    /// A key that is empty or has a `/` (it names a folder of the store).
    #[error("feature key '{key}' is empty or has a '/'")]
    BadKey {
        /// The key.
        key: String,
    },
    /// Component names whose count is not the values per step.
    #[error("feature '{key}': {names} names for {per_step} values per step")]
    NamesLen {
        /// The feature.
        key: String,
        /// Names given.
        names: usize,
        /// Values per step.
        per_step: usize,
    },
    /// A key declared twice.
    #[error("feature '{key}' declared twice")]
    Twice {
        /// The key.
        key: String,
    },
    /// A list of features that does not parse.
    #[error("features: {0}")]
    Parse(#[source] serde_json::Error),
    /// An episode whose keys are not the dataset's.
    #[error("episode keys {got:?} differ from the dataset's {expected:?}")]
    Keys {
        /// The episode's keys.
        got: Vec<String>,
        /// The dataset's.
        expected: Vec<String>,
    },
    /// A column of another kind of element or per-step shape than its feature.
    #[error(
        "column '{key}' is {got_dtype} {got_shape:?} per step, the dataset's is \
         {dtype} {shape:?} (it changes shape or dtype)"
    )]
    Column {
        /// The key.
        key: String,
        /// The column's dtype.
        got_dtype: &'static str,
        /// The column's per-step shape.
        got_shape: Vec<usize>,
        /// The feature's dtype.
        dtype: &'static str,
        /// The feature's per-step shape.
        shape: Vec<usize>,
    },
    /// Columns of different lengths.
    #[error("column '{key}' has {steps} steps, others {others}")]
    Steps {
        /// The key.
        key: String,
        /// Its steps.
        steps: usize,
        /// The steps of the columns before it.
        others: usize,
    },
    /// An episode of no step.
    #[error("an episode needs at least one step")]
    Empty,
}

/// Why a frame does not fit the schema.
#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    /// A key the schema does not declare.
    #[error("unknown feature '{key}'; the schema has {known:?}")]
    Unknown {
        /// The key.
        key: String,
        /// The schema's keys.
        known: Vec<String>,
    },
    /// A key given twice.
    #[error("feature '{key}' given twice")]
    Twice {
        /// The key.
        key: String,
    },
    /// Bytes for a feature of reals, or reals for one of bytes.
    #[error("'{key}' is {got}, the schema says {expected}")]
    Kind {
        /// The key.
        key: String,
        /// The dtype given.
        got: &'static str,
        /// The feature's.
        expected: &'static str,
    },
    /// Other than one step's values.
    #[error("'{key}' has {got} values, the schema's shape {shape:?} holds {expected}")]
    Len {
        /// The key.
        key: String,
        /// Values given.
        got: usize,
        /// The feature's per-step shape.
        shape: Vec<usize>,
        /// The values it holds.
        expected: usize,
    },
    /// A value the feature's dtype cannot hold.
    #[error("'{key}'[{index}]: {source}")]
    Value {
        /// The key.
        key: String,
        /// The value's index in the step.
        index: usize,
        /// Why.
        #[source]
        source: NotStorable,
    },
    /// A feature of the schema the frame lacks.
    #[error("feature '{key}' is missing")]
    Missing {
        /// The key.
        key: String,
    },
}

/// Why a value cannot be stored in a dtype without changing its meaning.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum NotStorable {
    /// A boolean that is neither 0 nor 1.
    #[error("{0} is not a boolean (0 or 1)")]
    NotBool(f64),
    /// An integer dtype's value that is not whole or out of its range.
    #[error("{value} is not a value of {dtype} (whole, in [{lo}, {hi}])")]
    NotWhole {
        /// The value.
        value: f64,
        /// The dtype's name.
        dtype: &'static str,
        /// Its least value.
        lo: f64,
        /// Its greatest value.
        hi: f64,
    },
    /// A finite value float32 cannot hold.
    #[error("{0} is beyond float32's range")]
    BeyondFloat32(f64),
    /// NaN or infinite.
    #[error("{0} is not finite")]
    NotFinite(f64),
}

/// Why a dataset cannot be exported to LeRobot's layout.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// A dataset of no episode.
    #[error("the dataset holds no episode")]
    NoEpisode,
    /// A frame rate that is not positive.
    #[error("fps must be positive")]
    Fps,
    /// An output folder that already holds an export.
    #[error("already holds a LeRobot dataset; choose a new folder")]
    Exists,
    /// A rename of a key the dataset does not have.
    #[error("cannot rename '{key}': the dataset has no such key")]
    NoSuchKey {
        /// The key.
        key: String,
    },
    /// Images that are not H x W x 3.
    #[error("'{key}': images must be H x W x 3, got {shape:?}")]
    NotAnImage {
        /// The key.
        key: String,
        /// Its per-step shape.
        shape: Vec<usize>,
    },
    /// Flags of more than one value per step.
    #[error("'{key}': flags must be one value per step")]
    NotAFlag {
        /// The key.
        key: String,
    },
    /// A key that would take a column LeRobot's layout keeps for itself.
    #[error("'{key}' cannot be exported as '{name}', a column LeRobot's layout keeps for itself")]
    Reserved {
        /// The key.
        key: String,
        /// The column it would be.
        name: String,
    },
    /// Two keys that would be exported under one name.
    #[error("'{first}' and '{second}' would both be exported as '{name}'; rename one")]
    Collision {
        /// One key.
        first: String,
        /// The other.
        second: String,
        /// The name both would take.
        name: String,
    },
}

/// Why a video could not be written.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    /// A frame size the pixel format cannot hold.
    #[error("{width}x{height} frames: {pix_fmt} video needs an even width and height")]
    OddSize {
        /// Frame width.
        width: usize,
        /// Frame height.
        height: usize,
        /// The pixel format.
        pix_fmt: &'static str,
    },
    /// The video's folder could not be made.
    #[error("cannot create its folder: {0}")]
    Folder(#[source] std::io::Error),
    /// ffmpeg could not be started.
    #[error("cannot run ffmpeg ({0}); install it (scripts/setup.sh installs Debian's)")]
    NoFfmpeg(#[source] std::io::Error),
    /// Bytes that are not whole frames.
    #[error("{bytes} bytes are not whole frames of {frame_bytes} bytes")]
    PartialFrames {
        /// Bytes given.
        bytes: usize,
        /// Bytes of one frame.
        frame_bytes: usize,
    },
    /// ffmpeg failed.
    #[error("ffmpeg writing {}: {how}", path.display())]
    Ffmpeg {
        /// The video file.
        path: PathBuf,
        /// How it ended (its exit status) and what it wrote on stderr.
        how: String,
    },
}

/// Why a numpy dtype string cannot be read as a numeric array's.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DtypeError {
    /// An empty string.
    #[error("an empty dtype")]
    Empty,
    /// A byte order with no kind after it.
    #[error("dtype '{0}'")]
    NoKind(String),
    /// A kind with no element size after it.
    #[error("dtype '{0}' has no element size")]
    NoSize(String),
    /// A dtype that is not numeric.
    #[error("dtype '{0}' is refused: only numeric arrays (float32/64, integers, bool) are read")]
    NotNumeric(String),
}

/// A name that is not one of the choices (a dtype, a zarr format, a video codec).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} '{got}' ({choices})")]
pub struct UnknownChoice {
    /// What was named (`dtype`, `zarr format`, `video codec`).
    pub what: &'static str,
    /// The name given.
    pub got: String,
    /// The choices (`float32 or float64`).
    pub choices: &'static str,
}
